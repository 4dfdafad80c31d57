"""The command-line interface: a thin typer layer over the stages.

Commands live in ``offline.py`` (build, inspect, plot, verify) and
``online.py`` (forest, fly); both register on the one ``app``.
"""

from funnelkit.cli.common import app


def main() -> None:
    from funnelkit.cli import evaluate, figures, offline, online  # noqa: F401  (register)

    app()
