"""Shared CLI plumbing: the typer app and the error guard."""

from __future__ import annotations

import contextlib
import sys

import typer

from funnelkit.errors import FunnelkitError

app = typer.Typer(
    add_completion=False,
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    help="funnelkit: robust motion planning with verified funnel libraries.",
)


@contextlib.contextmanager
def guarded():
    """Turn a FunnelkitError into one line on stderr and its exit code."""
    try:
        yield
    except FunnelkitError as exc:
        typer.echo(f"error: {exc}", err=True)
        raise typer.Exit(exc.exit_code) from None
    except KeyboardInterrupt:
        typer.echo("interrupted", err=True)
        raise typer.Exit(130) from None


def fail(message: str, code: int) -> None:
    typer.echo(f"error: {message}", err=True)
    sys.stderr.flush()
    raise typer.Exit(code)
