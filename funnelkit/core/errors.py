"""The one exception family.  Stage code raises; only the CLI turns these into
one-line messages and exit codes."""

from __future__ import annotations

import reprlib

EXIT_INPUT = 2
EXIT_NUMERICAL = 3
#: An unexpected internal error (a bug): sysexits' EX_SOFTWARE.  Not 1, which
#: means "collision", "left the forest" or "verify found an escape".
EXIT_INTERNAL = 70

_SHOWN = reprlib.Repr()
_SHOWN.maxstring = 40
_SHOWN.maxother = 40
_SHOWN.maxlist = _SHOWN.maxtuple = _SHOWN.maxdict = _SHOWN.maxset = 4
_SHOWN.maxlevel = 2
#: The longest value an error message shows (characters).
SHOWN_CHARS = 80


def shown(value) -> str:
    """A short ``repr`` of ``value`` for an error message: strings, lists and
    nesting are cut (``...``), so a huge or alias-expanded value never floods
    the one line."""
    text = _SHOWN.repr(value)
    return text if len(text) <= SHOWN_CHARS else text[: SHOWN_CHARS - 3] + "..."


class FunnelkitError(Exception):
    """Base of every error funnelkit raises on purpose."""

    exit_code = EXIT_INPUT

    def __reduce__(self):
        # Errors cross process boundaries (parallel builds): rebuild them from
        # the arguments they were made with, not from the formatted message.
        return (type(self), getattr(self, "_init_args", self.args))


class ConfigError(FunnelkitError):
    """A config file or option is malformed; the message names the key."""

    def __init__(self, key: str, problem: str):
        self._init_args = (key, problem)
        self.key = key
        self.problem = problem
        super().__init__(f"config key '{key}': {problem}")


class LibraryFormatError(FunnelkitError):
    """A file is not a readable funnelkit library (or forest) of this version."""

    def __init__(self, path: str, problem: str):
        self._init_args = (path, problem)
        self.path = str(path)
        self.problem = problem
        super().__init__(f"{path}: {problem}")


class ArgumentError(FunnelkitError, ValueError):
    """An argument of the Python API (:mod:`funnelkit.api`) is out of range; the
    message names it."""

    def __init__(self, name: str, problem: str):
        self._init_args = (name, problem)
        self.name = name
        self.problem = problem
        super().__init__(f"argument '{name}': {problem}")


class OutputError(FunnelkitError):
    """An output path cannot be written."""


class NumericalError(FunnelkitError):
    """A numerical stage failed (solver did not converge, Riccati escape, ...)."""

    exit_code = EXIT_NUMERICAL

    def __init__(self, where: str, problem: str, hint: str = ""):
        self._init_args = (where, problem, hint)
        self.where = where
        self.problem = problem
        self.hint = hint
        message = f"{where}: {problem}"
        if hint:
            message += f" ({hint})"
        super().__init__(message)


class UnverifiedFunnelError(NumericalError):
    """A funnel's certificate failed its post-solve check."""


class InternalError(FunnelkitError):
    """An unexpected exception (a bug) that a stage caught and recorded before
    reporting it; ``__cause__`` holds it, for ``--debug``."""

    exit_code = EXIT_INTERNAL
