"""ReplanFunnels of Algorithm 1: pick a sequence of composable funnels.

A sequence ``(F_1, ..., F_D)`` (consecutive pairs composable in the library's
``/composable`` sense; ``D = horizon + preview``) is *acceptable* at state
``x`` when

1. *inlet*: ``x`` lies in ``F_1`` placed for ``x`` (at ``x``'s own pose, or
   off it by the library's ``inlet_set: projection``; see :mod:`funnels`), and
2. *no collision*: ``F_1 .. F_H`` (``H = horizon``) meet no known tree and no
   wall of the forest (QP (7), :mod:`collision`; the walls are always known).

``F_1`` is checked exactly where it will be flown, so it is certified: the
plane flies it collision-free whatever the disturbance does.  ``F_k`` (``k >=
2``) is checked at its nominal start after ``F_{k-1}``
(:meth:`FunnelGeometry.child_poses`).  *Guaranteed* means more: ``F_2`` is
also collision-free wherever in ``F_1``'s outlet the plane arrives (its
sections grown for every start the outlet allows,
:func:`sections.grown_sections`), so a certified next funnel is waiting at the
switch whatever the disturbance did.  The ``look_ahead`` setting says what is
asked of ``F_2 .. F_H``:

- ``outlet``: guaranteed, required (from ``F_3`` on, the further pose errors
  are added as ``shift`` / ``turn``, see :mod:`collision`);
- ``prefer-outlet`` (default): clear at the nominal pose, required; guaranteed
  preferred over everything else (a plan without it is taken only when no
  guaranteed sequence exists);
- ``nominal``: clear at the nominal pose only.

Whatever the mode, when the plane actually switches to a funnel, the flight
checks it again, exactly, at the actual pose, and never enters a funnel that
fails or was not checked: the collision guarantee never rests on a look-ahead.

*Preview*: the ``preview`` levels after ``F_H`` are checked at nominal poses
and only rank sequences (a sequence whose continuation is clear deeper is
less likely to lead into a dead end); they are not part of the plan.

Preference, lexicographic: guaranteed (``prefer-outlet``), then the deepest
clear level (preview), then ``progress`` (nominal advance along the model's
progress axis at that level, the paper's ordering) or, with objective ``margin``, the largest ``min
V*/rho`` over the plan (capped at ``margin_cap``) before progress.  The
preview is evaluated lazily, best candidates first, and stops as soon as no
remaining candidate can beat the best found (:meth:`FunnelPlanner.replan`).
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass

import numpy as np

from funnelkit.core.choices import LOOK_AHEAD  # how later funnels are checked (module docstring)
from funnelkit.core.errors import ConfigError
from funnelkit.library.types import FunnelLibrary
from funnelkit.online.planning.collision import CollisionChecker, PlacedBatch, PlacedFunnel, TreeSet
from funnelkit.online.planning.funnels import FunnelGeometry
from funnelkit.online.planning.placement import Placement
from funnelkit.online.planning.sections import LibrarySections
from funnelkit.online.planning.shift import prepare as prepare_shift
from funnelkit.online.planning.shift import shift_first_level, shift_reach

#: Plan leaves whose preview subtrees are checked per batch.
PREVIEW_CHUNK = 8


@dataclass(frozen=True)
class PlanStep:
    """One funnel of a plan, where it is placed, and how it was checked: check
    ``row`` (``-1``: the funnel itself, placed exactly) and further pose errors."""

    funnel: int
    placement: Placement
    row: int = -1
    shift: float = 0.0
    turn: float = 0.0

    def placed(self, first_interval: int = 0) -> PlacedFunnel:
        row = self.funnel if self.row < 0 else self.row
        return PlacedFunnel(row, self.placement, first_interval, self.shift, self.turn)


@dataclass(frozen=True)
class Plan:
    """``guaranteed``: ``F_2`` is clear for every pose ``F_1``'s outlet allows
    (see the module docstring); ``depth``: the deepest clear level, preview
    included."""

    steps: tuple[PlanStep, ...]
    progress: float
    margin: float
    guaranteed: bool = False
    depth: int = 0


@dataclass(frozen=True)
class ReplanResult:
    """The chosen plan (None: no acceptable sequence) and what was evaluated."""

    plan: Plan | None
    sequences: int
    inlet_ok: int
    acceptable: int
    seconds: float


def composable_sequences(library: FunnelLibrary, horizon: int) -> list[tuple[int, ...]]:
    """All sequences of ``horizon`` funnels whose consecutive pairs are composable."""
    seqs = [(i,) for i in range(len(library.funnels))]
    for _ in range(horizon - 1):
        seqs = [s + (j,) for s in seqs for j in library.successors(s[-1])]
    return seqs


def sequence_reach(sections: LibrarySections, depth: int, dimension: int = 2) -> float:
    """A bound (m) on how far from its start any funnel of a ``depth``-long
    sequence reaches, in any check row, with every pose error of the
    look-ahead (``shift``, ``turn``; see :meth:`FunnelPlanner.sequence_tree`)."""
    d = dimension
    length = float(np.max(np.linalg.norm(sections.end[:, :d] - sections.start[:, :d], axis=1)))
    reach = float(np.max(np.where(sections.valid, sections.reach, 0.0)))
    shift, turn = float(np.max(sections.outlet_shift)), float(np.max(sections.outlet_turn))
    # Each level's start is within `length` of its predecessor's nominal one,
    # and the pose errors move it by at most shift + turn * (distance so far).
    errors = (depth - 1) * (shift + turn * depth * (length + shift))
    return (depth - 1) * length + reach + errors


def largest_eps(sections: LibrarySections, levels) -> float:
    """The largest distance ``eps`` (m) any check of ``levels`` grows a tree by
    (:mod:`collision`: the row's ``grow`` plus ``shift + spin * reach``)."""
    grow = np.max(np.where(sections.valid, sections.grow, 0.0), axis=1)
    reach = np.max(np.where(sections.valid, sections.reach, 0.0), axis=1)
    rows = [(lv["row"], lv["shift"], lv["spin"]) for lv in levels]
    rows += [levels[0]["next"]] if levels and "next" in levels[0] else []
    return max((float(np.max(grow[r] + sh + sp * reach[r])) for r, sh, sp in rows if len(r)),
               default=0.0)


def steps_of(levels, leaf: int, heading: int | None = 2, sense: float = -1.0,
             vectors: tuple = ()) -> tuple[PlanStep, ...]:
    """The plan steps from the root to ``leaf`` of the last level (parent links);
    ``sense``, ``vectors``: the placement's (:class:`Placement`)."""
    steps = []
    k = leaf
    for nodes in reversed(levels):
        placement = Placement(
            turn=float(nodes["turn"][k]),
            start=tuple(float(v) for v in nodes["start"][k]),
            position=tuple(float(v) for v in nodes["position"][k]),
            heading=heading,
            sense=sense,
            vectors=vectors,
        )
        steps.append(
            PlanStep(
                int(nodes["funnel"][k]),
                placement,
                int(nodes["row"][k]),
                float(nodes["shift"][k]),
                float(nodes["spin"][k]),
            )
        )
        k = int(nodes["parent"][k])
    return tuple(reversed(steps))


class FunnelPlanner:
    """Algorithm 1's ReplanFunnels over a library and a collision checker."""

    def __init__(
        self,
        geometry: FunnelGeometry,
        checker: CollisionChecker,
        horizon: int = 2,
        objective: str = "progress",
        margin_cap: float = 9.0,
        look_ahead: str = "prefer-outlet",
        preview: int = 0,
        preview_chain: str = "composable",
        shift: bool = False,
    ):
        if look_ahead not in LOOK_AHEAD:
            raise ValueError(f"unknown look-ahead {look_ahead!r}")
        self.look_ahead = look_ahead
        self.geometry = geometry
        self.library = geometry.library
        self.sections = sections = geometry.sections
        self.checker = checker
        self.horizon = horizon
        self.preview = preview
        self.objective = objective
        self.margin_cap = margin_cap
        self._heading = geometry.heading
        self._axis = geometry.axis
        self._turn_err = sections.outlet_turn if geometry.rotate else np.zeros(sections.count)
        d = geometry.dimension
        self._length = np.linalg.norm(sections.end[:, :d] - sections.start[:, :d], axis=1)
        self._chain = geometry.preview_relation(preview_chain)
        # Number of sequences of `horizon` funnels starting with each funnel.
        paths = np.ones(sections.count)
        comp = self.library.composable.astype(float)
        for _ in range(horizon - 1):
            paths = comp @ paths
        self._paths = paths.astype(int)
        # From the state: the sequence's reach from its first start, and how far
        # that start may lie from the state.
        self.reach = sequence_reach(sections, horizon + preview, d) + geometry.start_offset
        #: Shift colliding first funnels (sec. 6.2, :mod:`shift`); off: bit-identical.
        self.shift = shift
        if shift and d != 2:
            raise ConfigError("flight.shift", "shifted funnels need a 2-D workspace; "
                              f"found the {geometry.model.name} model's {d}-D one")
        if shift:
            self.reach += shift_reach(geometry, self.reach)
            prepare_shift()

    def inlet_values(self, x: np.ndarray) -> np.ndarray:
        return self.geometry.inlet(x)

    def sequence_tree(self, x: np.ndarray, inlet: np.ndarray) -> list[dict]:
        """Every sequence prefix of ``horizon + preview`` funnels from state ``x``
        (first funnels: those passing the inlet test), placed but not checked:
        one dict of arrays per level, with ``parent`` links into the level above.
        Level 1 also holds the grown rows (``grown``, ``grown_shift``,
        ``grown_spin``) that decide whether a plan is guaranteed."""
        funnel = np.flatnonzero(inlet)
        n = len(funnel)
        row, parent = funnel.copy(), np.full(n, -1)
        pose = self.geometry.first_poses(x, funnel)
        shift, spin = np.zeros(n), np.zeros(n)  # pose errors the row does not cover
        err_shift, err_spin = np.zeros(n), np.zeros(n)  # all pose errors of the start
        levels = []
        depth = self.horizon + self.preview
        for level in range(depth):
            turn, start, position, end = self.geometry.place_batch(pose, funnel)
            levels.append(
                dict(
                    funnel=funnel,
                    row=row,
                    parent=parent,
                    turn=turn,
                    start=start,
                    position=position,
                    shift=shift,
                    spin=spin,
                    end=end,
                )
            )
            if level == depth - 1 or not len(funnel):
                break
            relation = self.library.composable if level + 1 < self.horizon else self._chain
            kid_of, child = np.nonzero(relation[funnel])
            f_prev = funnel[kid_of]
            # The child's grown row covers its parent's outlet; errors of the
            # parent's own placement move the parent's end (by <= shift + spin *
            # length) and turn the outlet (by <= spin) on top of it.
            dev = err_shift[kid_of] + err_spin[kid_of] * self._length[f_prev]
            g_shift = dev + err_spin[kid_of] * self.sections.outlet_shift[f_prev]
            g_spin = err_spin[kid_of]
            err_shift = dev + self.sections.outlet_shift[f_prev]
            err_spin = err_spin[kid_of] + self._turn_err[f_prev]
            grown = self.sections.look_ahead(f_prev, child)
            zeros = np.zeros(len(child))
            if self.look_ahead == "outlet" and level + 1 < self.horizon:
                row, shift, spin = grown, g_shift, g_spin
            else:  # the nominal placement
                row, shift, spin = child.copy(), zeros, zeros
            pose = self.geometry.child_poses(end[kid_of], f_prev, child)
            funnel, parent = child, kid_of
            if level == 0:
                levels[0]["next"] = (grown, g_shift, g_spin)
        return levels

    def replan(self, x: np.ndarray, trees: TreeSet) -> ReplanResult:
        """ReplanFunnels (:meth:`_replan`); with ``shift``, a replan that finds no
        acceptable sequence is done again with colliding first funnels shifted
        (:mod:`shift`), so shifting costs time only where it is needed."""
        result = self._replan(x, trees)
        if not self.shift or result.plan is not None:
            return result
        again = self._replan(x, trees, shift=True)
        return dataclasses.replace(again, seconds=result.seconds + again.seconds)

    def _replan(self, x: np.ndarray, trees: TreeSet, shift: bool = False) -> ReplanResult:
        """ReplanFunnels: the preferred acceptable sequence from ``x``, or none.

        The plan's levels are checked level by level (one batched check per
        level); a prefix that collides makes all its continuations unacceptable,
        so they are not checked.  The candidates (clear plans) are then ranked
        (module docstring); the preview below them is checked lazily, in chunks
        of the best-ranked candidates, until no unchecked candidate can beat the
        best found.  With the progress objective, no preview and ``outlet``, the
        result is the first acceptable sequence in order of progress, as in
        Algorithm 1.
        """
        started = time.perf_counter()
        margin_mode = self.objective == "margin"
        cap = self.margin_cap if margin_mode else None
        inlet = self.geometry.admits(x)
        levels = self.sequence_tree(x, inlet)
        # No checked funnel reaches the others, not even their pushed-out corners.
        eps = largest_eps(self.sections, levels) if self.sections.grows_trees else 0.0
        trees = trees.near(self.geometry.positions(x), self.reach, eps)
        H = self.horizon
        plan, acceptable = None, 0
        if len(levels) >= H and len(levels[H - 1]["funnel"]):
            for lv in levels:
                n = len(lv["funnel"])
                lv["state"] = np.zeros(n, dtype=np.int8)  # 0 unknown, 1 clear, -1 not
                lv["margin"] = np.full(n, np.inf)
            for k in range(H):
                self._check_level(levels, k, np.arange(len(levels[k]["funnel"])), trees, cap)
                if k == 0 and shift:
                    shift_first_level(self, levels, x, trees, cap)
                if k > 0:
                    lv = levels[k]
                    lv["margin"] = np.minimum(lv["margin"], levels[k - 1]["margin"][lv["parent"]])
            guaranteed = self._guaranteed(levels, trees)
            leaves = np.flatnonzero(levels[H - 1]["state"] == 1)
            acceptable = len(leaves)
            if acceptable:
                best, depth = self._rank(levels, leaves, guaranteed, x, trees, margin_mode)
                last = levels[H - 1]
                plan = Plan(
                    steps_of(levels[:H], best, self._heading, self.geometry.sense,
                             self.geometry.vectors),
                    float(last["end"][best, self._axis] - x[self._axis]),
                    float(last["margin"][best]),
                    bool(guaranteed[best]),
                    depth,
                )
        return ReplanResult(
            plan,
            int(self._paths[inlet].sum()),
            int(inlet.sum()),
            acceptable,
            time.perf_counter() - started,
        )

    def _guaranteed(self, levels, trees: TreeSet) -> np.ndarray:
        """Per plan leaf (level ``H - 1``): is its ``F_2`` clear for every pose of
        ``F_1``'s outlet?  (With one funnel per plan there is nothing to ask.)"""
        H = self.horizon
        leaves = levels[H - 1]
        if H == 1 or self.look_ahead == "nominal":
            return np.zeros(len(leaves["funnel"]), dtype=bool)
        if self.look_ahead == "outlet":
            return leaves["state"] == 1
        lv = levels[1]
        grown, g_shift, g_spin = levels[0]["next"]
        ids = np.flatnonzero(lv["state"] == 1)
        ok = np.zeros(len(lv["funnel"]), dtype=bool)
        if len(ids):
            batch = PlacedBatch(
                row=grown[ids],
                turn=lv["turn"][ids],
                start=lv["start"][ids],
                position=lv["position"][ids],
                first_interval=np.zeros(len(ids), dtype=int),
                shift=g_shift[ids],
                spin=g_spin[ids],
            )
            ok[ids] = self.checker.check_batch(batch, trees)[0]
        for k in range(2, H):  # carry the level-1 ancestor's answer down
            ok = ok[levels[k]["parent"]]
        return ok

    def _rank(self, levels, leaves, guaranteed, x, trees, margin_mode):
        """The preferred plan leaf and its depth (see the module docstring)."""
        H = self.horizon
        last = levels[H - 1]
        progress = last["end"][leaves, self._axis] - x[self._axis]
        tier = guaranteed[leaves].astype(float)
        margin = last["margin"][leaves] if margin_mode else np.zeros(len(leaves))
        if not self.preview or len(levels) <= H:
            pick = np.lexsort((-progress, -margin, -tier))[0]
            return int(leaves[pick]), H
        # Lazy preview.  A leaf's value is (tier, depth, margin, progress at that
        # depth); its best possible value (full depth, its deepest descendants'
        # largest progress) is known without checking anything.
        D = len(levels)
        val = levels[D - 1]["end"][:, self._axis] - x[self._axis]
        for k in range(D - 1, H - 1, -1):
            up = np.full(len(levels[k - 1]["funnel"]), -np.inf)
            np.maximum.at(up, levels[k]["parent"], val)
            val = up
        full = np.isfinite(val[leaves])
        ub_depth = np.where(full, D, H)
        ub_progress = np.where(full, val[leaves], progress)
        order = np.lexsort((-ub_progress, -margin, -ub_depth, -tier))
        best_key, best_leaf, best_depth = None, None, H
        for lo in range(0, len(order), PREVIEW_CHUNK):
            c = order[lo]
            bound = (tier[c], ub_depth[c], margin[c], ub_progress[c])
            if best_key is not None and best_key >= bound:
                break  # no candidate left can beat the best found
            chunk = order[lo : lo + PREVIEW_CHUNK]
            depth, reached = self._preview(levels, leaves[chunk], trees, x)
            for c, d, r in zip(chunk, depth, reached):
                key = (tier[c], int(d), margin[c], r)
                if best_key is None or key > best_key:
                    best_key, best_leaf, best_depth = key, int(leaves[c]), int(d)
        return best_leaf, best_depth

    def _preview(self, levels, ids, trees, x):
        """For plan leaves ``ids``: the deepest level with a clear descendant
        (``H`` if none) and the largest progress there.  Checks only descendants
        of ``ids`` whose parents are clear."""
        H = self.horizon
        depth = np.full(len(ids), H)
        reached = levels[H - 1]["end"][ids, self._axis] - x[self._axis]
        current, owner = ids, np.arange(len(ids))  # clear nodes, and their leaf
        for k in range(H, len(levels)):
            parent = levels[k]["parent"]
            where = np.full(len(levels[k - 1]["funnel"]), -1)
            where[current] = np.arange(len(current))
            mine = np.flatnonzero(where[parent] >= 0)
            self._check_level(levels, k, mine, trees, None)
            clear = mine[levels[k]["state"][mine] == 1]
            if not len(clear):
                break
            owner = owner[where[parent[clear]]]
            best = np.full(len(ids), -np.inf)
            np.maximum.at(best, owner, levels[k]["end"][clear, self._axis] - x[self._axis])
            got = np.isfinite(best)
            depth[got] = k + 1
            reached[got] = best[got]
            current = clear
        return depth, reached

    def _check_level(self, levels, k: int, ids: np.ndarray, trees: TreeSet, cap):
        """Check the unknown nodes ``ids`` of level ``k`` whose parent is clear."""
        lv = levels[k]
        ids = ids[lv["state"][ids] == 0]
        if k > 0:
            parent_state = levels[k - 1]["state"][lv["parent"][ids]]
            lv["state"][ids[parent_state == -1]] = -1
            ids = ids[parent_state == 1]
        if not len(ids):
            return
        batch = PlacedBatch(
            row=lv["row"][ids],
            turn=lv["turn"][ids],
            start=lv["start"][ids],
            position=lv["position"][ids],
            first_interval=np.zeros(len(ids), dtype=int),
            shift=lv["shift"][ids],
            spin=lv["spin"][ids],
        )
        clear, margin, _, _, _ = self.checker.check_batch(batch, trees, cap)
        lv["state"][ids] = np.where(clear, 1, -1)
        lv["margin"][ids] = margin

    def check_plan(self, steps, trees: TreeSet, first_interval: int = 0) -> list[bool]:
        """Whether each step of a plan (the first from ``first_interval`` on) is clear."""
        placed = [s.placed(first_interval if k == 0 else 0) for k, s in enumerate(steps)]
        return [r.clear for r in self.checker.check(placed, trees)]
