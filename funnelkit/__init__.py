"""funnelkit: robust feedback motion planning with funnel libraries.

Majumdar and Tedrake, "Robust Online Motion Planning with Regions of Finite
Time Invariance".  The offline stage (``funnelkit.offline``) builds a verified
funnel library; the online stage (``funnelkit.online``) flies with it and
reads only the library file.

The Python API (:mod:`funnelkit.api`): :func:`load` or :func:`build` a
:class:`Library`, :meth:`Planner.replan` around obstacles to a :class:`Plan`,
and ask its :class:`PlannedFunnel` ``contains(state, t)`` and
``control(state, t)``.  Every error is a :class:`FunnelkitError`.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING

from funnelkit.core.errors import (
    ArgumentError,
    ConfigError,
    FunnelkitError,
    LibraryFormatError,
    NumericalError,
    OutputError,
    UnverifiedFunnelError,
)

__version__ = "0.1.0"

#: Public names and their modules, imported on first use so that ``import
#: funnelkit`` (the CLI, the build's worker processes) stays light.
_LAZY = {
    "Decision": "funnelkit.api",
    "Library": "funnelkit.api",
    "Plan": "funnelkit.api",
    "PlannedFunnel": "funnelkit.api",
    "Planner": "funnelkit.api",
    "Supervisor": "funnelkit.api",
    "build": "funnelkit.api",
    "load": "funnelkit.api",
    "ArrayValidationError": "funnelkit.core.arrays",
    "PolygonError": "funnelkit.online.world.geometry",
}

__all__ = [
    "Decision",
    "Library",
    "Plan",
    "PlannedFunnel",
    "Planner",
    "Supervisor",
    "build",
    "load",
    "FunnelkitError",
    "ArgumentError",
    "ArrayValidationError",
    "ConfigError",
    "LibraryFormatError",
    "NumericalError",
    "OutputError",
    "PolygonError",
    "UnverifiedFunnelError",
    "__version__",
]

if TYPE_CHECKING:
    from funnelkit.api import (  # noqa: F401
        Decision,
        Library,
        Plan,
        PlannedFunnel,
        Planner,
        Supervisor,
        build,
        load,
    )
    from funnelkit.core.arrays import ArrayValidationError  # noqa: F401
    from funnelkit.online.world.geometry import PolygonError  # noqa: F401


def __getattr__(name: str):
    if name in _LAZY:
        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'funnelkit' has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | set(_LAZY))
