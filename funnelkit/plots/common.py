"""What every figure shares: writing it, with the one error for a bad path, and
the forest's walls."""

from __future__ import annotations

from pathlib import Path

from funnelkit.errors import OutputError


def save_figure(fig, path, **savefig_options) -> Path:
    """Write ``fig`` to ``path``, atomically (a temporary file, then a rename: a
    failure leaves no partial picture); an unwritable path is an OutputError."""
    from funnelkit.libio import atomic_writer

    path = Path(path)
    options = {"format": path.suffix[1:].lower() or "png", **savefig_options}
    try:
        atomic_writer(path, lambda tmp: fig.savefig(tmp, **options))
    except ValueError as exc:  # a suffix matplotlib cannot write
        raise OutputError(f"{path}: cannot write ({exc})") from None
    return path


#: The walls of the forest (its side bounds): colour, and the width (m) of the
#: hatched band drawn beyond each.
WALL_COLOR = "0.35"
WALL_BAND_M = 1.5


def draw_walls(ax, forest, y_range) -> None:
    """The forest's walls ``x = x_min`` and ``x = x_max`` over ``y_range``: a line
    and a hatched band outside (:attr:`Forest.bounds`)."""
    x_min, x_max = forest.bounds[:2]
    y0, y1 = y_range
    for x, outward in ((x_min, -1.0), (x_max, 1.0)):
        ax.fill_betweenx([y0, y1], x, x + outward * WALL_BAND_M, facecolor="none",
                         edgecolor=WALL_COLOR, hatch="///", linewidth=0.0, zorder=0)
        ax.plot([x, x], [y0, y1], color=WALL_COLOR, linewidth=1.6, zorder=1)
