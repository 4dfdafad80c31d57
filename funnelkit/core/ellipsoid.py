"""Ellipsoids ``{x : (x - c)' P (x - c) <= 1}`` in any dimension (Drake's
``Hyperellipsoid``), their shadows, and how far one may grow before it touches
a polytope.

*Projection.*  The shadow of ``{x : (x - c)' P (x - c) <= 1}`` on coordinates
``I`` is ``{y : (y - c_I)' ((P^-1)_II)^-1 (y - c_I) <= 1}``: the support
function of an ellipsoid is ``h(u) = c.u + sqrt(u' P^-1 u)``, and a projection
keeps the support in the kept directions.  A funnel section ``V <= rho`` is the
ellipsoid ``P = S / rho``; its position shadow has ``P^-1 = rho (S^-1)_pp``.

*Touching.*  :func:`touch_value` is the least ``(p - c - s delta)' P (...)`` over
a polytope and ``s`` in ``[0, 1]`` (``delta = 0``: the ellipsoid itself; then it
is the square of ``MinimumUniformScalingToTouch``): exact closed forms for
half-spaces, exact witnesses and bounds from the faces and vertices, then the QP
of :mod:`funnelkit.core.swept_qp` with a certificate.  The result's ``lower``
is certified (never the solver's word); ``upper`` is the value at a point of
the polytope (exact), or the solver's optimum when flagged ``upper_from_solver``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from funnelkit.core.polytope import GeometryError, HPolytope
from funnelkit.core.swept_qp import (
    aggregated_value,
    build_swept_qp,
    face_weights,
    halfspace_value,
    point_values,
    whitening,
)

#: Lower and upper bounds this close (relative) count as the exact value.
EXACT_GAP = 1e-9


@dataclass(frozen=True)
class TouchResult:
    """``lower <= value <= upper`` for ``value`` the least ``(p - c)' P (p - c)``
    over the polytope (swept along ``delta`` when one was given); ``lower`` is
    certified.  ``qp``: whether OSQP was asked."""

    lower: float
    upper: float
    qp: bool = False
    upper_from_solver: bool = False
    #: The QP's face multipliers as weights ``>= 0`` (when it ran): they certify a
    #: lower bound for this polytope wherever it is moved (``aggregated_value``).
    weights: np.ndarray | None = field(default=None, compare=False, repr=False)

    @property
    def scaling(self) -> float:
        """A certified lower bound on the uniform scaling at which the sets touch."""
        return math.sqrt(max(self.lower, 0.0))

    def misses(self, threshold: float = 1.0) -> bool:
        """Certified: the ellipsoid scaled by ``sqrt(threshold)`` misses the polytope."""
        return self.lower >= threshold


@dataclass(frozen=True)
class Ellipsoid:
    """``{x : (x - center)' P (x - center) <= 1}``, ``P`` symmetric positive definite."""

    center: np.ndarray
    P: np.ndarray
    W: np.ndarray = field(init=False, repr=False, compare=False)  # P^-1

    def __post_init__(self):
        c = np.array(self.center, dtype=float).reshape(-1)
        P = np.array(self.P, dtype=float)
        d = len(c)
        if P.shape != (d, d):
            raise GeometryError(f"P: expected shape ({d}, {d}), found {P.shape}")
        if not (np.all(np.isfinite(c)) and np.all(np.isfinite(P))):
            raise GeometryError("center, P: expected finite values, found NaN or inf")
        if np.max(np.abs(P - P.T), initial=0.0) > 1e-9 * max(1.0, np.max(np.abs(P))):
            raise GeometryError("P: expected a symmetric matrix")
        P = 0.5 * (P + P.T)
        if np.linalg.eigvalsh(P)[0] <= 0.0:
            raise GeometryError("P: expected a positive definite matrix")
        W = np.linalg.inv(P)
        W = 0.5 * (W + W.T)
        for name, value in (("center", c), ("P", P), ("W", W)):
            value.setflags(write=False)
            object.__setattr__(self, name, value)

    @classmethod
    def from_shape_inverse(cls, center, W) -> Ellipsoid:
        """The ellipsoid ``{x : (x - c)' W^-1 (x - c) <= 1}`` (``W``: semi-axes squared)."""
        return cls(center, np.linalg.inv(np.asarray(W, dtype=float)))

    @classmethod
    def ball(cls, center, radius: float) -> Ellipsoid:
        center = np.asarray(center, dtype=float)
        return cls(center, np.eye(len(center)) / float(radius) ** 2)

    def ambient_dimension(self) -> int:
        return len(self.center)

    def point_in_set(self, x, tol: float = 0.0) -> np.ndarray:
        r = np.asarray(x, dtype=float) - self.center
        return np.einsum("...i,ij,...j->...", r, self.P, r) <= 1.0 + tol

    def projection(self, indices) -> Ellipsoid:
        """The shadow on coordinates ``indices`` (see the module docstring)."""
        idx = list(indices)
        return Ellipsoid.from_shape_inverse(self.center[idx], self.W[np.ix_(idx, idx)])

    def half_widths(self) -> np.ndarray:
        """Half the bounding box's widths: ``sqrt(diag P^-1)``."""
        return np.sqrt(np.diag(self.W))

    def bounding_radius(self) -> float:
        return float(np.sqrt(np.linalg.eigvalsh(self.W)[-1]))

    def transformed(self, motion) -> Ellipsoid:
        """The image under a rigid motion ``x -> R x + t``."""
        R = motion.rotation
        return Ellipsoid.from_shape_inverse(motion.apply(self.center), R @ self.W @ R.T)

    def minkowski_cover(self, radius: float) -> Ellipsoid:
        """An ellipsoid containing this one (+) a ball of ``radius``:
        ``(1 + 1/l) W + (1 + l) r^2 I`` with the trace-optimal ``l``
        (contains the sum for every ``l > 0``)."""
        return Ellipsoid.from_shape_inverse(self.center, inflate_shape(self.W, radius))

    def minimum_uniform_scaling_to_touch(self, polytope: HPolytope, solver=None) -> TouchResult:
        """How far this ellipsoid may grow about its centre before it touches
        ``polytope``: bounds on ``min (y - c)' P (y - c)`` over it (``scaling``
        is the square root).  A QP (OSQP) only when closed forms do not decide."""
        d = self.ambient_dimension()
        return touch_value(self.W, self.center, np.zeros(d), polytope, solver, s_bounds=(0.0, 0.0))

    def intersects_with(self, other, solver=None) -> bool:
        """Whether this ellipsoid and a polytope share a point; "no" only when
        certified (so a "yes" within the QP's tolerance of touching may be a near miss)."""
        if not isinstance(other, HPolytope):
            raise TypeError(f"intersects_with: expected an HPolytope, found {type(other).__name__}")
        return not self.minimum_uniform_scaling_to_touch(other, solver).misses(1.0)


def inflate_shape(W: np.ndarray, radius: float) -> np.ndarray:
    """``(1 + 1/l) W + (1 + l) r^2 I``, ``l = sqrt(tr W / (d r^2))``: a shape whose
    ellipsoid contains ``W``'s (+) a ball of radius ``r`` (broadcast over ``W``)."""
    radius = float(radius)
    if radius <= 0.0:
        return np.array(W, dtype=float, copy=True)
    W = np.asarray(W, dtype=float)
    d = W.shape[-1]
    lam = np.sqrt(np.trace(W, axis1=-2, axis2=-1) / (d * radius**2))[..., None, None]
    return (1.0 + 1.0 / lam) * W + (1.0 + lam) * radius**2 * np.eye(d)


def touch_value(W, center, delta, polytope: HPolytope, solver=None, threshold=None,
                s_bounds=(0.0, 1.0), W_inv=None, whitened=None) -> TouchResult:
    """Bounds on the least ``(p - c - s delta)' W^-1 (p - c - s delta)`` over
    ``p`` in ``polytope`` and ``s`` in ``s_bounds``.

    With ``threshold`` set, stops as soon as the bounds decide ``value >=
    threshold`` or ``value < threshold``; otherwise runs to the exact value
    (within the QP's tolerance, certified from below).  ``W_inv`` and ``whitened``
    (``G, dw`` of :func:`~funnelkit.core.swept_qp.whitening`): the caller's, when it
    has computed them once."""
    W = np.asarray(W, dtype=float)
    center = np.asarray(center, dtype=float)
    delta = np.asarray(delta, dtype=float)
    A = polytope.A
    beta = polytope.b - A @ center
    faces = halfspace_value(A, beta, W, delta, s_bounds)
    lower = float(np.max(faces))
    if len(A) == 1:  # a half-space: the closed form is exact
        return TouchResult(lower, lower)
    upper = math.inf
    if _segment_meets(A, beta, delta, s_bounds):
        return TouchResult(0.0, 0.0)
    W_inv = np.linalg.inv(W) if W_inv is None else W_inv
    if polytope.vertices is not None:
        upper = float(np.min(point_values(polytope.vertices - center, W_inv, delta, s_bounds)))
    if _decided(lower, upper, threshold):
        return TouchResult(lower, upper)
    if solver is None:
        from funnelkit.core.osqp_adapter import OsqpSweptSolver

        solver = OsqpSweptSolver()
    G, dw = whitening(W, delta) if whitened is None else whitened
    qp = build_swept_qp(G, dw, A, beta, s_bounds)
    y, objective, status = solver.solve(qp)
    weights = face_weights(qp, y)
    lower = max(lower, aggregated_value(weights, A, beta, W, delta, s_bounds))
    from_solver = False
    if status == "solved" and math.isfinite(objective) and objective < upper:
        upper, from_solver = max(objective, lower), True
    return TouchResult(lower, max(upper, lower), qp=True, upper_from_solver=from_solver,
                       weights=weights)


def _decided(lower: float, upper: float, threshold) -> bool:
    if math.isfinite(upper) and upper - lower <= EXACT_GAP * max(upper, 1.0):
        return True
    return threshold is not None and (lower >= threshold or upper < threshold)


def _segment_meets(A, beta, delta, s_bounds) -> bool:
    """Whether the centre segment ``s delta``, ``s in s_bounds``, meets ``{A p <= beta}``
    (Cyrus-Beck clipping of the segment by each face)."""
    along = A @ delta
    lo, hi = float(s_bounds[0]), float(s_bounds[1])
    for a_k, b_k in zip(along, beta):
        if a_k > 0.0:
            hi = min(hi, b_k / a_k)
        elif a_k < 0.0:
            lo = max(lo, b_k / a_k)
        elif b_k < 0.0:
            return False
    return lo <= hi
