"""Plane geometry: convex polygons as half-planes, distances, containment.

Polygons are ``(k, 2)`` arrays of vertices, convex and counter-clockwise;
their half-plane form is ``A p <= b`` with unit outward normals ``A``.
"""

from __future__ import annotations

import math

import numpy as np

from funnelkit.core.errors import FunnelkitError

#: Cross products of consecutive edges below -this (relative) count as a right turn.
CONVEXITY_TOL = 1e-9


class PolygonError(FunnelkitError):
    """A polygon is not convex and counter-clockwise; ``reason`` says how."""

    def __init__(self, reason: str, index: int | None = None):
        self.reason = reason
        self.index = index
        super().__init__(reason if index is None else f"obstacles[{index}]: {reason}")


def validate_polygon(vertices) -> np.ndarray:
    """Return the vertices as a read-only ``(k, 2)`` array or raise PolygonError."""
    try:
        v = np.array(vertices, dtype=float)
    except (TypeError, ValueError):
        raise PolygonError("vertices are not a list of [x, y] pairs of numbers") from None
    if v.ndim != 2 or v.shape[1] != 2:
        raise PolygonError(f"expected a list of [x, y] pairs, found shape {v.shape}")
    if len(v) < 3:
        raise PolygonError(f"expected at least 3 vertices, found {len(v)}")
    if not np.all(np.isfinite(v)):
        raise PolygonError("vertices hold NaN or infinite values")
    # In the polygon's own frame (its box's centre), so that the verdict and the
    # tolerances do not depend on where the tree stands (a tree 1 km away is as
    # valid as the same tree at the origin).
    local = v - 0.5 * (v.min(axis=0) + v.max(axis=0))
    edges = np.roll(v, -1, axis=0) - v
    lengths = np.hypot(edges[:, 0], edges[:, 1])
    scale = max(1.0, float(np.max(np.abs(local))))
    if np.any(lengths <= 1e-12 * scale):
        raise PolygonError("has repeated consecutive vertices")
    nxt = np.roll(edges, -1, axis=0)
    cross = edges[:, 0] * nxt[:, 1] - edges[:, 1] * nxt[:, 0]
    dot = np.sum(edges * nxt, axis=1)
    tol = CONVEXITY_TOL * scale * scale
    turning = float(np.sum(np.arctan2(cross, dot)))
    area = 0.5 * float(np.sum(local[:, 0] * np.roll(local[:, 1], -1)
                              - np.roll(local[:, 0], -1) * local[:, 1]))
    if np.all(cross <= tol) and area < 0:
        raise PolygonError("vertices are clockwise; list them counter-clockwise")
    if np.any(cross < -tol) or abs(turning - 2.0 * math.pi) > 1e-6:
        raise PolygonError("is not convex")
    if area <= tol:
        raise PolygonError("has zero area")
    v.setflags(write=False)
    return v


def _maybe_bad(V: np.ndarray) -> np.ndarray:
    """``(T,)``: which of the polygons ``V (T, k, 2)`` may fail :func:`validate_polygon`
    (its checks, vectorised; a polygon flagged here is checked again one by one)."""
    with np.errstate(invalid="ignore", over="ignore"):
        finite = np.all(np.isfinite(V), axis=(1, 2))
        V = np.where(finite[:, None, None], V, 0.0)
        local = V - 0.5 * (V.min(axis=1) + V.max(axis=1))[:, None]
        edges = np.roll(V, -1, axis=1) - V
        lengths = np.hypot(edges[..., 0], edges[..., 1])
        scale = np.maximum(1.0, np.max(np.abs(local), axis=(1, 2)))
        nxt = np.roll(edges, -1, axis=1)
        cross = edges[..., 0] * nxt[..., 1] - edges[..., 1] * nxt[..., 0]
        dot = np.sum(edges * nxt, axis=-1)
        tol = CONVEXITY_TOL * scale * scale
        turning = np.sum(np.arctan2(cross, dot), axis=1)
        area = 0.5 * np.sum(local[..., 0] * np.roll(local[..., 1], -1, axis=1)
                            - np.roll(local[..., 0], -1, axis=1) * local[..., 1], axis=1)
        # A margin on each test, so that rounding never lets a bad polygon through.
        return (
            ~finite
            | np.any(lengths <= 2e-12 * scale[:, None], axis=1)
            | np.any(cross < -0.5 * tol[:, None], axis=1)
            | (np.abs(turning - 2.0 * math.pi) > 0.5e-6)
            | (area <= 2.0 * tol)
        )


def validate_polygons(polygons) -> tuple[np.ndarray, ...]:
    """:func:`validate_polygon` of each polygon, batched by vertex count (a forest
    of 100k trees is checked in well under a second); the error is the first bad
    polygon's, with its index."""
    arrays, suspects = [], []
    for i, vertices in enumerate(polygons):
        try:
            v = np.array(vertices, dtype=float)
        except (TypeError, ValueError):
            v = None  # validate_polygon says why, if no earlier polygon is bad
        arrays.append(v)
        if v is None or v.ndim != 2 or v.shape[1] != 2 or len(v) < 3:
            suspects.append(i)
    groups: dict[int, list[int]] = {}
    for i, v in enumerate(arrays):
        if v is not None and v.ndim == 2 and v.shape[1] == 2 and len(v) >= 3:
            groups.setdefault(len(v), []).append(i)
    for index in groups.values():
        flags = _maybe_bad(np.stack([arrays[i] for i in index]))
        suspects.extend(np.asarray(index)[flags].tolist())
    for i in sorted(suspects):
        try:
            validate_polygon(polygons[i] if arrays[i] is None else arrays[i])
        except PolygonError as exc:
            raise PolygonError(exc.reason, i) from None
    for v in arrays:
        v.setflags(write=False)
    return tuple(arrays)


def halfplanes(vertices: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unit outward normals ``A (k, 2)`` and offsets ``b (k,)``: inside iff ``A p <= b``."""
    edges = np.roll(vertices, -1, axis=0) - vertices
    normals = np.stack([edges[:, 1], -edges[:, 0]], axis=1)
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    return normals, np.sum(normals * vertices, axis=1)


def contains_point(A: np.ndarray, b: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Whether each of ``points (..., 2)`` lies in ``{A p <= b}`` (boundary counts)."""
    return np.all(np.einsum("...j,kj->...k", points, A) <= b, axis=-1)


def distance_to_polygon(vertices: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Euclidean distance from ``points (..., 2)`` to a convex polygon (0 inside)."""
    points = np.asarray(points, dtype=float)
    A, b = halfplanes(vertices)
    start = vertices
    edge = np.roll(vertices, -1, axis=0) - vertices
    rel = points[..., None, :] - start
    s = np.clip(np.sum(rel * edge, axis=-1) / np.sum(edge * edge, axis=-1), 0.0, 1.0)
    closest = start + s[..., None] * edge
    dist = np.min(np.linalg.norm(points[..., None, :] - closest, axis=-1), axis=-1)
    return np.where(contains_point(A, b, points), 0.0, dist)


def rotation(angle: float) -> np.ndarray:
    """Counter-clockwise rotation of the x-y plane by ``angle`` radians."""
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s], [s, c]])


def clip_halfplane(vertices: np.ndarray, normal: np.ndarray, offset: float) -> np.ndarray:
    """The part of a convex polygon in ``{normal . p <= offset}`` (may be empty)."""
    out = []
    k = len(vertices)
    side = vertices @ normal - offset
    for i in range(k):
        j = (i + 1) % k
        if side[i] <= 0:
            out.append(vertices[i])
        if (side[i] < 0 < side[j]) or (side[j] < 0 < side[i]):
            a = side[i] / (side[i] - side[j])
            out.append(vertices[i] + a * (vertices[j] - vertices[i]))
    return np.array(out).reshape(-1, 2)
