"""ReplanFunnels of Algorithm 1: pick a sequence of ``H`` composable funnels.

A sequence ``(F_1, ..., F_H)`` (consecutive pairs composable in the library's
``/composable`` sense) is *acceptable* at state ``x`` when

1. *inlet*: ``x`` lies in ``F_1`` placed at ``x``'s own pose, and
2. *no collision*: no funnel of the sequence meets a known tree or a wall of
   the forest (QP (7), :mod:`collision`; the walls are always known).

``F_1`` is checked exactly where it will be flown.  ``F_k`` (``k >= 2``) is
checked at the nominal end pose of ``F_{k-1}``, by default (``look_ahead:
outlet``) with its sections grown for every pose the predecessor's outlet
allows (:func:`sections.grown_sections`; from ``F_3`` on, the further pose
errors are added as ``shift`` / ``turn``, see :mod:`collision`): then it is
collision-free wherever in the outlet the plane arrives, so the plan is a
guarantee with respect to the trees known when it was made.  ``look_ahead:
nominal`` checks it at the nominal pose only (a heuristic).  Either way, when
the plane actually switches to it, the flight checks it again, exactly, at
the actual pose, and never switches to a funnel that fails or was not checked.

Preference: ``progress`` (largest nominal advance in +y, the paper's ordering;
the first acceptable sequence wins) or ``margin`` (largest ``min V*/rho`` over
the sequence, capped at ``margin_cap``; ties broken by progress).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from funnelkit.arrays import wrap_angle
from funnelkit.library import FunnelLibrary
from funnelkit.online.collision import CollisionChecker, PlacedBatch, PlacedFunnel, TreeSet
from funnelkit.online.placement import Placement, pose_of
from funnelkit.online.sections import LibrarySections

#: How later funnels of a sequence are checked (see the module docstring).
LOOK_AHEAD = ("outlet", "nominal")
#: Slack on the inlet test ``V <= rho``: zero, the test is exact.
INLET_TOL = 0.0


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
    steps: tuple[PlanStep, ...]
    progress: float
    margin: float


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


def inlet_values(library: FunnelLibrary, x: np.ndarray) -> np.ndarray:
    """``V_i(x, 0) / rho_i(0)`` for every funnel placed at ``x``'s pose.

    Placed at ``x``'s own pose, a funnel's start matches ``x`` in position (and,
    for ``shift-xy-heading``, in heading): only the remaining coordinates count.
    """
    x00 = np.array([f.x0[0] for f in library.funnels])
    S0 = np.array([f.S[0] for f in library.funnels])
    rho0 = np.array([f.rho[0] for f in library.funnels])
    return _inlet(x00, S0, rho0, library.placement == "shift-xy-heading", x)


def _inlet(x00, S0, rho0, rotate: bool, x) -> np.ndarray:
    dev = np.zeros_like(x00)
    if not rotate:
        dev[:, 2] = wrap_angle(x[2] - x00[:, 2])
    dev[:, 3] = x[3] - x00[:, 3]
    return np.einsum("fi,fij,fj->f", dev, S0, dev) / rho0


def place_batch(sections: LibrarySections, rotate: bool, pose: np.ndarray, funnel: np.ndarray):
    """Placements of ``funnel (n,)`` at world poses ``pose (n, 3)``: arrays
    ``turn (n,)``, own ``start (n, 2)``, world ``position (n, 2)``, and the
    nominal world end pose ``(n, 3)`` (see :mod:`placement`)."""
    start = sections.start[funnel]
    end = sections.end[funnel]
    turn = wrap_angle(pose[:, 2] - start[:, 2]) if rotate else np.zeros(len(funnel))
    c, s = np.cos(turn), np.sin(turn)
    rel = end[:, :2] - start[:, :2]
    end_pose = np.stack(  # R(-turn) (p - start) + position
        [
            c * rel[:, 0] + s * rel[:, 1] + pose[:, 0],
            -s * rel[:, 0] + c * rel[:, 1] + pose[:, 1],
            end[:, 2] + turn,
        ],
        axis=1,
    )
    return turn, start[:, :2], pose[:, :2], end_pose


def steps_of(levels, leaf: int) -> tuple[PlanStep, ...]:
    """The plan steps from the root to ``leaf`` of the last level (parent links)."""
    steps = []
    k = leaf
    for nodes in reversed(levels):
        placement = Placement(
            turn=float(nodes["turn"][k]),
            start=(float(nodes["start"][k, 0]), float(nodes["start"][k, 1])),
            position=(float(nodes["position"][k, 0]), float(nodes["position"][k, 1])),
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
        library: FunnelLibrary,
        sections: LibrarySections,
        checker: CollisionChecker,
        horizon: int = 2,
        objective: str = "progress",
        margin_cap: float = 9.0,
        look_ahead: str = "outlet",
    ):
        if look_ahead not in LOOK_AHEAD:
            raise ValueError(f"unknown look-ahead {look_ahead!r}")
        self.look_ahead = look_ahead
        self.library = library
        self.sections = sections
        self.checker = checker
        self.horizon = horizon
        self.objective = objective
        self.margin_cap = margin_cap
        self._rotate = library.placement == "shift-xy-heading"
        self._turn_err = sections.outlet_turn if self._rotate else np.zeros(sections.count)
        self._length = np.linalg.norm(sections.end[:, :2] - sections.start[:, :2], axis=1)
        self._x00 = np.array([f.x0[0] for f in library.funnels])
        self._S0 = np.array([f.S[0] for f in library.funnels])
        self._rho0 = np.array([f.rho[0] for f in library.funnels])
        # Number of sequences of `horizon` funnels starting with each funnel.
        paths = np.ones(sections.count)
        comp = library.composable.astype(float)
        for _ in range(horizon - 1):
            paths = comp @ paths
        self._paths = paths.astype(int)

    def inlet_values(self, x: np.ndarray) -> np.ndarray:
        return _inlet(self._x00, self._S0, self._rho0, self._rotate, x)

    def _children(self, pose: np.ndarray, funnel: np.ndarray):
        return place_batch(self.sections, self._rotate, pose, funnel)

    def sequence_tree(self, x: np.ndarray, inlet: np.ndarray) -> list[dict]:
        """Every sequence prefix from state ``x`` (first funnels: those passing the
        inlet test), placed but not checked: one dict of arrays per level, with
        ``parent`` links into the level above."""
        funnel = np.flatnonzero(inlet)
        n = len(funnel)
        row, parent = funnel.copy(), np.full(n, -1)
        pose = np.tile(np.array(pose_of(x)), (n, 1))
        shift, spin = np.zeros(n), np.zeros(n)  # pose errors the row does not cover
        err_shift, err_spin = np.zeros(n), np.zeros(n)  # all pose errors of the start
        levels = []
        for level in range(self.horizon):
            turn, start, position, end = self._children(pose, funnel)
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
            if level == self.horizon - 1 or not len(funnel):
                break
            kid_of, child = np.nonzero(self.library.composable[funnel])
            f_prev = funnel[kid_of]
            # The child's row covers its parent's outlet; errors of the parent's
            # own placement move the parent's end (by <= shift + spin * length)
            # and turn the outlet (by <= spin) on top of it.
            dev = err_shift[kid_of] + err_spin[kid_of] * self._length[f_prev]
            shift = dev + err_spin[kid_of] * self.sections.outlet_shift[f_prev]
            spin = err_spin[kid_of]
            err_shift = dev + self.sections.outlet_shift[f_prev]
            err_spin = err_spin[kid_of] + self._turn_err[f_prev]
            if self.look_ahead == "nominal":  # the nominal placement only (a heuristic)
                row, shift, spin = child.copy(), np.zeros(len(child)), np.zeros(len(child))
            else:
                row = self.sections.look_ahead(f_prev, child)
            funnel, pose, parent = child, end[kid_of], kid_of
        return levels

    def replan(self, x: np.ndarray, trees: TreeSet) -> ReplanResult:
        """ReplanFunnels: the preferred acceptable sequence from ``x``, or none.

        Every sequence is evaluated, level by level (one batched check per
        level); a prefix that collides makes all its continuations unacceptable,
        so they are not checked.  With the progress objective the result is the
        first acceptable sequence in order of progress, as in Algorithm 1.
        """
        started = time.perf_counter()
        margin_mode = self.objective == "margin"
        cap = self.margin_cap if margin_mode else None
        inlet = self.inlet_values(x) <= 1.0 + INLET_TOL
        levels = self.sequence_tree(x, inlet)
        H = self.horizon
        plan, acceptable = None, 0
        if len(levels) == H and len(levels[-1]["funnel"]):
            for k, lv in enumerate(levels):
                n = len(lv["funnel"])
                lv["state"] = np.zeros(n, dtype=np.int8)  # 0 unknown, 1 clear, -1 not
                lv["margin"] = np.full(n, np.inf)
                self._check_level(levels, k, np.arange(n), trees, cap)
                if k > 0:
                    parent = lv["parent"]
                    lv["margin"] = np.minimum(lv["margin"], levels[k - 1]["margin"][parent])
            last = levels[-1]
            leaves = np.flatnonzero(last["state"] == 1)
            acceptable = len(leaves)
            if acceptable:
                progress = last["end"][leaves, 1] - x[1]
                if margin_mode:
                    pick = np.lexsort((-progress, -last["margin"][leaves]))[0]
                else:
                    pick = np.argsort(-progress, kind="stable")[0]
                best = int(leaves[pick])
                plan = Plan(
                    steps_of(levels, best), float(progress[pick]), float(last["margin"][best])
                )
        return ReplanResult(
            plan,
            int(self._paths[inlet].sum()),
            int(inlet.sum()),
            acceptable,
            time.perf_counter() - started,
        )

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
