"""The exact prune's cheap bounds on ``V*/rho`` for the (placement, tree,
section) candidates that :class:`~funnelkit.online.planning.collision.CollisionChecker`'s
boxes leave: the trees moved into each placement's own frame, the candidates
as columns, stages A and B (the centre segment and the edge half-planes) and
stage C (the nearest vertex and the foot of the best edge).  See
:mod:`funnelkit.online.planning.collision` for the argument."""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np

#: Columns of the packed section table.
COLUMNS = (
    "ox",
    "oy",
    "dx",
    "dy",
    "w00",
    "w01",
    "w11",
    "i00",
    "i01",
    "i11",
    "grow",
    "reach",
    "interval_end",
)
OX, OY, DX, DY, W00, W01, W11, I00, I01, I11, GROW, REACH, IEND = range(len(COLUMNS))

#: Slack (m) within which a foot point counts as on the tree (witnesses only
#: ever make a check more conservative).
FOOT_TOL = 1e-9


@dataclass(frozen=True)
class OwnFrameTrees:
    """Each near pair's tree in its placement's own frame ``(P, K)``: the edge
    normals, the corners, the corners' push-out directions and the offsets."""

    nx: np.ndarray
    ny: np.ndarray
    vx: np.ndarray
    vy: np.ndarray
    bx: np.ndarray
    by: np.ndarray
    b: np.ndarray


def trees_in_own_frame(batch, trees, qi, ti) -> OwnFrameTrees:
    """2. the tree's half-planes and corners in the own frame (per pair)."""
    cos, sin = np.cos(batch.turn), np.sin(batch.turn)
    px, py = batch.position[:, 0], batch.position[:, 1]
    sx, sy = batch.start[:, 0], batch.start[:, 1]
    tp = trees.pack[ti]  # (P, K, 7): nx, ny, b, corner x, corner y, push x, push y
    c_, s_ = cos[qi][:, None], sin[qi][:, None]
    nx, ny = tp[..., 0], tp[..., 1]
    nxo, nyo = c_ * nx - s_ * ny, s_ * nx + c_ * ny
    ux, uy = tp[..., 3] - px[qi, None], tp[..., 4] - py[qi, None]
    vxo = c_ * ux - s_ * uy + sx[qi, None]
    vyo = s_ * ux + c_ * uy + sy[qi, None]
    bxo = c_ * tp[..., 5] - s_ * tp[..., 6]
    byo = s_ * tp[..., 5] + c_ * tp[..., 6]
    b_pair = (
        tp[..., 2]
        - (nx * px[qi, None] + ny * py[qi, None])
        + nxo * sx[qi, None]
        + nyo * sy[qi, None]
    )
    return OwnFrameTrees(nxo, nyo, vxo, vyo, bxo, byo, b_pair)


@dataclass(frozen=True)
class Candidates:
    """The (placement, tree, section) triples the boxes leave, one row each: the
    pair, placement, forest-set tree and section indices ``(C,)``; the tree's
    own-frame half-planes relative to the section's origin ``x0_i`` and pushed
    out by ``eps`` (``nx, ny, beta``, the edge ``mask`` and ``along = n . d``,
    ``(C, K)``); the section's columns and ``e = eps`` ``(C, 1)``."""

    pair: np.ndarray
    q: np.ndarray
    tree: np.ndarray
    section: np.ndarray
    nx: np.ndarray
    ny: np.ndarray
    beta: np.ndarray
    mask: np.ndarray
    along: np.ndarray
    ox: np.ndarray
    oy: np.ndarray
    dx: np.ndarray
    dy: np.ndarray
    w00: np.ndarray
    w01: np.ndarray
    w11: np.ndarray
    i00: np.ndarray
    i01: np.ndarray
    i11: np.ndarray
    e: np.ndarray

    @classmethod
    def of(cls, own: OwnFrameTrees, sp, eps, pi, mi, qi, ti, trees) -> Candidates:
        cq, ct = qi[pi], ti[pi]
        sc = sp[pi, mi]  # (C, columns)
        col = [sc[:, k, None] for k in range(len(COLUMNS))]
        ox, oy, dx, dy = col[OX], col[OY], col[DX], col[DY]
        e_c = eps[pi, mi][:, None]
        nxc, nyc, mask = own.nx[pi], own.ny[pi], trees.edge_mask[ct]
        beta = own.b[pi] - (nxc * ox + nyc * oy) + e_c
        along = nxc * dx + nyc * dy
        return cls(pi, cq, ct, mi, nxc, nyc, beta, mask, along, ox, oy, dx, dy, col[W00],
                   col[W01], col[W11], col[I00], col[I01], col[I11], e_c)

    def take(self, keep) -> Candidates:
        return Candidates(*(getattr(self, f.name)[keep] for f in fields(self)))


def segment_and_edge_bounds(cand: Candidates):
    """Stages A and B: ``(spread, lb_edge, lower, inside)``, each edge's spread
    and lower bound ``(C, K)``, the best lower bound on ``V*/rho`` ``(C,)``, and
    the candidates whose centre segment meets the tree (hits)."""
    nxc, nyc, beta, mask, along = cand.nx, cand.ny, cand.beta, cand.mask, cand.along
    # Stage B: edge half-planes.
    spread = cand.w00 * nxc * nxc + 2.0 * cand.w01 * nxc * nyc + cand.w11 * nyc * nyc
    gap = np.maximum(np.minimum(along, 0.0) - beta, 0.0)
    lb_edge = np.where(mask & (spread > 0), gap * gap / spread, 0.0)
    lower = lb_edge.max(axis=1)
    # Stage A: the swept section's centre segment s d (s in [0, 1]) meets the
    # tree -- a common point (Cyrus-Beck clipping of the segment by each edge).
    ratio = beta / along
    s_lo = np.max(np.where(mask & (along < 0.0), ratio, 0.0), axis=1)
    s_hi = np.min(np.where(mask & (along > 0.0), ratio, 1.0), axis=1)
    parallel_out = np.any(mask & (along == 0.0) & (beta < 0.0), axis=1)
    inside = (s_lo <= s_hi) & (s_lo <= 1.0) & (s_hi >= 0.0) & ~parallel_out
    return spread, lb_edge, lower, np.flatnonzero(inside)


def vertex_and_foot_bounds(cand: Candidates, own: OwnFrameTrees, spread, lb_edge, lower):
    """Stage C: ``(lower, upper)`` bounds on ``V*/rho``.  The nearest vertex (its
    value bounds V*/rho above, and the half-plane through it normal to the
    section's metric bounds it below) and the foot of the best edge (on the tree:
    that edge's bound is attained).  For a point section one of the two is the
    exact optimum."""
    cp = cand.pair
    nxc, nyc, beta, mask, along = cand.nx, cand.ny, cand.beta, cand.mask, cand.along
    ox, oy, dx, dy = cand.ox, cand.oy, cand.dx, cand.dy
    w00, w01, w11, i00, i01, i11 = (cand.w00, cand.w01, cand.w11, cand.i00, cand.i01,
                                    cand.i11)
    e_c = cand.e[:, 0]
    # Corners of the tree with its edges pushed out by eps (the polygon QP (7)
    # is solved over), relative to x0_i.
    vx = own.vx[cp] - ox + e_c[:, None] * own.bx[cp]  # (C, K)
    vy = own.vy[cp] - oy + e_c[:, None] * own.by[cp]
    wdx, wdy = i00 * dx + i01 * dy, i01 * dx + i11 * dy
    dWd = dx * wdx + dy * wdy
    s_star = np.clip(np.where(dWd > 0, (vx * wdx + vy * wdy) / dWd, 0.0), 0.0, 1.0)
    rx, ry = vx - s_star * dx, vy - s_star * dy
    Wrx, Wry = i00 * rx + i01 * ry, i01 * rx + i11 * ry
    vertex_value = rx * Wrx + ry * Wry  # min over s of V/rho at each corner
    rows = np.arange(len(cand.q))
    k_v = np.argmin(vertex_value, axis=1)
    mx, my = -Wrx[rows, k_v][:, None], -Wry[rows, k_v][:, None]
    support = np.max(mx * vx + my * vy, axis=1)
    spread_v = (w00 * mx * mx + 2.0 * w01 * mx * my + w11 * my * my)[:, 0]
    gap_v = np.maximum(np.minimum(mx * dx + my * dy, 0.0)[:, 0] - support, 0.0)
    lower = np.maximum(lower, np.where(spread_v > 0, gap_v * gap_v / spread_v, 0.0))
    k_e = np.argmax(lb_edge, axis=1)
    ex, ey = nxc[rows, k_e][:, None], nyc[rows, k_e][:, None]
    beta_e, spread_e = beta[rows, k_e][:, None], spread[rows, k_e][:, None]
    far = along[rows, k_e][:, None] < 0.0
    cx_, cy_ = np.where(far, dx, 0.0), np.where(far, dy, 0.0)
    step = np.where(spread_e > 0, (ex * cx_ + ey * cy_ - beta_e) / spread_e, -1.0)
    fx = cx_ - step * (w00 * ex + w01 * ey)
    fy = cy_ - step * (w01 * ex + w11 * ey)
    on_tree = np.all(~mask | (nxc * fx + nyc * fy - beta <= FOOT_TOL), axis=1) & (
        step[:, 0] >= 0.0
    )
    upper = np.minimum(vertex_value[rows, k_v], np.where(on_tree, lb_edge[rows, k_e], np.inf))
    return lower, upper
