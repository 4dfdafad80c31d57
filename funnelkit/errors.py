"""The one exception family.  Stage code raises; only the CLI turns these into
one-line messages and exit codes."""

from __future__ import annotations

EXIT_INPUT = 2
EXIT_NUMERICAL = 3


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
