"""How far is an ellipsoid swept along a segment from a polytope?  The QP, built
as plain arrays (no solver), and its certificate; any dimension ``d``.

The set is ``E(s) = {p : (p - c - s delta)' W^-1 (p - c - s delta) <= 1}`` for
``s`` in ``[s_lo, s_hi]`` (``delta = 0``, ``s`` in ``[0, 0]``: one ellipsoid).
With ``W^-1 = F F'``, ``w = F'(p - c)``, ``G = F'^-1`` and ``dw = F' delta``,

    minimize   |w - s dw|^2          over w in R^d, s in [s_lo, s_hi]
    subject to (a_k' G) w <= b_k - a_k . c     for every face k,

whose optimum ``value`` is the least ``(p - c - s delta)' W^-1 (...)`` over the
polytope: ``>= 1`` iff the swept ellipsoid misses it, and ``sqrt(value)`` is the
uniform scaling of ``W``'s ellipsoid at which it would touch (Drake's
``MinimumUniformScalingToTouch``).  This is :mod:`funnelkit.online.planning.qp`'s
QP (7) with the state reduced to its position shadow (the free coordinates'
minimum is the Schur complement, which is ``W^-1``), in ``d`` coordinates.

*Certificate.*  Any multipliers ``y >= 0`` aggregate the faces into one valid
half-space ``n . p <= beta`` (``n = sum y_k a_k``) that contains the polytope,
and the least value over a half-space has a closed form,
:func:`halfspace_value`.  That is a lower bound on ``value`` for *any* ``y``
(tight at the optimal dual), so a solver's answer is never trusted: a verdict
"clear" rests on the closed form alone.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: Free rows' bounds.
INFINITY = 1e30


@dataclass(frozen=True)
class SweptQP:
    """Values of one QP in the fixed sparsity of :func:`pattern` (``K`` faces, ``d``
    coordinates)."""

    Px: np.ndarray  # (2 d + 1,)
    Ax: np.ndarray  # (K d + 1,)
    l: np.ndarray  # (K + 1,)
    u: np.ndarray  # (K + 1,)
    row_scale: np.ndarray  # (K,) the factor each face row was divided by

    @property
    def size(self) -> tuple[int, int]:
        return len(self.row_scale), (len(self.Px) - 1) // 2


def pattern(K: int, d: int):
    """Sparsity of P (upper triangle) and A, as CSC matrices, for ``K`` faces in
    ``d`` coordinates (variables ``w (d)`` then ``s``)."""
    import scipy.sparse as sp

    rows = list(range(d)) + list(range(d + 1))
    cols = list(range(d)) + [d] * (d + 1)
    values = [2.0] * d + [0.0] * d + [2.0]
    P = sp.csc_matrix((values, (rows, cols)), shape=(d + 1, d + 1))
    a_rows = [r for _ in range(d) for r in range(K)] + [K]
    a_cols = [c for c in range(d) for _ in range(K)] + [d]
    A = sp.csc_matrix((np.ones(K * d + 1), (a_rows, a_cols)), shape=(K + 1, d + 1))
    return P, A


def whitening(W: np.ndarray, delta: np.ndarray):
    """``G = F'^-1`` and ``dw = F' delta`` for ``W^-1 = F F'`` (broadcast over leading axes)."""
    F = np.linalg.cholesky(np.linalg.inv(W))
    G = np.linalg.inv(np.swapaxes(F, -1, -2))
    dw = np.einsum("...ji,...j->...i", F, delta)
    return G, dw


def build_swept_qp(G, dw, normals, offsets, s_bounds=(0.0, 1.0)) -> SweptQP:
    """The QP for whitening ``G (d, d)``, ``dw (d,)`` and faces ``normals (K, d)``,
    ``offsets (K,)`` written relative to the centre ``c`` (``b_k - a_k . c``)."""
    rows = np.asarray(normals, dtype=float) @ G
    scale = np.linalg.norm(rows, axis=1)
    scale = np.where(scale > 0.0, scale, 1.0)
    rows = rows / scale[:, None]
    dw = np.asarray(dw, dtype=float)
    d = len(dw)
    Px = np.concatenate([np.full(d, 2.0), -2.0 * dw, [2.0 * float(dw @ dw)]])
    return SweptQP(
        Px=Px,
        Ax=np.concatenate([rows.T.ravel(), [1.0]]),
        l=np.concatenate([np.full(len(scale), -INFINITY), [s_bounds[0]]]),
        u=np.concatenate([np.asarray(offsets, dtype=float) / scale, [s_bounds[1]]]),
        row_scale=scale,
    )


def halfspace_value(normal, offset, W, delta, s_bounds=(0.0, 1.0)):
    """Least ``(p - s delta)' W^-1 (p - s delta)`` over ``{normal . p <= offset}``
    and ``s in s_bounds`` (positions relative to the centre), broadcast:

        ((min_s normal . s delta - offset)_+)^2 / (normal' W normal);

    ``inf`` for the empty set (``normal = 0``, ``offset < 0``), 0 for all of space."""
    normal = np.asarray(normal, dtype=float)
    along = np.einsum("...i,...i->...", normal, delta)
    spread = np.einsum("...i,...ij,...j->...", normal, W, normal)
    return halfspace_closed_form(along, offset, spread, s_bounds)


def halfspace_closed_form(along, offset, spread, s_bounds=(0.0, 1.0)):
    """:func:`halfspace_value` from its parts ``along = normal . delta`` and
    ``spread = normal' W normal`` (for callers that keep them)."""
    nearest = np.minimum(s_bounds[0] * along, s_bounds[1] * along) - offset
    gap = np.maximum(nearest, 0.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        value = np.where(spread > 0.0, gap * gap / spread, np.where(gap > 0.0, np.inf, 0.0))
    return value


def face_weights(qp: SweptQP, y) -> np.ndarray:
    """The multipliers ``y`` of the QP's scaled face rows as weights ``>= 0`` of the
    original faces (finite)."""
    K = len(qp.row_scale)
    weights = np.maximum(np.asarray(y[:K], dtype=float), 0.0) / qp.row_scale
    return np.where(np.isfinite(weights), weights, 0.0)


def aggregated_value(weights, normals, offsets, W, delta, s_bounds=(0.0, 1.0)) -> float:
    """The lower bound certified by face weights ``>= 0``: the faces summed with them
    are one half-space that contains the polytope (:func:`halfspace_value`).
    Sound for any weights ``>= 0``, wherever they came from."""
    weights = np.asarray(weights, dtype=float)
    if np.any(~np.isfinite(weights)) or np.any(weights < 0.0):
        weights = np.where(np.isfinite(weights), np.maximum(weights, 0.0), 0.0)
    normal = weights @ np.asarray(normals, dtype=float)
    offset = float(weights @ np.asarray(offsets, dtype=float))
    return float(halfspace_value(normal, offset, W, delta, s_bounds))


def certified_value(qp: SweptQP, y, normals, offsets, W, delta, s_bounds=(0.0, 1.0)) -> float:
    """The lower bound on the QP's value certified by face multipliers ``y``."""
    return aggregated_value(face_weights(qp, y), normals, offsets, W, delta, s_bounds)


def point_values(points, W_inv, delta, s_bounds=(0.0, 1.0)) -> np.ndarray:
    """``min_s (p - s delta)' W^-1 (p - s delta)`` of ``points (..., d)`` (relative to
    the centre): the value at a point, an upper bound on the QP's when the point
    is in the polytope."""
    points = np.asarray(points, dtype=float)
    Wd = W_inv @ delta
    dWd = float(delta @ Wd)
    s = (points @ Wd) / dWd if dWd > 0.0 else np.zeros(points.shape[:-1])
    s = np.clip(s, s_bounds[0], s_bounds[1])
    r = points - s[..., None] * delta
    return np.einsum("...i,ij,...j->...", r, W_inv, r)
