"""Clearance of nominal paths: the baseline planner's geometry, vectorised.

A funnel's nominal path is the polyline through its ``x0`` samples.  It is
simplified once per library (:func:`simplified_path`, Douglas-Peucker with
tolerance ``PATH_TOL``: every sample lies within ``PATH_TOL`` of the
simplified polyline, and every point of the polyline between two samples
lies within ``PATH_TOL`` of the simplified one), and the clearance reported
is the simplified path's distance minus ``PATH_TOL``, so it never exceeds
the polyline's.

:func:`path_clearance` gives, for many placed paths at once, the Euclidean
distance to the nearest known tree or wall, capped: a wall is a half-plane
(the signed distance is linear along a segment, so its least is at a
vertex); a tree is a convex polygon, met when a segment crosses it
(Cyrus-Beck clipping) and otherwise at an endpoint of a segment or a corner
of the tree.  Only pairs whose bounding boxes come within the cap are
computed, so the cost grows with the trees near the paths.
"""

from __future__ import annotations

import numpy as np

from funnelkit.online.world.walls import wall_distance

#: Tolerance (m) of the simplified nominal paths.
PATH_TOL = 0.01


def simplified_path(points: np.ndarray, tol: float = PATH_TOL) -> np.ndarray:
    """Douglas-Peucker: a sub-polyline of ``points (N, 2)`` within ``tol`` of every point."""
    points = np.asarray(points, dtype=float)
    keep = np.zeros(len(points), dtype=bool)
    keep[[0, -1]] = True
    stack = [(0, len(points) - 1)]
    while stack:
        i, j = stack.pop()
        if j <= i + 1:
            continue
        a, b = points[i], points[j]
        d = b - a
        rel = points[i + 1 : j] - a
        length2 = float(d @ d)
        s = np.clip(rel @ d / length2, 0.0, 1.0) if length2 > 0 else np.zeros(len(rel))
        dist = np.linalg.norm(rel - s[:, None] * d, axis=1)
        k = int(np.argmax(dist))
        if dist[k] > tol:
            keep[i + 1 + k] = True
            stack += [(i, i + 1 + k), (i + 1 + k, j)]
    return points[keep]


def padded_paths(paths: list[np.ndarray]) -> np.ndarray:
    """``(F, P, 2)``: polylines padded by repeating their last point."""
    P = max(len(p) for p in paths)
    out = np.empty((len(paths), P, 2))
    for f, p in enumerate(paths):
        out[f, : len(p)] = p
        out[f, len(p) :] = p[-1]
    return out


def _point_segment(px, py, ax, ay, dx, dy):
    """Distance from points ``p`` to segments ``a + s d`` (broadcast)."""
    dd = dx * dx + dy * dy
    with np.errstate(divide="ignore", invalid="ignore"):
        s = np.clip(((px - ax) * dx + (py - ay) * dy) / dd, 0.0, 1.0)
    s = np.where(dd > 0, s, 0.0)
    return np.hypot(px - ax - s * dx, py - ay - s * dy)


def path_clearance(world: np.ndarray, trees, cap: float, tol: float = PATH_TOL) -> np.ndarray:
    """Capped distance (m) from each placed polyline ``world (Q, P, 2)`` to the known
    trees and the walls of ``trees`` (a TreeSet), minus ``tol``; ``0``: it meets one,
    or goes behind the start edge (which is not a distance: paths start on it)."""
    Q = len(world)
    best = np.full(Q, float(cap) + tol)
    if len(trees.walls):
        best = np.minimum(best, np.min(wall_distance(trees.walls, world), axis=1))
    best = np.maximum(best, 0.0)
    if len(trees.start_edge):  # decides, does not rank: a path starts on the edge
        behind = np.min(wall_distance(trees.start_edge, world), axis=1) < 0.0
        best = np.where(behind, 0.0, best)
    if Q and len(trees):
        lo, hi = world.min(axis=1), world.max(axis=1)  # (Q, 2)
        c = trees.centers
        gap = np.maximum(np.maximum(lo[:, None] - c[None], c[None] - hi[:, None]), 0.0)
        near = np.hypot(gap[..., 0], gap[..., 1]) - trees.radii[None] < best[:, None]
        qi, ti = np.nonzero(near)
        if len(qi):
            # The distance from a path to a tree lies within its bounding disc's
            # radius of the distance to the disc's centre: keep only the pairs
            # whose lower bound beats every path's best upper bound.
            a, d = world[qi, :-1], np.diff(world[qi], axis=1)  # (C, S, 2)
            c = trees.centers[ti][:, None, :]
            centre = _point_segment(
                c[..., 0], c[..., 1], a[..., 0], a[..., 1], d[..., 0], d[..., 1]
            ).min(axis=1)  # (C,)
            r = trees.radii[ti]
            upper = best.copy()
            np.minimum.at(upper, qi, centre + r)
            keep = centre - r < upper[qi]
            qi, ti = qi[keep], ti[keep]
            np.minimum.at(best, qi, _pair_distance(world[qi], trees, ti))
    return np.maximum(best - tol, 0.0)


def _pair_distance(paths: np.ndarray, trees, ti: np.ndarray) -> np.ndarray:
    """Distance from polylines ``paths (C, P, 2)`` to trees ``ti (C,)``."""
    a, b = paths[:, :-1], paths[:, 1:]  # (C, S, 2)
    d = b - a
    n, off, mask = trees.normals[ti], trees.offsets[ti], trees.edge_mask[ti]  # (C, K, ...)
    # Cyrus-Beck: does a segment meet the polygon {n_k . p <= off_k}?
    num = off[:, None, :] - np.einsum("csi,cki->csk", a, n)  # s (n . d) <= num
    den = np.einsum("csi,cki->csk", d, n)
    m = mask[:, None, :]
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = num / den
    s_lo = np.max(np.where(m & (den < 0), ratio, 0.0), axis=2)
    s_hi = np.min(np.where(m & (den > 0), ratio, 1.0), axis=2)
    parallel_out = np.any(m & (den == 0) & (num < 0), axis=2)
    crosses = np.any((s_lo <= s_hi) & ~parallel_out, axis=1)  # (C,)
    # Disjoint convex sets: the distance is attained at an endpoint of one of them.
    v = trees.corners[ti]  # (C, K, 2), padding repeats the first corner
    e = np.roll(v, -1, axis=1) - v
    to_edges = _point_segment(  # every segment endpoint is a path vertex
        paths[:, :, None, 0], paths[:, :, None, 1],
        v[:, None, :, 0], v[:, None, :, 1], e[:, None, :, 0], e[:, None, :, 1],
    )  # (C, P, K)
    to_segments = _point_segment(
        v[:, None, :, 0], v[:, None, :, 1],
        a[:, :, None, 0], a[:, :, None, 1], d[:, :, None, 0], d[:, :, None, 1],
    )  # (C, S, K)
    dist = np.minimum(to_edges.min(axis=(1, 2)), to_segments.min(axis=(1, 2)))
    return np.where(crosses, 0.0, dist)
