"""The command-line interface: a thin typer layer over the stages.

Commands live in ``offline.py`` (build, inspect, plot, verify),
``online.py`` (forest, fly), ``evaluate.py``, ``capacity.py``, ``figures.py`` and ``shipped.py``
(libraries, config); all register on
the one ``app`` (:mod:`funnelkit.cli.common`), which also turns every failure
into one line and an exit code.
"""

import sys

from funnelkit.cli.common import app, run_app  # noqa: F401


def main() -> None:
    from funnelkit.cli import (  # noqa: F401  (register)
        capacity,
        evaluate,
        figures,
        offline,
        online,
        shipped,
    )

    sys.exit(run_app(sys.argv[1:]))
