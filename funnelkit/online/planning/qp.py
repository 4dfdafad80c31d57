"""QP (7) for one swept section and one tree, built as plain arrays (no solver).

In the whitened variables of :mod:`funnelkit.online.planning.sections`, for a section
with data ``(G, d)`` and a tree with own-frame rows ``a_k . p <= beta_k``
(positions relative to the section origin ``x0_i``):

    minimize   |w - s d|^2 = V(x, t_k) / rho_k
    over       w in R^4, s in [s_lo, s_hi]
    subject to (a_k' G) w <= beta_k   for every edge k.

``s in [0, 1]`` is the swept section; ``s = 0`` is the paper's QP (7) at the
sample itself.  The optimum ``V*/rho_k`` is at least 1 iff the section misses
the tree.  The problem always has the same sparsity (P: the ``w`` diagonal and
the ``s`` column; A: ``K`` dense polygon rows over ``w`` plus the ``s`` row),
so one OSQP set-up serves every QP of a replan.

The verdict does not trust the solver: any multipliers ``y >= 0`` aggregate
the tree's rows into one valid half-plane ``n . p <= beta`` (``n = sum y_k a_k``),
and the least ``V/rho`` over that half-plane and the segment is the closed form
:func:`halfplane_bound`.  That is a lower bound on ``V*/rho`` for *any* ``y``,
tight at the optimal dual; the section is declared clear only when the bound
is at least 1.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: Rows scaled to unit norm; padding rows are free (bounds -inf..inf).
INFINITY = 1e30


@dataclass(frozen=True)
class SectionQP:
    """Data of one QP in the fixed sparsity pattern (values only)."""

    Px: np.ndarray  # (9,)
    Ax: np.ndarray  # (4 K + 1,)
    l: np.ndarray  # (K + 1,)
    u: np.ndarray  # (K + 1,)
    row_scale: np.ndarray  # (K,) the factor each polygon row was divided by


def pattern(K: int):
    """Sparsity of P (upper triangle) and A for ``K`` polygon rows, as CSC matrices."""
    import scipy.sparse as sp

    rows = list(range(4)) + [0, 1, 2, 3, 4]
    cols = list(range(4)) + [4, 4, 4, 4, 4]
    values = [2.0] * 4 + [0.0] * 4 + [2.0]  # a convex placeholder: 2 I
    P = sp.csc_matrix((values, (rows, cols)), shape=(5, 5))
    a_rows = [r for c in range(4) for r in range(K)] + [K]
    a_cols = [c for c in range(4) for r in range(K)] + [4]
    A = sp.csc_matrix((np.ones(4 * K + 1), (a_rows, a_cols)), shape=(K + 1, 5))
    return P, A


def build_section_qp(G, d, normals, offsets, mask, s_bounds=(0.0, 1.0)) -> SectionQP:
    """Values of QP (7) for one section (``G (2, 4)``, ``d (4,)``) and one tree
    (``normals (K, 2)``, ``offsets (K,)`` relative to the section origin, ``mask (K,)``)."""
    rows = normals @ G  # (K, 4)
    scale = np.linalg.norm(rows, axis=1)
    scale = np.where(mask & (scale > 0), scale, 1.0)
    rows = np.where(mask[:, None], rows / scale[:, None], 0.0)
    upper = np.where(mask, offsets / scale, INFINITY)
    lower = np.full(len(offsets), -INFINITY)
    Px = np.concatenate([[2.0, 2.0, 2.0, 2.0], -2.0 * d, [2.0 * float(d @ d)]])
    Ax = np.concatenate([rows.T.ravel(), [1.0]])
    return SectionQP(
        Px=Px,
        Ax=Ax,
        l=np.concatenate([lower, [s_bounds[0]]]),
        u=np.concatenate([upper, [s_bounds[1]]]),
        row_scale=scale,
    )


def halfplane_bound(normal, offset, W, delta_pos, s_bounds=(0.0, 1.0)):
    """Least ``V/rho`` over the half-plane ``normal . p <= offset`` for the
    section of shadow ``W (2, 2)`` whose centre runs over ``s * delta_pos``,
    ``s in s_bounds``.  Broadcasts over leading axes.

    ``((min_s normal . c(s) - offset)_+)^2 / (normal' W normal)``; 0 when
    ``normal = 0``.
    """
    normal = np.asarray(normal, dtype=float)
    along = np.einsum("...i,...i->...", normal, delta_pos)
    nearest = np.minimum(s_bounds[0] * along, s_bounds[1] * along) - offset
    spread = np.einsum("...i,...ij,...j->...", normal, W, normal)
    gap = np.maximum(nearest, 0.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        out = np.where(spread > 0.0, gap * gap / spread, 0.0)
    return out


def certified_bound(qp: SectionQP, y, normals, offsets, mask, W, delta_pos, s_bounds=(0.0, 1.0)):
    """The lower bound certified by multipliers ``y`` of the polygon rows."""
    y = np.where(mask, np.maximum(np.asarray(y[: len(mask)], dtype=float), 0.0), 0.0)
    weights = y / qp.row_scale
    normal = weights @ normals
    offset = float(weights @ np.where(mask, offsets, 0.0))
    return float(halfplane_bound(normal, offset, W, delta_pos, s_bounds))
