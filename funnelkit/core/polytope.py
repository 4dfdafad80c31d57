"""Convex polyhedra ``{x : A x <= b}`` in any dimension (Drake's ``HPolyhedron``).

Rows of ``A`` are unit outward normals, so ``A x - b`` is each face's signed
distance.  A bounded polytope also carries its vertices (it is their convex
hull), which the exact prunes of the collision checks use; an unbounded one
(a wall: one half-space) has none.

:meth:`HPolytope.from_vertices` builds the convex hull of points (scipy's
Qhull) after checking them: finite, at least ``d + 1`` of them, and
full-dimensional (a flat obstacle has no inside and is refused, not silently
thickened).  Points inside the hull are dropped; the set is the same.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from funnelkit.core.errors import FunnelkitError

#: Faces whose normals and offsets agree to this (relative) are one face (Qhull
#: returns a square face of a box as two triangles).
FACE_MERGE_TOL = 1e-9
#: A hull whose volume is below this times its box's volume is flat.
FLAT_TOL = 1e-9


class GeometryError(FunnelkitError, ValueError):
    """A set's data are not what it needs (not finite, flat, wrong shape); the
    message says which and how."""


def _as_points(vertices) -> np.ndarray:
    try:
        v = np.array(vertices, dtype=float)
    except (TypeError, ValueError):
        raise GeometryError("vertices are not a list of points of numbers") from None
    if v.ndim != 2 or v.shape[1] < 1:
        raise GeometryError(f"expected a list of points (k, d), found shape {v.shape}")
    if not np.all(np.isfinite(v)):
        raise GeometryError("vertices hold NaN or infinite values")
    return v


@dataclass(frozen=True)
class HPolytope:
    """``{x : A x <= b}``, ``A (m, d)`` with unit rows; ``vertices (k, d)`` when
    bounded (the hull's vertices), else None.  Arrays are read-only."""

    A: np.ndarray
    b: np.ndarray
    vertices: np.ndarray | None = None
    center: np.ndarray = field(init=False, repr=False, compare=False)
    radius: float = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        A = np.array(self.A, dtype=float)
        b = np.array(self.b, dtype=float).reshape(-1)
        if A.ndim != 2 or len(A) != len(b) or A.shape[1] < 1:
            raise GeometryError(f"A, b: expected shapes (m, d) and (m,), found {A.shape} "
                                f"and {b.shape}")
        if not (np.all(np.isfinite(A)) and np.all(np.isfinite(b))):
            raise GeometryError("A, b: expected finite values, found NaN or inf")
        norms = np.linalg.norm(A, axis=1)
        if np.any(norms == 0.0):
            raise GeometryError("A: a row is zero (not a half-space)")
        A, b = A / norms[:, None], b / norms
        set_ = object.__setattr__
        for name, value in (("A", A), ("b", b)):
            value.setflags(write=False)
            set_(self, name, value)
        if self.vertices is not None:
            v = _as_points(self.vertices)
            if v.shape[1] != A.shape[1]:
                raise GeometryError(f"vertices: expected dimension {A.shape[1]}, found "
                                    f"{v.shape[1]}")
            v.setflags(write=False)
            set_(self, "vertices", v)
            middle = 0.5 * (v.min(axis=0) + v.max(axis=0))
            middle.setflags(write=False)
            set_(self, "center", middle)
            set_(self, "radius", float(np.max(np.linalg.norm(v - middle, axis=1))))
        else:
            set_(self, "center", None)
            set_(self, "radius", math.inf)

    # -- construction -------------------------------------------------------------------

    @classmethod
    def from_vertices(cls, vertices) -> HPolytope:
        """The convex hull of ``vertices (k, d)``, ``d >= 2`` (refused with a
        GeometryError when not finite or flat)."""
        from scipy.spatial import ConvexHull, QhullError

        v = _as_points(vertices)
        k, d = v.shape
        if d < 2:
            raise GeometryError(f"expected points of dimension 2 or more, found {d}")
        if k < d + 1:
            raise GeometryError(f"expected at least {d + 1} vertices in {d}-D, found {k}")
        # In the polytope's own frame (its box's centre), so that the verdict and the
        # faces do not depend on where the obstacle stands.
        middle = 0.5 * (v.min(axis=0) + v.max(axis=0))
        local = v - middle
        extent = v.max(axis=0) - v.min(axis=0)
        scale = max(1.0, float(np.max(np.abs(local))))
        if np.any(extent <= FLAT_TOL * scale):
            raise GeometryError("is flat (its vertices span no volume)")
        try:
            hull = ConvexHull(local)
        except QhullError:
            raise GeometryError("is flat (its vertices span no volume)") from None
        if hull.volume <= FLAT_TOL * float(np.prod(extent)):
            raise GeometryError("is flat (its vertices span no volume)")
        eq = hull.equations  # normal . x + offset <= 0 inside, unit normals
        A, b = _merge_faces(eq[:, :d], -eq[:, d])
        return cls(A, b + A @ middle, v[np.sort(hull.vertices)])

    @classmethod
    def from_box(cls, lo, hi) -> HPolytope:
        """The box ``lo <= x <= hi``."""
        lo, hi = np.asarray(lo, dtype=float), np.asarray(hi, dtype=float)
        d = len(lo)
        if not np.all(lo < hi):
            raise GeometryError(f"box: expected lo < hi, found {lo.tolist()} and {hi.tolist()}")
        corners = np.array(np.meshgrid(*[(lo[i], hi[i]) for i in range(d)], indexing="ij"))
        eye = np.eye(d)
        return cls(np.vstack([eye, -eye]), np.concatenate([hi, -lo]),
                   corners.reshape(d, -1).T)

    @classmethod
    def halfspace(cls, normal, offset) -> HPolytope:
        """``{x : normal . x <= offset}`` (unbounded: no vertices)."""
        return cls(np.atleast_2d(np.asarray(normal, dtype=float)), [float(offset)])

    # -- questions ----------------------------------------------------------------------

    def ambient_dimension(self) -> int:
        return int(self.A.shape[1])

    def is_bounded(self) -> bool:
        return self.vertices is not None

    def point_in_set(self, x, tol: float = 0.0) -> np.ndarray:
        """Whether each of ``x (..., d)`` satisfies ``A x <= b + tol`` (boundary counts)."""
        x = np.asarray(x, dtype=float)
        return np.all(x @ self.A.T <= self.b + tol, axis=-1)

    def signed_distance_bound(self, x) -> np.ndarray:
        """``max_k (a_k . x - b_k)``: 0 or less inside; outside, a lower bound on the
        Euclidean distance to the set (exact for a half-space)."""
        return np.max(np.asarray(x, dtype=float) @ self.A.T - self.b, axis=-1)

    def bounding_box(self) -> tuple[np.ndarray, np.ndarray]:
        if self.vertices is None:
            raise GeometryError("an unbounded polytope has no bounding box")
        return self.vertices.min(axis=0), self.vertices.max(axis=0)

    def intersects_with(self, other) -> bool:
        """Whether the two sets share a point: for a polytope, a linear feasibility
        problem (HiGHS); for an :class:`~funnelkit.core.ellipsoid.Ellipsoid`, its
        certified touch test."""
        if isinstance(other, HPolytope):
            from scipy.optimize import linprog

            if other.ambient_dimension() != self.ambient_dimension():
                raise GeometryError("intersects_with: the sets differ in dimension")
            A = np.vstack([self.A, other.A])
            b = np.concatenate([self.b, other.b])
            result = linprog(np.zeros(A.shape[1]), A_ub=A, b_ub=b, bounds=(None, None),
                             method="highs")
            return result.status == 0
        return other.intersects_with(self)

    def transformed(self, motion) -> HPolytope:
        """The image under a :class:`~funnelkit.core.rigid.RigidMotion` ``x -> R x + t``:
        ``{y : (A R') y <= b + A R' t}``."""
        A = self.A @ motion.rotation.T
        b = self.b + A @ motion.translation
        vertices = None if self.vertices is None else motion.apply(self.vertices)
        return HPolytope(A, b, vertices)

    def grown(self, distance: float) -> HPolytope:
        """Every face pushed out by ``distance >= 0``: a polytope that contains the
        set's Minkowski sum with a ball of that radius (the corners' vertices are
        not moved, so the result carries no vertices)."""
        return HPolytope(self.A, self.b + float(distance))


def _merge_faces(A: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The distinct faces of a hull's facet equations (coplanar facets merged)."""
    key = np.column_stack([A, b])
    scale = np.ones(key.shape[1])
    scale[-1] = max(1.0, float(np.max(np.abs(b), initial=0.0)))
    same = np.max(np.abs(key[:, None, :] - key[None, :, :]) / scale, axis=-1) <= FACE_MERGE_TOL
    first = np.argmax(same, axis=1)  # the first face each face coincides with
    keep = first == np.arange(len(key))
    return A[keep], b[keep]
