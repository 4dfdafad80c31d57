"""Geometry every dimension shares (STYLE 15, LAYOUT ``core/``): convex
polytopes (:class:`HPolytope`), ellipsoids and their projections
(:class:`Ellipsoid`), rigid motions (:class:`RigidMotion`), and the small QP
that measures how far an ellipsoid swept along a segment is from a polytope
(:mod:`funnelkit.core.swept_qp`, solved through :mod:`funnelkit.core.osqp_adapter`).

The dimension always comes from the data: the same classes serve the plane's
2-D world and a quadrotor's 3-D one.
"""

import importlib

#: The geometry classes and their modules, imported on first use: ``import
#: funnelkit`` reaches ``core.errors`` and must not need numpy.
_LAZY = {"Ellipsoid": "ellipsoid", "TouchResult": "ellipsoid", "GeometryError": "polytope",
         "HPolytope": "polytope", "RigidMotion": "rigid"}

__all__ = ["Ellipsoid", "GeometryError", "HPolytope", "RigidMotion", "TouchResult"]


def __getattr__(name: str):
    if name in _LAZY:
        return getattr(importlib.import_module(f"funnelkit.core.{_LAZY[name]}"), name)
    raise AttributeError(f"module 'funnelkit.core' has no attribute {name!r}")
