"""Geometry every dimension shares (STYLE 15, LAYOUT ``core/``): convex
polytopes (:class:`HPolytope`), ellipsoids and their projections
(:class:`Ellipsoid`), rigid motions (:class:`RigidMotion`), and the small QP
that measures how far an ellipsoid swept along a segment is from a polytope
(:mod:`funnelkit.core.swept_qp`, solved through :mod:`funnelkit.core.osqp_adapter`).

The dimension always comes from the data: the same classes serve the plane's
2-D world and a quadrotor's 3-D one.
"""

from funnelkit.core.ellipsoid import Ellipsoid, TouchResult
from funnelkit.core.polytope import GeometryError, HPolytope
from funnelkit.core.rigid import RigidMotion

__all__ = ["Ellipsoid", "GeometryError", "HPolytope", "RigidMotion", "TouchResult"]
