"""Does a placed funnel intersect a known tree or a wall?  QP (7) behind an exact prune.

Every decision is exact or conservative, never a guess (``V*`` is the least
``V`` over the tree, QP (7); a pair is clear iff ``V*/rho >= 1``):

1. *Boxes.*  A disc containing the tree with its edges pushed out by ``eps``
   (the polygon every later stage works on, see below), moved into the
   funnel's own frame, is tested against the bounding box of the whole funnel
   and then of each swept section (:mod:`sections`).  Pairs whose boxes miss
   are clear (for the margin objective, boxes are scaled by
   ``sqrt(margin_cap)``, so a miss means ``V*/rho >= margin_cap``; a
   candidate that only the scaled box lets through is clear for the same
   reason at scale 1, so it can lower a margin but never be a hit: the
   verdict does not depend on ``margin_cap``).
2. *Separating half-planes.*  Each edge of the tree gives a half-plane that
   contains it; :func:`qp.halfplane_bound` turns it into a lower bound on
   ``V*/rho``.  Bound ``>= 1``: clear.
3. *Common points.*  The section's centre segment crossing the tree is a hit.
4. *Nearest vertex and best edge.*  The half-plane through the vertex nearest
   in the section's metric, normal to that metric, is another lower bound;
   the vertex itself and the foot of the best edge, when on the tree, are
   points whose values bound ``V*/rho`` from above.  Upper bound ``< 1``: hit;
   bounds that meet: the exact optimum.
5. *QP (7)* with OSQP (one set-up per polygon size, then ``update`` and
   ``solve``: :mod:`osqp_adapter`) for the pairs still undecided; the
   multipliers certify a lower bound (:mod:`qp`), and the pair is clear only
   if it is ``>= 1``.  An optimum clearly below 1 is a hit without more ado.

*Walls* (the forest's side bounds, always known) are half-planes: each swept
section gets the closed form of QP (7) over one half-plane, which is exact
(:mod:`walls` has the argument that this is sound between samples).  Mode
``qp`` instead solves QP (7) with OSQP, one row, for every section whose box
meets the wall, and certifies it like a tree's.

*The start edge* (``TreeSet.start_edge``, the forest's lower bound on the
progress axis) is a wall that decides, but does not rank: a placement whose
sections reach behind it is not clear, and it never lowers a margin.  A flight
starts on the edge, and a funnel's first section, placed there, reaches behind
its own start by the section's half-width (about 0.02 m for the plane's
inlet), so the edge is checked pushed back by ``start_overhang``, the largest
such reach of the library's funnels: what is refused is a funnel that goes
back, not one that starts on the edge.

Look-ahead funnels are checked at the nominal end pose of their predecessor,
with sections grown for the pose errors the predecessor's outlet allows
(check rows of :class:`LibrarySections`) and trees grown by a distance
``eps`` per section: the row's ``grow`` plus, for pose errors not covered by
the row (``PlacedFunnel.shift/turn``, from funnels further back),
``shift + turn * r`` with ``r`` the section's largest distance from the
funnel's start (a rotation by ``turn`` about the start moves a point at
distance ``r`` by ``2 r sin(turn / 2) <= r turn``).  If the grown section
misses ``tree (+) disc(eps)``, every placement within those errors misses the
tree.  Every stage works on one and the same polygon, the tree with its
edges pushed out by ``eps`` (a superset of the grown tree; its corners move
to ``v_k + eps b_k``), so the boxes, the prune and QP (7) answer the same
question.  The boxes' disc is the tree's bounding disc grown by
``eps * stretch`` (``stretch = max_k |b_k| >= 1``, :attr:`TreeSet.stretch`),
not by ``eps``: a pushed corner lies ``eps |b_k|`` from its corner, and
``|b_k| = 1 / cos(half the turn at corner k) > 1``, so with ``disc(r + eps)``
a section could miss the disc and still meet the polygon, and whether a pair
was a hit depended on how large the boxes were (on ``margin_cap``).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from funnelkit.core.choices import (
    CHECK_MODES,  # prune: the exact prune, then QP (7); qp: QP (7) only
)
from funnelkit.online.planning.osqp_adapter import OsqpSectionSolver
from funnelkit.online.planning.placement import Placement
from funnelkit.online.planning.prune import (
    COLUMNS,
    DX,
    DY,
    GROW,
    I00,
    I01,
    I11,
    IEND,
    OX,
    OY,
    REACH,
    W00,
    W01,
    W11,
    Candidates,
    segment_and_edge_bounds,
    trees_in_own_frame,
    vertex_and_foot_bounds,
)
from funnelkit.online.planning.qp import build_section_qp, certified_bound
from funnelkit.online.planning.sections import LibrarySections
from funnelkit.online.world.forest import Forest
from funnelkit.online.world.walls import box_support_min, swept_wall_values, walls_to_own

#: Upper and lower bounds this close (relative) count as the exact value.
EXACT_GAP = 1e-9
#: For margins (a preference, not a safety verdict) the certified lower bound
#: is used when the upper bound is within this fraction of it.
MARGIN_GAP = 0.05
#: A QP whose (uncertified) optimum is below 1 - this is a hit; only answers
#: near or above 1 pay for the certificate.
HIT_MARGIN = 1e-3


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
    """The known obstacles: the trees as padded arrays (world frame; ``index`` maps
    to the forest), the forest's walls ``(W, 3)``, half-planes ``n . p <= b``
    (rows ``n_x, n_y, b``), and its start edge ``(0 or 1, 3)``, the same kind of
    row (:class:`CollisionChecker`: it decides but does not rank); both are
    always known."""

    index: np.ndarray
    normals: np.ndarray
    offsets: np.ndarray
    edge_mask: np.ndarray
    corners: np.ndarray
    centers: np.ndarray
    radii: np.ndarray
    walls: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    #: (T, K, 7): normal x, y, offset, corner x, y, and the direction ``b_k`` a
    #: corner moves in when every edge is pushed out by 1 (``v_k + eps b_k``).
    pack: np.ndarray = None
    start_edge: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))

    def __post_init__(self):
        if self.pack is not None:  # sliced from a TreeSet that computed it (near)
            return
        n = self.normals
        count = self.edge_mask.sum(axis=1) if len(self.index) else np.zeros(0, dtype=int)
        K = n.shape[1]
        prev = (np.arange(K)[None, :] - 1) % np.maximum(count, 1)[:, None]  # edge before corner k
        prev = np.where(np.arange(K)[None, :] < count[:, None], prev, count[:, None] - 1)
        here = np.where(np.arange(K)[None, :] < count[:, None], np.arange(K)[None, :], 0)
        n_prev = np.take_along_axis(n, prev[..., None], axis=1)
        n_here = np.take_along_axis(n, here[..., None], axis=1)
        push = (n_prev + n_here) / (1.0 + np.sum(n_prev * n_here, axis=-1, keepdims=True))
        pack = np.concatenate([n, self.offsets[..., None], self.corners, push], axis=-1)
        object.__setattr__(self, "pack", pack)

    @classmethod
    def of(cls, forest: Forest, indices=None) -> TreeSet:
        idx = np.arange(len(forest)) if indices is None else np.asarray(indices, dtype=int)
        idx = np.sort(idx)
        if len(forest) == 0:
            return cls(
                idx,
                np.zeros((0, 3, 2)),
                np.ones((0, 3)),
                np.zeros((0, 3), bool),
                np.zeros((0, 3, 2)),
                np.zeros((0, 2)),
                np.zeros(0),
                forest.walls,
                start_edge=forest.start_edge,
            )
        return cls(
            idx,
            forest.normals[idx],
            forest.offsets[idx],
            forest.edge_mask[idx],
            forest.corners[idx],
            forest.centers[idx],
            forest.radii[idx],
            forest.walls,
            start_edge=forest.start_edge,
        )

    def near(self, position, radius: float, eps: float = 0.0) -> TreeSet:
        """The trees whose bounding discs come within ``radius`` of ``position``
        (the walls are kept): what a check that reaches no further, its trees
        grown by at most ``eps`` (included in ``radius``), needs.  A tree's
        pushed-out corners reach ``eps * (stretch - 1)`` beyond that."""
        gap = np.hypot(self.centers[:, 0] - position[0], self.centers[:, 1] - position[1])
        keep = np.flatnonzero(gap - self.radii - eps * (self.stretch - 1.0) <= radius)
        if len(keep) == len(self.index):
            return self
        return TreeSet(
            self.index[keep], self.normals[keep], self.offsets[keep], self.edge_mask[keep],
            self.corners[keep], self.centers[keep], self.radii[keep], self.walls,
            self.pack[keep], self.start_edge,
        )

    def __len__(self) -> int:
        """The number of known trees (the walls are not counted)."""
        return len(self.index)

    @property
    def stretch(self) -> np.ndarray:
        """``(T,)``: ``max_k |b_k|``, how far a corner moves when every edge is
        pushed out by 1; the tree with its edges pushed out by ``eps`` lies in
        its bounding disc grown by ``eps * stretch``."""
        if not len(self.index):
            return np.ones(0)
        push = np.hypot(self.pack[..., 5], self.pack[..., 6])
        return np.max(np.where(self.edge_mask, push, 1.0), axis=1)


@dataclass(frozen=True)
class CheckResult:
    """``clear``: certified to miss every tree and wall.  ``margin``: a certified
    lower bound on ``min V*/rho`` over sections, trees and walls (capped; 0 if not
    clear).  The worst pair: forest ``tree`` or ``wall`` (row of ``TreeSet.walls``,
    or ``len(walls)`` for the start edge; the other is -1) and ``section``."""

    clear: bool
    margin: float
    tree: int = -1
    section: int = -1
    wall: int = -1


@dataclass
class CheckStats:
    pairs: int = 0
    candidates: int = 0
    qps: int = 0
    seconds: float = 0.0
    extra: dict = field(default_factory=dict)


#: Relative slack on ``CollisionChecker.start_overhang`` (rounding).
START_OVERHANG_SLACK = 1e-6


class CollisionChecker:
    """Checks batches of placed funnels against a TreeSet."""

    def __init__(
        self,
        sections: LibrarySections,
        solver: OsqpSectionSolver | None = None,
        mode: str = "prune",
    ):
        if mode not in CHECK_MODES:
            raise ValueError(f"unknown collision-check mode {mode!r}")
        self.mode = mode
        self.sections = sections
        self.solver = solver or OsqpSectionSolver()
        sec = sections
        self._reach_max = np.max(np.where(sec.valid, sec.reach, 0.0), axis=1)
        self._grow_max = np.max(np.where(sec.valid, sec.grow, 0.0), axis=1)
        # One packed table, gathered once per candidate set (see COLUMNS).
        pack = np.zeros(sec.valid.shape + (len(COLUMNS),))
        pack[..., OX], pack[..., OY] = sec.origin[..., 0], sec.origin[..., 1]
        pack[..., DX], pack[..., DY] = sec.delta[..., 0], sec.delta[..., 1]
        pack[..., W00], pack[..., W01], pack[..., W11] = (
            sec.W[..., 0, 0],
            sec.W[..., 0, 1],
            sec.W[..., 1, 1],
        )
        pack[..., I00], pack[..., I01], pack[..., I11] = (
            sec.Winv[..., 0, 0],
            sec.Winv[..., 0, 1],
            sec.Winv[..., 1, 1],
        )
        pack[..., GROW], pack[..., REACH] = sec.grow, sec.reach
        pack[..., IEND] = np.where(sec.valid, sec.interval_end, -1)
        self._pack = pack
        self._count = sec.valid.sum(axis=1)
        self._box_cache = {}
        self.stats = CheckStats()
        # How far a funnel's first section, placed on the start edge, reaches
        # behind it: its shadow's largest half-width plus its growth (m).
        first = sec.W[: sec.count, 0]
        half = 0.5 * (first[:, 0, 0] - first[:, 1, 1])
        largest = 0.5 * (first[:, 0, 0] + first[:, 1, 1]) + np.hypot(half, first[:, 0, 1])
        reach = np.sqrt(np.maximum(largest, 0.0)) + sec.grow[: sec.count, 0]
        self.start_overhang = float(np.max(reach)) * (1.0 + START_OVERHANG_SLACK)

    def prepare(self, sizes, margin_cap: float | None = None) -> None:
        """Do the one-time set-up before a flight, not in its first replans: the
        OSQP set-up for trees of ``sizes`` edges and the bounding boxes."""
        self.solver.prepare(sizes)
        self._boxes(1.0)
        if margin_cap is not None:
            self._boxes(float(np.sqrt(max(margin_cap, 1.0))))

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
        clear, margin, tree, section, wall = self.check_batch(batch, trees, margin_cap)
        return [
            CheckResult(bool(c), float(m), int(t), int(k), int(w))
            for c, m, t, k, w in zip(clear, margin, tree, section, wall)
        ]

    def check_batch(self, batch: PlacedBatch, trees: TreeSet, margin_cap: float | None = None):
        """Arrays ``clear (Q,)``, ``margin (Q,)`` and the worst pair's forest tree
        index, section and wall ``(Q,)`` (-1 when none) for a batch of placements."""
        start_time = time.perf_counter()
        Q, T = len(batch.row), len(trees)
        cap = np.inf if margin_cap is None else float(margin_cap)
        margin = np.full(Q, cap)
        hit = np.zeros(Q, dtype=bool)
        worst = np.full((Q, 2), -1)  # (obstacle, section): trees first, then walls
        with np.errstate(divide="ignore", invalid="ignore"):  # masked out below
            if Q and T:
                self._check(batch, trees, margin_cap, cap, margin, hit, worst)
            if Q and len(trees.walls):
                self._check_walls(batch, trees.walls, T, margin_cap, cap, margin, hit, worst)
            if Q and len(trees.start_edge):
                self._check_start_edge(batch, trees.start_edge, T + len(trees.walls), hit, worst)
        self.stats.seconds += time.perf_counter() - start_time
        tree, wall = np.full(Q, -1), np.full(Q, -1)
        known = (worst[:, 0] >= 0) & (worst[:, 0] < T)
        tree[known] = trees.index[worst[known, 0]]
        beyond = worst[:, 0] >= T
        wall[beyond] = worst[beyond, 0] - T
        return ~hit, np.where(hit, 0.0, margin), tree, worst[:, 1], wall

    def _boxes(self, scale: float):
        """Section boxes ``(R, M, 4)`` (lo x, lo y, hi x, hi y) and whole-row boxes
        ``(R, 4)`` at ``scale``."""
        boxes = self._box_cache.get(scale)
        if boxes is None:
            sec = self.sections
            lo = sec.seg_lo - scale * sec.half
            hi = sec.seg_hi + scale * sec.half
            box = np.concatenate([lo, hi], axis=-1)
            whole = np.concatenate([lo.min(axis=1), hi.max(axis=1)], axis=-1)
            boxes = self._box_cache[scale] = (box, whole)
        return boxes

    def _check(self, batch, trees, margin_cap, cap, margin, hit, worst):
        """Trees: boxes, then the cheap bounds of stages A-C, then QPs (stage D)."""
        want_margin = margin_cap is not None
        threshold = cap if want_margin else 1.0
        scale = float(np.sqrt(max(cap, 1.0))) if want_margin else 1.0
        box, whole = self._boxes(scale)
        near = self._near_pairs(batch, trees, whole)
        if near is None:
            return
        qi, ti, cx, cy = near
        fq, sp, eps, pi, mi, beyond = self._candidate_sections(
            batch, trees, qi, ti, cx, cy, box, self._boxes(1.0)[0] if scale > 1.0 else None
        )
        if not len(pi):
            return
        own = trees_in_own_frame(batch, trees, qi, ti)
        cand = Candidates.of(own, sp, eps, pi, mi, qi, ti, trees)
        if self.mode == "qp":
            self._solve_all(
                pi, mi, cand.q, cand.tree, fq, cand.nx, cand.ny, cand.beta, cand.mask, cand.dx,
                cand.dy, margin_cap, margin, hit, worst, beyond,
            )
            return
        spread, lb_edge, lower, inside = segment_and_edge_bounds(cand)
        # Candidates beyond the unscaled boxes are certified clear by them:
        # V*/rho >= 1 (rounding in the other bounds must not make them hits).
        lower = np.where(beyond, np.maximum(lower, 1.0), lower)
        self._mark_hits(inside[~beyond[inside]], cand.q, cand.tree, cand.section, hit, worst)
        keep = np.flatnonzero(~hit[cand.q] & (lower < threshold))
        if not len(keep):
            return
        cand = cand.take(keep)
        spread, lb_edge, lower, beyond = spread[keep], lb_edge[keep], lower[keep], beyond[keep]
        lower, upper = vertex_and_foot_bounds(cand, own, spread, lb_edge, lower)
        self._mark_hits(np.flatnonzero((upper < 1.0) & ~beyond), cand.q, cand.tree, cand.section,
                        hit, worst)
        self._solve_undecided(cand, fq[cand.pair], lower, upper, threshold, want_margin, margin,
                              hit, worst)

    def _near_pairs(self, batch, trees, whole):
        """1. boxes: the (placement, tree) pairs whose tree disc, in the placement's
        own frame, meets the funnel's whole-row box: ``(qi, ti, cx, cy)``, the disc
        centres ``(Q, T)`` in each own frame; None if no pair is near."""
        f = batch.row
        cos, sin = np.cos(batch.turn), np.sin(batch.turn)
        px, py = batch.position[:, 0], batch.position[:, 1]
        sx, sy = batch.start[:, 0], batch.start[:, 1]
        rx = trees.centers[None, :, 0] - px[:, None]
        ry = trees.centers[None, :, 1] - py[:, None]
        cx = cos[:, None] * rx - sin[:, None] * ry + sx[:, None]  # (Q, T)
        cy = sin[:, None] * rx + cos[:, None] * ry + sy[:, None]
        pad = trees.radii[None, :] + trees.stretch[None, :] * (
            self._grow_max[f] + batch.shift + batch.spin * self._reach_max[f]
        )[:, None]
        w = whole[f]
        near = (
            (cx >= w[:, 0, None] - pad)
            & (cx <= w[:, 2, None] + pad)
            & (cy >= w[:, 1, None] - pad)
            & (cy <= w[:, 3, None] + pad)
        )
        qi, ti = np.nonzero(near)
        self.stats.pairs += len(qi)
        if not len(qi):
            return None
        return qi, ti, cx, cy

    def _candidate_sections(self, batch, trees, qi, ti, cx, cy, box, unscaled=None):
        """The sections of each near pair whose box meets the tree's disc grown
        by ``eps * stretch`` (``eps``: the row's growth, the placement's shift and
        spin), from the first interval on: ``(fq, sp, eps, pi, mi, beyond)``, the
        pairs' rows, packed sections and ``eps`` ``(P, M)``, the candidates' pair
        and section indices, and ``(C,)`` whether the ``unscaled`` boxes (if
        given) miss the disc: those candidates are clear, ``V*/rho >= 1``."""
        f = batch.row
        fq = f[qi]
        M = int(self._count[fq].max())  # sections beyond are padding for these rows
        sp = self._pack[fq, :M]  # (P, M, columns)
        eps = sp[..., GROW] + batch.shift[qi, None] + batch.spin[qi, None] * sp[..., REACH]
        pad_s = trees.radii[ti][:, None] + trees.stretch[ti][:, None] * eps
        ccx, ccy = cx[qi, ti][:, None], cy[qi, ti][:, None]

        def meets(b):
            return (
                (ccx >= b[..., 0] - pad_s)
                & (ccx <= b[..., 2] + pad_s)
                & (ccy >= b[..., 1] - pad_s)
                & (ccy <= b[..., 3] + pad_s)
            )

        cand = meets(box[fq, :M]) & (sp[..., IEND] >= batch.first_interval[qi][:, None])
        pi, mi = np.nonzero(cand)
        self.stats.candidates += len(pi)
        if unscaled is None:
            return fq, sp, eps, pi, mi, np.zeros(len(pi), dtype=bool)
        return fq, sp, eps, pi, mi, ~meets(unscaled[fq, :M])[pi, mi]

    def _solve_undecided(self, cand: Candidates, cf, lower, upper, threshold, want_margin,
                         margin, hit, worst):
        """Stage D: QPs for the undecided pairs (and, for margins, the pairs that
        set them), in order of their lower bounds."""
        cq, ct, mi = cand.q, cand.tree, cand.section
        for c in np.argsort(lower, kind="stable"):
            q = cq[c]
            low = lower[c]
            if hit[q] or low >= threshold or (want_margin and low >= margin[q]):
                continue
            gap = upper[c] - low
            if gap <= EXACT_GAP * max(upper[c], 1.0) or (low >= 1.0 and gap <= MARGIN_GAP * low):
                value = low
            else:
                normals = np.stack([cand.nx[c], cand.ny[c]], axis=-1)
                dpos = np.array([cand.dx[c, 0], cand.dy[c, 0]])
                value = max(low, self._solve(cf[c], mi[c], normals, cand.beta[c], cand.mask[c],
                                             dpos))
            if value < 1.0:
                hit[q] = True
                worst[q] = (ct[c], mi[c])
            elif value < margin[q]:
                margin[q] = value
                worst[q] = (ct[c], mi[c])

    def _check_walls(self, batch, walls, T, margin_cap, cap, margin, hit, worst):
        """Every section of every placement against every wall (:mod:`walls`);
        wall ``k`` is obstacle ``T + k`` in ``worst``."""
        todo = np.flatnonzero(~hit)
        if not len(todo):
            return
        # Placements whose whole box (scaled like the sections') stays inside
        # every wall pushed out by their largest eps are clear of the walls, with
        # margin >= the cap: skip them.
        scale = float(np.sqrt(max(cap, 1.0))) if margin_cap is not None else 1.0
        _, whole = self._boxes(scale)
        f = batch.row[todo]
        nxo, nyo, b_own = walls_to_own(
            walls, batch.turn[todo], batch.start[todo], batch.position[todo]
        )  # (Q, W) each
        eps_max = self._grow_max[f] + batch.shift[todo] + batch.spin[todo] * self._reach_max[f]
        lowest = box_support_min(nxo, nyo, whole[f][:, None, :])
        near = np.any(lowest <= b_own + eps_max[:, None], axis=1)
        todo = todo[near]
        if not len(todo):
            return
        f = batch.row[todo]
        M = int(self._count[f].max())
        sp = self._pack[f, :M]  # (Q, M, columns)
        nxo, nyo, b_own = walls_to_own(
            walls, batch.turn[todo], batch.start[todo], batch.position[todo]
        )  # (Q, W) each
        eps = sp[..., GROW] + batch.shift[todo, None] + batch.spin[todo, None] * sp[..., REACH]
        active = sp[..., IEND] >= batch.first_interval[todo, None]  # padding has IEND -1
        nxm, nym = nxo[:, None, :], nyo[:, None, :]  # (Q, 1, W)
        col = [sp[..., k, None] for k in range(len(COLUMNS))]  # (Q, M, 1) each
        beta = b_own[:, None, :] - (nxm * col[OX] + nym * col[OY]) + eps[..., None]
        if self.mode == "qp":
            self._solve_walls(todo, f, nxm, nym, beta, col, active, margin_cap, cap, margin,
                              hit, worst, T)
            return
        values = swept_wall_values(
            nxm, nym, beta, col[DX], col[DY], col[W00], col[W01], col[W11]
        )  # (Q, M, W)
        values = np.where(active[..., None], values, np.inf).reshape(len(todo), -1)
        best = np.argmin(values, axis=1)
        low = values[np.arange(len(todo)), best]
        m, k = np.divmod(best, len(walls))
        blocked = low < 1.0
        hit[todo[blocked]] = True
        lower = ~blocked & (low < margin[todo])
        margin[todo[lower]] = low[lower]
        mark = blocked | lower
        worst[todo[mark], 0] = T + k[mark]
        worst[todo[mark], 1] = m[mark]

    def _check_start_edge(self, batch, edge, index, hit, worst):
        """Mark the placements whose sections reach behind the start edge, pushed
        back by ``start_overhang`` (obstacle ``index`` in ``worst``); margins are
        left alone."""
        behind = np.array(edge, dtype=float)
        behind[:, 2] -= self.start_overhang
        was = hit.copy()
        scratch = np.full((len(hit), 2), -1)
        self._check_walls(batch, behind, 0, None, np.inf, np.full(len(hit), np.inf), hit, scratch)
        new = hit & ~was
        worst[new, 0] = index
        worst[new, 1] = scratch[new, 1]

    def _solve_walls(self, todo, f, nxm, nym, beta, col, active, margin_cap, cap, margin, hit,
                     worst, T):
        """Mode ``qp``: QP (7) with OSQP (one row) for every section whose box
        meets the wall pushed out by ``eps``, each verdict from its certificate."""
        want_margin = margin_cap is not None
        origin = np.concatenate([col[OX], col[OY], col[OX], col[OY]], axis=-1)

        def lowest_at(scale):
            box, _ = self._boxes(scale)
            rel = box[f, : origin.shape[1]] - origin  # (Q, M, 4): lo x, lo y, hi x, hi y
            return box_support_min(nxm, nym, rel[..., None, :])  # (Q, M, W)

        lowest = lowest_at(float(np.sqrt(max(cap, 1.0))) if want_margin else 1.0)
        # Sections whose unscaled box misses the wall are clear (V*/rho >= 1) by
        # the box alone: with a cap they may lower the margin, never be hits.
        beyond = lowest_at(1.0) > beta if want_margin else np.zeros_like(lowest, dtype=bool)
        mask = np.ones(1, dtype=bool)
        for q, m, k in zip(*np.nonzero(active[..., None] & (lowest <= beta))):
            if hit[todo[q]]:
                continue
            normal = np.array([[nxm[q, 0, k], nym[q, 0, k]]])
            value = self._solve(f[q], m, normal, beta[q, m, k : k + 1], mask,
                                np.array([col[DX][q, m, 0], col[DY][q, m, 0]]), certify=True)
            if beyond[q, m, k]:
                value = max(value, 1.0)
            if value < 1.0:
                hit[todo[q]] = True
                worst[todo[q]] = (T + k, m)
            elif want_margin and value < margin[todo[q]]:
                margin[todo[q]] = value
                worst[todo[q]] = (T + k, m)

    def _solve_all(
        self, pi, mi, cq, ct, fq, nxc, nyc, beta, mask, dx, dy, margin_cap, margin, hit, worst,
        beyond,
    ):
        """Mode ``qp``: QP (7) with OSQP for every pair the boxes leave (no other
        shortcut), each verdict from its certificate (``beyond``: clear by the
        unscaled boxes, at least 1)."""
        for c in range(len(pi)):
            q = cq[c]
            if hit[q]:
                continue
            normals = np.stack([nxc[c], nyc[c]], axis=-1)
            value = self._solve(
                fq[pi[c]],
                mi[c],
                normals,
                beta[c],
                mask[c],
                np.array([dx[c, 0], dy[c, 0]]),
                certify=True,
            )
            if beyond[c]:
                value = max(value, 1.0)
            if value < 1.0:
                hit[q] = True
                worst[q] = (ct[c], mi[c])
            elif margin_cap is not None and value < margin[q]:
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

    def _solve(self, f, m, normals, offsets, mask, dpos, certify: bool = False) -> float:
        sec = self.sections
        qp = build_section_qp(sec.G[f, m], sec.d[f, m], normals, offsets, mask)
        y, objective, status, _ = self.solver.solve(qp)
        self.stats.qps += 1
        if not certify and status == "solved" and objective < 1.0 - HIT_MARGIN:
            return objective  # a hit; declaring it needs no certificate
        return certified_bound(qp, y, normals, offsets, mask, sec.W[f, m], dpos)
