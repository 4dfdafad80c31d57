"""Shared CLI plumbing: the typer app, the error guard and ``--debug``.

Every failure reaches the user as one line on stderr and an exit code (README,
"Exit codes"): a FunnelkitError with its own code, a usage error (an unknown
option, a value out of range) with 2, an interrupt with 130 and anything else,
which is a bug, with EXIT_INTERNAL and a pointer to ``--debug``, which prints
the traceback too.
"""

from __future__ import annotations

import contextlib
import os
import sys
import traceback

import typer

from funnelkit.core.errors import EXIT_INPUT, EXIT_INTERNAL, FunnelkitError

app = typer.Typer(
    add_completion=False,
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    help="funnelkit: robust motion planning with verified funnel libraries.",
)

#: ``funnelkit --debug COMMAND ...`` (or FUNNELKIT_DEBUG=1): print the traceback of
#: an internal error as well as its one line.
_STATE = {"debug": False}


def package_version() -> str:
    """funnelkit's version, from the installed package's metadata."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("funnelkit")
    except PackageNotFoundError:  # imported from a checkout that was never installed
        return "unknown (not installed)"


def _print_version(value: bool) -> None:
    if value:
        typer.echo(f"funnelkit {package_version()}")
        raise typer.Exit(0)


@app.callback()
def _root(
    debug: bool = typer.Option(
        False, "--debug", help="On an internal error, print its traceback too."
    ),
    version: bool = typer.Option(
        False, "--version", is_eager=True, callback=_print_version,
        help="Print funnelkit's version and exit.",
    ),
) -> None:
    _STATE["debug"] = debug or os.environ.get("FUNNELKIT_DEBUG", "") not in ("", "0")


def debugging() -> bool:
    return _STATE["debug"] or os.environ.get("FUNNELKIT_DEBUG", "") not in ("", "0")


#: The reader of stdout closed it (``funnelkit inspect LIB | head``): 128 + SIGPIPE.
EXIT_BROKEN_PIPE = 141


def _silence_stdout() -> None:
    """After a broken pipe, point stdout at /dev/null so that Python's final flush
    does not print another error."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError):
        pass


def one_line(text: str) -> str:
    return " ".join(str(text).split())


def internal_error(exc: BaseException) -> int:
    """Report an unexpected exception (a bug) in one line; the traceback with --debug."""
    if debugging():
        traceback.print_exception(type(exc), exc, exc.__traceback__, file=sys.stderr)
        hint = "the traceback is above"
    else:
        hint = "rerun with `funnelkit --debug ...` for the traceback"
    detail = one_line(f"{type(exc).__name__}: {exc}")
    if len(detail) > 200:
        detail = detail[:197] + "..."
    typer.echo(f"error: internal error ({detail}); {hint}", err=True)
    return EXIT_INTERNAL


@contextlib.contextmanager
def guarded():
    """Turn an exception into one line on stderr and its exit code."""
    try:
        yield
    except typer.Exit:
        raise
    except FunnelkitError as exc:
        if debugging() and exc.__cause__ is not None:  # a recorded bug: its traceback
            cause = exc.__cause__
            traceback.print_exception(type(cause), cause, cause.__traceback__, file=sys.stderr)
        typer.echo(f"error: {one_line(exc)}", err=True)
        raise typer.Exit(exc.exit_code) from None
    except BrokenPipeError:  # the reader went away (| head): stop quietly
        _silence_stdout()
        raise typer.Exit(EXIT_BROKEN_PIPE) from None
    except KeyboardInterrupt:
        typer.echo("interrupted", err=True)
        raise typer.Exit(130) from None
    except Exception as exc:  # a bug: one line, not a traceback (unless --debug)
        raise typer.Exit(internal_error(exc)) from None


def ascii_int(minimum: int | None = None, maximum: int | None = None):
    """A typer ``parser`` for an integer option: ASCII digits only
    (:func:`funnelkit.config.numtext.parse_int`; typer's own conversion takes ``1_0`` or
    `` 7 ``), then ``minimum <= value <= maximum``.  A refusal is a usage error
    (exit 2) that names the option."""
    from funnelkit.config.numtext import parse_int

    def parse(text):
        if text is None or isinstance(text, int):  # the option's default
            return text
        try:
            value = parse_int(text)
        except ValueError as exc:
            raise typer.BadParameter(str(exc)) from None
        if (minimum is not None and value < minimum) or (maximum is not None and value > maximum):
            low = "" if minimum is None else f"{minimum} <= "
            high = "" if maximum is None else f" <= {maximum}"
            raise typer.BadParameter(f"expected {low}N{high}, found {value}")
        return value

    return parse


def fail(message: str, code: int) -> None:
    typer.echo(f"error: {one_line(message)}", err=True)
    sys.stderr.flush()
    raise typer.Exit(code)


def run_app(argv=None) -> int:
    """Run the CLI and return its exit code; usage errors are one line too."""
    from typer._click import exceptions as click_errors

    try:
        code = app(argv, standalone_mode=False)
    except click_errors.NoArgsIsHelpError as exc:
        typer.echo(exc.ctx.get_help())
        return EXIT_INPUT
    except click_errors.ClickException as exc:  # an unknown option, a value out of range
        typer.echo(f"error: {one_line(exc.format_message())}", err=True)
        return exc.exit_code
    except typer.Abort:
        typer.echo("interrupted", err=True)
        return 130
    except KeyboardInterrupt:
        typer.echo("interrupted", err=True)
        return 130
    except typer.Exit as exc:
        return exc.exit_code
    except BrokenPipeError:
        _silence_stdout()
        return EXIT_BROKEN_PIPE
    except SystemExit as exc:  # typer exits by itself when help meets a closed pipe
        if isinstance(exc.__context__, BrokenPipeError):
            _silence_stdout()
            return EXIT_BROKEN_PIPE
        raise
    except Exception as exc:  # outside any command's guard
        return internal_error(exc)
    return code if isinstance(code, int) else 0
