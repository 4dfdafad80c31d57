"""What every figure shares: writing it, with the one error for a bad path."""

from __future__ import annotations

from pathlib import Path

from funnelkit.errors import OutputError


def save_figure(fig, path, **savefig_options) -> Path:
    """Write ``fig`` to ``path``; an unwritable path is an OutputError."""
    path = Path(path)
    try:
        fig.savefig(path, **savefig_options)
    except OSError as exc:
        raise OutputError(
            f"{path}: cannot write ({exc.strerror or exc}); "
            "choose a path in an existing, writable directory"
        ) from None
    return path
