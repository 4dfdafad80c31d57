"""The baseline planner (the paper's straw man of Figure 5): the same library
and controllers, the same composable sequences and the same search as the
funnel planner (:mod:`planner`: ``horizon`` funnels planned, ``preview``
more that only rank), but no funnels.  A sequence's nominal path (the
polyline through ``x0``, placed at the current pose and chained at nominal
end poses) is acceptable when it misses every known tree and stays inside
the forest's walls.  Preference, lexicographic: the deepest level whose path
is clear (preview included), then the plan's clearance (the least distance
from its path to the known trees and walls, capped at ``clearance_cap``
metres), then progress along the model's progress axis at that depth.  It
shows what ignoring the uncertainty costs.
"""

from __future__ import annotations

import time

import numpy as np

from funnelkit.online.planning.clearance import padded_paths, path_clearance, simplified_path
from funnelkit.online.planning.collision import TreeSet
from funnelkit.online.planning.funnels import FunnelGeometry
from funnelkit.online.planning.placement import motion_of
from funnelkit.online.planning.planner import Plan, PlanStep, ReplanResult, steps_of
from funnelkit.online.planning.swept_batch import BatchSweptChecker
from funnelkit.online.planning.swept_shadow import SweptShadowChecker, SweptShadows

#: The smallest ball (m) swept along a nominal path in the 3-D check (a point body).
MIN_BALL_M = 1e-3
#: Clearance cap (m) of preview levels: only "is the path clear" is asked there.
PREVIEW_CAP = 1e-3


class SweptPaths:
    """The nominal paths of a library in any dimension, with the body ball (radius
    ``r``, at least ``MIN_BALL_M``) swept along them: the swept-shadow check
    (:mod:`swept_shadow`) of shadows of shape ``r^2 I``.  Its touch value ``v``
    against an obstacle is ``(distance / r)^2``, so the clearance of the ball is
    ``r (sqrt(v) - 1)``, exact up to the check's certified lower bound."""

    def __init__(self, geometry: FunnelGeometry):
        self.radius = max(geometry.body_radius, MIN_BALL_M)
        self.vertical_axis = geometry.vertical_axis
        self.sense = geometry.sense
        d = geometry.dimension
        self.shadows = []
        for f in geometry.library.funnels:
            p = f.x0[:, list(geometry.model.position)]
            N = len(p)
            W = np.tile(self.radius**2 * np.eye(d), (N - 1, 1, 1))
            lo = np.minimum(p[:-1], p[1:]) - self.radius
            hi = np.maximum(p[:-1], p[1:]) + self.radius
            self.shadows.append(SweptShadows(np.arange(N - 1), p[:-1].copy(), np.diff(p, axis=0),
                                             W, lo, hi, self.radius))
        self.checker = SweptShadowChecker()
        self._batch = BatchSweptChecker(self.checker.solver, self.checker.stats)

    def clearance(self, funnel, turn, start, position, trees, cap: float,
                  first_interval: int = 0) -> np.ndarray:
        """Clearances (m, capped at ``cap``; 0: the ball meets an obstacle or a wall),
        all placements in one batch (:mod:`swept_batch`; turned ones with their
        shadows turned into the world)."""
        r = self.radius
        value_cap = ((cap + r) / r) ** 2
        Q = len(funnel)
        if not Q:
            return np.zeros(0)
        if np.any(np.asarray(turn, float) != 0.0):  # turned: shadows turned into the world
            motions = [motion_of(float(turn[q]), start[q], position[q], self.sense,
                                 self.vertical_axis) for q in range(Q)]
            shadows = [self.shadows[int(f)].turned(m.rotation) for f, m in zip(funnel, motions)]
            translation = np.array([m.translation for m in motions])
        else:
            shadows = [self.shadows[int(f)] for f in funnel]
            translation = np.asarray(position, float) - np.asarray(start, float)
        verdicts = self._batch.check(shadows, translation.reshape(Q, -1),
                                     np.full(Q, int(first_interval)), trees.obstacles,
                                     trees.arrays, trees.walls, value_cap)
        return np.where(verdicts.clear,
                        np.minimum(cap, r * (np.sqrt(np.maximum(verdicts.margin, 1.0)) - 1.0)),
                        0.0)


class NominalPlanner:
    """Largest-clearance sequences of nominal paths (see the module docstring)."""

    def __init__(
        self,
        geometry: FunnelGeometry,
        horizon: int = 2,
        clearance_cap: float = 5.0,
        preview: int = 0,
        preview_chain: str = "composable",
    ):
        self.geometry = geometry
        self.library = library = geometry.library
        self._chain = geometry.preview_relation(preview_chain)
        self.sections = geometry.sections
        self.horizon = horizon
        self.preview = preview
        self.cap = float(clearance_cap)
        self._heading = geometry.heading
        self._axis = geometry.axis
        self._tails = {}  # (funnel, first sample) -> simplified path from that sample on
        if geometry.dimension != 2:
            self._swept = SweptPaths(geometry)
            return
        self._paths = padded_paths([simplified_path(geometry.positions(f.x0))
                                    for f in library.funnels])
        self._samples = [geometry.positions(f.x0) for f in library.funnels]

    def _world(self, funnel, turn, start, position, paths=None) -> np.ndarray:
        """Placed nominal paths ``(Q, P, 2)`` of ``funnel (Q,)`` (or of ``paths``)."""
        rel = (self._paths[funnel] if paths is None else paths) - start[:, None, :]
        c, s = np.cos(turn)[:, None], np.sin(turn)[:, None]
        return np.stack(
            [c * rel[..., 0] + s * rel[..., 1], -s * rel[..., 0] + c * rel[..., 1]], axis=-1
        ) + position[:, None, :]

    def clearance(
        self, funnel: int, turn: float, start, position, trees: TreeSet, first_interval: int = 0
    ) -> float:
        """Distance (m, capped) from the placed nominal path (from sample
        ``first_interval`` on) to the known trees and the walls (0: the path
        meets a tree or reaches a wall)."""
        if self.geometry.dimension != 2:
            return float(self._swept.clearance(
                np.array([funnel]), np.array([turn]), np.asarray(start, float)[None],
                np.asarray(position, float)[None], trees, self.cap, first_interval)[0])
        key = (int(funnel), int(first_interval))
        if key not in self._tails:  # flights ask again at every newly sensed tree
            self._tails[key] = simplified_path(self._samples[funnel][first_interval:])
        world = self._world(
            None,
            np.array([turn]),
            np.asarray(start, float)[None],
            np.asarray(position, float)[None],
            self._tails[key][None],
        )
        return float(path_clearance(world, trees, self.cap)[0])

    def replan(self, x: np.ndarray, trees: TreeSet) -> ReplanResult:
        started = time.perf_counter()
        F, H = self.sections.count, self.horizon
        funnel = np.arange(F)
        parent = np.full(F, -1)
        pose = self.geometry.first_poses(x, funnel)
        above = np.full(F, np.inf)
        levels = []
        for level in range(H + self.preview):
            turn, start, position, end = self.geometry.place_batch(pose, funnel)
            # The plan's levels need their clearance; preview levels only whether
            # their path is clear (a small cap keeps that cheap).
            cap = self.cap if level < H else PREVIEW_CAP
            if self.geometry.dimension == 2:
                clear = path_clearance(self._world(funnel, turn, start, position), trees, cap)
            else:
                clear = self._swept.clearance(funnel, turn, start, position, trees, cap)
            score = np.minimum(clear, above) if level < H else clear
            zeros = np.zeros(len(funnel))
            ok = (score > 0.0) if level < H else (clear > 0.0) & (above > 0.0)
            levels.append(
                dict(
                    funnel=funnel, row=funnel, parent=parent, turn=turn, start=start,
                    position=position, shift=zeros, spin=zeros, end=end, score=score, ok=ok,
                )
            )
            if level == H + self.preview - 1:
                break
            keep = np.flatnonzero(ok)
            relation = self.library.composable if level + 1 < H else self._chain
            local, funnel = np.nonzero(relation[levels[-1]["funnel"][keep]])
            parent = keep[local]
            pose = self.geometry.child_poses(end[parent], levels[-1]["funnel"][parent], funnel)
            above = score[parent] if level + 1 < H else np.ones(len(parent))
        plan, leaves = None, []
        if len(levels) >= H:
            last = levels[H - 1]
            leaves = np.flatnonzero(last["ok"])
        if len(leaves):
            # Deepest clear level below each leaf, and the largest progress there.
            depth = np.full(len(last["funnel"]), H)
            axis = self._axis
            reached = last["end"][:, axis] - x[axis]
            for k in range(H, len(levels)):
                best = np.where(levels[k]["ok"], levels[k]["end"][:, axis] - x[axis], -np.inf)
                for j in range(k, H - 1, -1):
                    up = np.full(len(levels[j - 1]["funnel"]), -np.inf)
                    np.maximum.at(up, levels[j]["parent"], best)
                    best = up
                got = np.isfinite(best)
                depth[got] = k + 1
                reached[got] = best[got]
            order = np.lexsort((-reached[leaves], -last["score"][leaves], -depth[leaves]))
            best_leaf = int(leaves[order[0]])
            plan = Plan(
                steps_of(levels[:H], best_leaf, self._heading, self.geometry.sense,
                         self.geometry.vectors),
                float(last["end"][best_leaf, axis] - x[axis]),
                float(last["score"][best_leaf]),
                False,
                int(depth[best_leaf]),
            )
        return ReplanResult(
            plan, len(levels[H - 1]["funnel"]) if len(levels) >= H else 0, F, len(leaves),
            time.perf_counter() - started,
        )

    def check_plan(
        self, steps: list[PlanStep], trees: TreeSet, first_interval: int = 0
    ) -> list[bool]:
        """Whether each step's nominal path (the first from ``first_interval`` on)
        misses the trees."""
        out = []
        for k, step in enumerate(steps):
            p = step.placement
            out.append(
                self.clearance(
                    step.funnel, p.turn, p.start, p.position, trees, first_interval if k == 0 else 0
                )
                > 0.0
            )
        return out
