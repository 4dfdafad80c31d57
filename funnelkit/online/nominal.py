"""The baseline planner (the paper's straw man of Figure 5): the same library
and controllers and the same composable sequences, but no funnels.  A
sequence's nominal path (the polyline through ``x0``, placed at the current
pose and chained at nominal end poses) is acceptable when it misses every
known tree and stays inside the forest's walls; among those the planner
prefers the largest clearance, capped at ``clearance_cap`` metres (beyond it,
progress in +y decides).  A wall counts like a tree: the clearance is the
least distance from the path to the known trees and to each wall.  It shows
what ignoring the uncertainty costs.
"""

from __future__ import annotations

import time

import numpy as np

from funnelkit.library import FunnelLibrary
from funnelkit.online.collision import TreeSet
from funnelkit.online.placement import pose_of
from funnelkit.online.planner import Plan, PlanStep, ReplanResult, place_batch, steps_of
from funnelkit.online.sections import LibrarySections
from funnelkit.online.walls import wall_distance


def segment_polygon_distance(a: np.ndarray, b: np.ndarray, vertices: np.ndarray) -> np.ndarray:
    """Euclidean distance from segments ``[a_k, b_k]`` (``(S, 2)`` each) to a convex polygon."""
    edge = np.roll(vertices, -1, axis=0) - vertices
    normal = np.stack([edge[:, 1], -edge[:, 0]], axis=1)
    offset = np.sum(normal * vertices, axis=1)
    d = b - a
    # Cyrus-Beck: the part of each segment inside the polygon, s in [lo, hi].
    num = offset[None, :] - a @ normal.T  # (S, K): s * (n . d) <= num
    den = d @ normal.T
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = num / den
    lo = np.max(np.where(den < 0, ratio, -np.inf), axis=1, initial=0.0)
    hi = np.min(np.where(den > 0, ratio, np.inf), axis=1, initial=1.0)
    outside_parallel = np.any((den == 0) & (num < 0), axis=1)
    crosses = (lo <= hi) & ~outside_parallel
    # Disjoint convex sets: the distance is attained at an endpoint of one of them.
    rel_a = a[:, None, :] - vertices[None]  # (S, K, 2)
    s = np.clip(np.sum(rel_a * edge[None], axis=2) / np.sum(edge * edge, axis=1), 0.0, 1.0)
    dist_a = np.min(np.linalg.norm(rel_a - s[..., None] * edge[None], axis=2), axis=1)
    rel_b = b[:, None, :] - vertices[None]
    s = np.clip(np.sum(rel_b * edge[None], axis=2) / np.sum(edge * edge, axis=1), 0.0, 1.0)
    dist_b = np.min(np.linalg.norm(rel_b - s[..., None] * edge[None], axis=2), axis=1)
    dd = np.maximum(np.sum(d * d, axis=1), 1e-300)
    rel_v = vertices[None] - a[:, None, :]  # (S, K, 2)
    s = np.clip(np.sum(rel_v * d[:, None, :], axis=2) / dd[:, None], 0.0, 1.0)
    dist_v = np.min(np.linalg.norm(rel_v - s[..., None] * d[:, None, :], axis=2), axis=1)
    return np.where(crosses, 0.0, np.minimum(np.minimum(dist_a, dist_b), dist_v))


class NominalPlanner:
    """Largest-clearance sequences of nominal paths (see the module docstring)."""

    def __init__(
        self,
        library: FunnelLibrary,
        sections: LibrarySections,
        horizon: int = 2,
        clearance_cap: float = 5.0,
    ):
        self.library = library
        self.sections = sections
        self.horizon = horizon
        self.cap = float(clearance_cap)
        self._rotate = library.placement == "shift-xy-heading"
        self._paths = [f.x0[:, :2] for f in library.funnels]

    def clearance(
        self, funnel: int, turn: float, start, position, trees: TreeSet, first_interval: int = 0
    ) -> float:
        """Distance (m, capped) from the placed nominal path to the known trees and
        the walls (0: the path meets a tree or reaches a wall)."""
        path = self._paths[funnel][first_interval:]
        c, s = np.cos(turn), np.sin(turn)
        rel = path - np.asarray(start)
        world = np.stack([c * rel[:, 0] + s * rel[:, 1], -s * rel[:, 0] + c * rel[:, 1]], axis=1)
        world += np.asarray(position)
        # The signed distance to a half-plane is linear along a segment: the
        # polyline's least is at a vertex.
        best = min(self.cap, max(0.0, float(np.min(wall_distance(trees.walls, world)))))
        if len(trees) == 0 or best <= 0.0:
            return best
        lo, hi = world.min(axis=0), world.max(axis=0)
        gap = np.maximum(np.maximum(lo - trees.centers, trees.centers - hi), 0.0)
        near = np.flatnonzero(np.linalg.norm(gap, axis=1) - trees.radii < best)
        for t in near:
            k = int(trees.edge_mask[t].sum())
            verts = trees.corners[t, :k]
            best = min(best, float(segment_polygon_distance(world[:-1], world[1:], verts).min()))
            if best <= 0.0:
                return 0.0
        return best

    def replan(self, x: np.ndarray, trees: TreeSet) -> ReplanResult:
        started = time.perf_counter()
        F = self.sections.count
        funnel = np.arange(F)
        parent = np.full(F, -1)
        pose = np.tile(np.array(pose_of(x)), (F, 1))
        above = np.full(F, np.inf)
        levels = []
        for level in range(self.horizon):
            turn, start, position, end = place_batch(self.sections, self._rotate, pose, funnel)
            clearance = np.array(
                [
                    self.clearance(f, tr, st, po, trees)
                    for f, tr, st, po in zip(funnel, turn, start, position)
                ]
            )
            score = np.minimum(clearance, above)
            zeros = np.zeros(len(funnel))
            levels.append(
                dict(
                    funnel=funnel,
                    row=funnel,
                    parent=parent,
                    turn=turn,
                    start=start,
                    position=position,
                    shift=zeros,
                    spin=zeros,
                    end=end,
                    score=score,
                )
            )
            if level == self.horizon - 1:
                break
            ok = np.flatnonzero(score > 0.0)
            local, funnel = np.nonzero(self.library.composable[funnel[ok]])
            parent = ok[local]
            pose, above = end[parent], score[parent]
        last = levels[-1]
        leaves = np.flatnonzero(last["score"] > 0.0) if len(levels) == self.horizon else []
        plan = None
        if len(leaves):
            progress = last["end"][leaves, 1] - x[1]
            order = np.lexsort((-progress, -last["score"][leaves]))
            best = int(leaves[order[0]])
            plan = Plan(
                steps_of(levels, best), float(progress[order[0]]), float(last["score"][best])
            )
        return ReplanResult(
            plan, len(last["funnel"]), F, len(leaves), time.perf_counter() - started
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
