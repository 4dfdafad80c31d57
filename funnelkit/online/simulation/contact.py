"""Does the body touch an obstacle?  The flight's judgement in any dimension.

The body is a ball of radius ``r`` (the model's ``body_radius``; 0 for the 2-D
models, points) about the position.  Its clearance to a convex polytope is the
distance from the position to the polytope minus ``r``; a clearance ``<= 0`` is a
collision.  The distance is bounded from below by the largest face value
``max_k (a_k . p - b_k)`` (unit normals; exact when the nearest point lies on a
face's interior); when that bound does not already clear the ball, the exact
distance comes from :func:`funnelkit.core.ellipsoid.touch_value` (a certified
lower bound, so a touch is never missed).  The reported clearance is a lower
bound on the true one.
"""

from __future__ import annotations

import math

import numpy as np

from funnelkit.core.ellipsoid import touch_value
from funnelkit.core.osqp_adapter import OsqpSweptSolver

#: Face bounds farther than this (m) beyond the ball are logged without a QP.
EXACT_WITHIN_M = 0.5


class BodyContact:
    def __init__(self, body_radius: float, solver: OsqpSweptSolver | None = None):
        self.radius = float(body_radius)
        self.solver = solver or OsqpSweptSolver()

    def clearance(self, polytope, position) -> float:
        """A lower bound (m) on the gap between the ball at ``position`` and ``polytope``."""
        p = np.asarray(position, dtype=float)
        face = float(np.max(polytope.A @ p - polytope.b))
        if face > self.radius + EXACT_WITHIN_M or face <= 0.0:
            return face - self.radius  # inside (face <= 0): the centre is in the obstacle
        d = len(p)
        result = touch_value(np.eye(d), p, np.zeros(d), polytope, self.solver,
                             s_bounds=(0.0, 0.0))
        return max(face, math.sqrt(max(result.lower, 0.0))) - self.radius
