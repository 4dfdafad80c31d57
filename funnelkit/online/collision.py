"""Does a placed funnel intersect a known tree?  QP (7) behind an exact prune.

Every decision is exact or conservative, never a guess:

1. *Boxes.*  A tree's bounding disc, moved into the funnel's own frame, is
   tested against the bounding box of the whole funnel and then of each swept
   section (:mod:`sections`).  Pairs whose boxes miss are clear (for the
   margin objective, boxes are scaled by ``sqrt(margin_cap)``, so a miss means
   ``V*/rho >= margin_cap``).
2. *Separating half-planes.*  For the remaining (section, tree) pairs, the tree's
   edge normals and one direction per vertex give half-planes containing the
   tree; :func:`qp.halfplane_bound` turns each into a lower bound on
   ``V*/rho``.  Bound ``>= 1``: clear.
3. *Witnesses.*  A tree vertex, the section's centre, or the foot of an edge
   inside the section is a common point: hit.  The values at these points are
   upper bounds on ``V*/rho``; when one meets the lower bound of step 2, that
   is the exact optimum and no QP is needed.
4. *QP (7)* with OSQP for the pairs still undecided; the multipliers certify
   a lower bound (:mod:`qp`), and the pair is clear only if it is ``>= 1``.

Look-ahead funnels are checked at the nominal end pose of their predecessor,
with sections grown for the pose errors the predecessor's outlet allows
(check rows of :class:`LibrarySections`) and trees grown by a distance
``eps`` per section: the row's ``grow`` plus, for pose errors not covered by
the row (``PlacedFunnel.shift/turn``, from funnels further back),
``shift + turn * r`` with ``r`` the section's largest distance from the
funnel's start (a rotation by ``turn`` about the start moves a point at
distance ``r`` by ``2 r sin(turn / 2) <= r turn``).  If the grown section
misses ``tree (+) disc(eps)``, every placement within those errors misses the
tree.  Half-planes are pushed out by ``eps`` (a superset of the grown tree);
support functions get ``+ eps |n|`` (exact for the grown tree).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from funnelkit.online.forest import Forest
from funnelkit.online.osqp_adapter import OsqpSectionSolver
from funnelkit.online.placement import Placement
from funnelkit.online.qp import build_section_qp, certified_bound, halfplane_bound
from funnelkit.online.sections import LibrarySections

#: Upper and lower bounds this close (relative) count as the exact value.
EXACT_GAP = 1e-9
#: Slack (m) within which a foot point counts as on the tree (witnesses only
#: ever make a check more conservative).
FOOT_TOL = 1e-9


@dataclass(frozen=True)
class PlacedFunnel:
    """Check row ``row`` (a funnel, or a grown look-ahead funnel, see
    :class:`LibrarySections`) at ``placement``; check intervals ``>= first_interval``
    against trees grown for further pose errors up to ``shift`` (m) and ``turn`` (rad)."""

    row: int
    placement: Placement
    first_interval: int = 0
    shift: float = 0.0
    turn: float = 0.0


@dataclass(frozen=True)
class PlacedBatch:
    """Many placements as arrays (see PlacedFunnel and Placement): ``(Q,)`` or ``(Q, 2)``."""

    row: np.ndarray
    turn: np.ndarray
    start: np.ndarray
    position: np.ndarray
    first_interval: np.ndarray
    shift: np.ndarray
    spin: np.ndarray


@dataclass(frozen=True)
class TreeSet:
    """The known trees as padded arrays (world frame); ``index`` maps to the forest."""

    index: np.ndarray
    normals: np.ndarray
    offsets: np.ndarray
    edge_mask: np.ndarray
    corners: np.ndarray
    centers: np.ndarray
    radii: np.ndarray

    @classmethod
    def of(cls, forest: Forest, indices=None) -> TreeSet:
        idx = np.arange(len(forest)) if indices is None else np.asarray(indices, dtype=int)
        idx = np.sort(idx)
        if len(forest) == 0:
            return cls(idx, np.zeros((0, 3, 2)), np.ones((0, 3)), np.zeros((0, 3), bool),
                       np.zeros((0, 3, 2)), np.zeros((0, 2)), np.zeros(0))
        return cls(
            idx, forest.normals[idx], forest.offsets[idx], forest.edge_mask[idx],
            forest.corners[idx], forest.centers[idx], forest.radii[idx],
        )

    def __len__(self) -> int:
        return len(self.index)


@dataclass(frozen=True)
class CheckResult:
    """``clear``: certified to miss every tree.  ``margin``: a certified lower
    bound on ``min V*/rho`` over sections and trees (capped; 0 if not clear)."""

    clear: bool
    margin: float
    tree: int = -1
    section: int = -1


@dataclass
class CheckStats:
    pairs: int = 0
    candidates: int = 0
    qps: int = 0
    seconds: float = 0.0
    extra: dict = field(default_factory=dict)


class CollisionChecker:
    """Checks batches of placed funnels against a TreeSet."""

    def __init__(self, sections: LibrarySections, solver: OsqpSectionSolver | None = None):
        self.sections = sections
        self.solver = solver or OsqpSectionSolver()
        sec = sections
        self._reach_max = np.max(np.where(sec.valid, sec.reach, 0.0), axis=1)
        self._grow_max = np.max(np.where(sec.valid, sec.grow, 0.0), axis=1)
        self._W = tuple(np.ascontiguousarray(sec.W[..., i, j]) for i, j in ((0, 0), (0, 1), (1, 1)))
        self._box_cache = {}
        self.stats = CheckStats()

    def check(self, placed, trees: TreeSet, margin_cap: float | None = None) -> list[CheckResult]:
        """Check a list of PlacedFunnel; ``margin_cap`` set: also compute margins."""
        placed = list(placed)
        batch = PlacedBatch(
            row=np.array([p.row for p in placed], dtype=int),
            turn=np.array([p.placement.turn for p in placed], dtype=float),
            start=np.array([p.placement.start for p in placed], dtype=float).reshape(-1, 2),
            position=np.array([p.placement.position for p in placed], dtype=float).reshape(-1, 2),
            first_interval=np.array([p.first_interval for p in placed], dtype=int),
            shift=np.array([p.shift for p in placed], dtype=float),
            spin=np.array([p.turn for p in placed], dtype=float),
        )
        clear, margin, tree, section = self.check_batch(batch, trees, margin_cap)
        return [
            CheckResult(bool(c), float(m), int(t), int(k))
            for c, m, t, k in zip(clear, margin, tree, section)
        ]

    def check_batch(self, batch: PlacedBatch, trees: TreeSet, margin_cap: float | None = None):
        """Arrays ``clear (Q,)``, ``margin (Q,)`` and the worst pair's forest tree
        index and section ``(Q,)`` (-1 when none) for a batch of placements."""
        start_time = time.perf_counter()
        Q, T = len(batch.row), len(trees)
        cap = np.inf if margin_cap is None else float(margin_cap)
        margin = np.full(Q, cap)
        hit = np.zeros(Q, dtype=bool)
        worst = np.full((Q, 2), -1)
        if Q and T:
            self._check(batch, trees, margin_cap, cap, margin, hit, worst)
        self.stats.seconds += time.perf_counter() - start_time
        tree = np.full(Q, -1)
        known = worst[:, 0] >= 0
        tree[known] = trees.index[worst[known, 0]]
        return ~hit, np.where(hit, 0.0, margin), tree, worst[:, 1]

    def _boxes(self, scale: float):
        """Section boxes ``(F, M)`` per axis and whole-funnel boxes ``(F,)`` at ``scale``."""
        boxes = self._box_cache.get(scale)
        if boxes is None:
            sec = self.sections
            lo = sec.seg_lo - scale * sec.half
            hi = sec.seg_hi + scale * sec.half
            boxes = tuple(np.ascontiguousarray(a) for a in (
                lo[..., 0], lo[..., 1], hi[..., 0], hi[..., 1],
                lo[..., 0].min(axis=1), lo[..., 1].min(axis=1),
                hi[..., 0].max(axis=1), hi[..., 1].max(axis=1),
            ))
            self._box_cache[scale] = boxes
        return boxes

    def _check(self, batch, trees, margin_cap, cap, margin, hit, worst):
        sec = self.sections
        f = batch.row
        cos, sin = np.cos(batch.turn), np.sin(batch.turn)
        px, py = batch.position[:, 0], batch.position[:, 1]
        sx, sy = batch.start[:, 0], batch.start[:, 1]
        want_margin = margin_cap is not None
        threshold = cap if want_margin else 1.0
        scale = float(np.sqrt(max(cap, 1.0))) if want_margin else 1.0
        lo_x, lo_y, hi_x, hi_y, flo_x, flo_y, fhi_x, fhi_y = self._boxes(scale)

        # 1. boxes: tree discs in each placement's own frame, whole funnel then sections.
        rx = trees.centers[None, :, 0] - px[:, None]
        ry = trees.centers[None, :, 1] - py[:, None]
        cx = cos[:, None] * rx - sin[:, None] * ry + sx[:, None]  # (Q, T)
        cy = sin[:, None] * rx + cos[:, None] * ry + sy[:, None]
        pad = trees.radii[None, :] + (
            self._grow_max[f] + batch.shift + batch.spin * self._reach_max[f]
        )[:, None]
        near = (
            (cx >= flo_x[f][:, None] - pad) & (cx <= fhi_x[f][:, None] + pad)
            & (cy >= flo_y[f][:, None] - pad) & (cy <= fhi_y[f][:, None] + pad)
        )
        qi, ti = np.nonzero(near)
        self.stats.pairs += len(qi)
        if not len(qi):
            return
        fq = f[qi]
        eps_s = sec.grow[fq] + batch.shift[qi, None] + batch.spin[qi, None] * sec.reach[fq]  # (P, M)
        pad_s = trees.radii[ti][:, None] + eps_s
        ccx, ccy = cx[qi, ti][:, None], cy[qi, ti][:, None]
        cand = (
            (ccx >= lo_x[fq] - pad_s) & (ccx <= hi_x[fq] + pad_s)
            & (ccy >= lo_y[fq] - pad_s) & (ccy <= hi_y[fq] + pad_s)
            & sec.valid[fq] & (sec.interval[fq] >= batch.first_interval[qi][:, None])
        )
        # 2. the tree's half-planes in the own frame (per pair); per candidate they
        # are taken relative to the section's origin x0_i and pushed out by eps.
        nx, ny = trees.normals[ti, :, 0], trees.normals[ti, :, 1]  # (P, K)
        c_, s_ = cos[qi][:, None], sin[qi][:, None]
        nxo, nyo = c_ * nx - s_ * ny, s_ * nx + c_ * ny
        b_pair = (
            trees.offsets[ti] - (nx * px[qi, None] + ny * py[qi, None])
            + nxo * sx[qi, None] + nyo * sy[qi, None]
        )
        mask_pair = trees.edge_mask[ti]

        def relative(pi, mi):
            cf = fq[pi]
            ox, oy = sec.origin[cf, mi, 0][:, None], sec.origin[cf, mi, 1][:, None]
            e_c = eps_s[pi, mi]
            nxc, nyc = nxo[pi], nyo[pi]
            beta = b_pair[pi] - (nxc * ox + nyc * oy) + e_c[:, None]
            dx, dy = sec.delta[cf, mi, 0][:, None], sec.delta[cf, mi, 1][:, None]
            return cf, nxc, nyc, beta, nxc * dx + nyc * dy, e_c

        def centre_inside(mask, beta, along):
            return np.all(~mask | (beta >= 0.0), axis=1) | np.all(~mask | (along <= beta), axis=1)

        # Stage A (a cheap first round): the section nearest each tree has its
        # centre inside the tree -- the nominal path runs through it: hit.
        any_cand = np.any(cand, axis=1)
        d2 = np.where(cand, (ccx - sec.origin[fq, :, 0]) ** 2 + (ccy - sec.origin[fq, :, 1]) ** 2, np.inf)
        p1 = np.flatnonzero(any_cand)
        m1 = np.argmin(d2[p1], axis=1)
        _, _, _, beta1, along1, _ = relative(p1, m1)
        inside1 = centre_inside(mask_pair[p1], beta1, along1)
        self._mark_hits(np.flatnonzero(inside1), qi[p1], ti[p1], m1, hit, worst)
        cand &= ~hit[qi][:, None]
        pi, mi = np.nonzero(cand)
        self.stats.candidates += len(pi)
        if not len(pi):
            return
        cq, ct = qi[pi], ti[pi]
        mask = mask_pair[pi]
        cf, nxc, nyc, beta, along, e_c = relative(pi, mi)
        # Stage B: edge half-planes.
        w00, w01, w11 = (self._W[k][cf, mi][:, None] for k in range(3))
        spread = w00 * nxc * nxc + 2.0 * w01 * nxc * nyc + w11 * nyc * nyc
        gap = np.maximum(np.minimum(along, 0.0) - beta, 0.0)
        with np.errstate(divide="ignore", invalid="ignore"):
            lb_edge = np.where(mask & (spread > 0), gap * gap / spread, 0.0)
        lower = lb_edge.max(axis=1)
        keep = np.flatnonzero(~hit[cq] & (lower < threshold))
        if not len(keep):
            return
        # Stage A for the rest: any centre inside the tree.
        inside = centre_inside(mask[keep], beta[keep], along[keep])
        self._mark_hits(keep[inside], cq, ct, mi, hit, worst)
        keep = keep[~hit[cq[keep]]]
        if not len(keep):
            return
        n_own = np.stack([nxc[keep], nyc[keep]], axis=-1)
        cq, ct, mi, cf = cq[keep], ct[keep], mi[keep], cf[keep]
        beta, mask, along = beta[keep], mask[keep], along[keep]
        spread, lb_edge, e_c = spread[keep], lb_edge[keep], e_c[keep]
        origin = sec.origin[cf, mi]
        dpos = sec.delta[cf, mi, :2]
        W = sec.W[cf, mi]
        Wn = np.einsum("cij,ckj->cki", W, n_own)
        rel = trees.corners[ct] - batch.position[cq][:, None, :]
        c_, s_ = cos[cq][:, None], sin[cq][:, None]
        corners = np.stack(
            [c_ * rel[..., 0] - s_ * rel[..., 1], s_ * rel[..., 0] + c_ * rel[..., 1]], axis=-1
        ) + (batch.start[cq] - origin)[:, None, :]  # (C, K, 2), relative to x0_i
        # Stage C: the nearest vertex (its value bounds V*/rho above, and the
        # half-plane through it normal to the section's metric bounds it below)
        # and the foot of the best edge (on the tree: that edge's bound is attained).
        # For a point section one of the two is the exact optimum.
        C = len(cq)
        rows = np.arange(C)
        Winv = sec.Winv[cf, mi]
        Wd = np.einsum("cij,cj->ci", Winv, dpos)
        dWd = np.einsum("ci,ci->c", dpos, Wd)
        with np.errstate(divide="ignore", invalid="ignore"):
            s_star = np.where(dWd[:, None] > 0, np.einsum("cki,ci->ck", corners, Wd) / dWd[:, None], 0.0)
        s_star = np.clip(s_star, 0.0, 1.0)
        r = corners - s_star[..., None] * dpos[:, None, :]
        Wr = np.einsum("cij,ckj->cki", Winv, r)
        vertex_value = np.einsum("cki,cki->ck", r, Wr)  # min over s of V/rho at each corner
        k_v = np.argmin(vertex_value, axis=1)
        normal = -Wr[rows, k_v]  # (C, 2)
        support = np.max(np.einsum("ci,cki->ck", normal, corners), axis=1)
        support += e_c * np.linalg.norm(normal, axis=1)
        lb_vertex = halfplane_bound(normal, support, W, dpos)
        lower = np.maximum(lb_edge.max(axis=1), lb_vertex)
        k_e = np.argmax(lb_edge, axis=1)
        n_e, beta_e, spread_e = n_own[rows, k_e], beta[rows, k_e], spread[rows, k_e]
        centre = np.where(along[rows, k_e][:, None] < 0.0, dpos, 0.0)  # (C, 2)
        with np.errstate(divide="ignore", invalid="ignore"):
            step = np.where(spread_e > 0, (np.einsum("ci,ci->c", n_e, centre) - beta_e) / spread_e, -1.0)
        foot = centre - step[:, None] * Wn[rows, k_e]
        slack = np.einsum("cki,ci->ck", n_own, foot) - beta
        on_tree = np.all(~mask | (slack <= FOOT_TOL), axis=1) & (step >= 0.0)
        upper = np.minimum(vertex_value[rows, k_v], np.where(on_tree, lb_edge[rows, k_e], np.inf))
        self._mark_hits(np.flatnonzero(upper < 1.0), cq, ct, mi, hit, worst)
        # Stage D: QPs for the undecided pairs (and, for margins, the pairs that set them).
        for c in np.argsort(lower, kind="stable"):
            q = cq[c]
            low = lower[c]
            if hit[q] or low >= threshold or (want_margin and low >= margin[q]):
                continue
            if upper[c] - low <= EXACT_GAP * max(upper[c], 1.0):
                value = low
            else:
                value = max(low, self._solve(cf[c], mi[c], n_own[c], beta[c], mask[c], W[c], dpos[c]))
            if value < 1.0:
                hit[q] = True
                worst[q] = (ct[c], mi[c])
            elif value < margin[q]:
                margin[q] = value
                worst[q] = (ct[c], mi[c])

    @staticmethod
    def _mark_hits(idx, cq, ct, mi, hit, worst):
        q, first = np.unique(cq[idx], return_index=True)
        fresh = ~hit[q]
        q, first = q[fresh], idx[first[fresh]]
        hit[q] = True
        worst[q, 0] = ct[first]
        worst[q, 1] = mi[first]

    def _solve(self, f, m, normals, offsets, mask, W, dpos) -> float:
        sec = self.sections
        qp = build_section_qp(sec.G[f, m], sec.d[f, m], normals, offsets, mask)
        y, _, _, _ = self.solver.solve(qp)
        self.stats.qps += 1
        return certified_bound(qp, y, normals, offsets, mask, W, dpos)
