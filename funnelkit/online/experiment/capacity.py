"""Library capacity (the paper's section 6.4): with the whole forest known, does
some chain of composable, placed funnels carry the robot from the start to the
goal, every funnel clear of every tree and wall?

*The chain.*  Exactly as the online planner builds its sequences
(:meth:`FunnelPlanner.sequence_tree`), with the same objects:

- a first funnel is one whose inlet holds the flight's start state
  (:meth:`FunnelGeometry.admits`), placed for that state
  (:meth:`FunnelGeometry.first_poses`: at the state's own pose, or, for
  ``inlet_set: projection``, off it by the inlet's start error ``c*``);
- funnel ``j`` may follow ``i`` when ``(i, j)`` is in the library's
  composability relation, and is placed where the planner places it, at
  ``i``'s nominal end (:meth:`FunnelGeometry.child_poses`, which moves the
  start by ``c*`` of ``j`` at that end);
- every funnel of the chain is checked, as placed, by the flight's own checker
  (:meth:`FunnelGeometry.checker`: QP (7) behind the exact prune in 2-D, the
  swept-shadow check in 3-D) against every tree, the walls and the start edge;
- the chain reaches the goal when its last funnel's whole outlet lies beyond
  the goal line (``end - half-width of the outlet's shadow along the progress
  axis >= goal``), so every state the funnel can end in has crossed it.

*The search* is best-first over funnel sequences, the node with the most
nominal progress first (the paper's ordering), and stops at the first chain.
It is exhaustive up to a bound, :class:`SearchBound`:

- ``nodes``: at most this many placed funnels are expanded (their successors
  placed and checked);
- ``depth``: chains longer than this are not extended;
- ``cell_m``, ``cell_deg``: *pose pruning*.  A clear funnel is not queued for
  expansion when one of the same class (same successors, same start offsets:
  the same continuations from the same pose) already was, ending in the same
  cell of (position, heading) quantised by ``cell_m`` and ``cell_deg``
  (``cell_deg = 0``: headings are not quantised, only equal ones share a
  cell).  Poses in one cell differ by up to a cell, and their continuations
  are checked at slightly different places, so pruning *may* lose a chain; it
  is part of the bound, and the merges are counted (``merged``).  ``cell_m =
  0`` turns it off (then only the depth and the node budget bound the search,
  as in the brute-force test).

``bound_hit`` is true when the node budget or the depth stopped a search that
found no chain; ``exact`` when the verdict holds whatever the pruning (a chain
was found, or the search ran dry with no bound hit and no pose merged).  A
chain that is found is real whatever the bound (each of its funnels passed the
exact check; :func:`validate_chain` checks it again, from scratch).  So
``traversable: false`` with ``bound_hit: false`` means: no chain on the pose
graph quantised by the cells (and none at all when ``exact``), and
``traversable: true`` is exact.

*What capacity is not.*  A flight may switch funnels before a funnel's end
(the planner replans when it senses new trees) and places the next funnel at
the actual state, not at a nominal end; capacity chains switch only at ends,
at nominal poses, which is what composability certifies.  So the online goal
rate can exceed capacity on a forest; :func:`capacity_runs.capacity_exceeded`
lists where it did.
"""

from __future__ import annotations

import heapq
import math
import time
from dataclasses import dataclass

import numpy as np

from funnelkit.core.arrays import wrap_angle
from funnelkit.online.planning.collision import PlacedBatch, PlacedFunnel, TreeSet
from funnelkit.online.planning.placement import Placement
from funnelkit.online.planning.swept_checker import ObstacleSet

#: Default node budget: funnels expanded per forest.
DEFAULT_NODES = 20000
#: Default longest chain (funnels).
DEFAULT_DEPTH = 60
#: Default pose cell: position (m) and heading (degrees).
DEFAULT_CELL_M = 0.25
DEFAULT_CELL_DEG = 2.0


@dataclass(frozen=True)
class SearchBound:
    """What bounds the search (module docstring)."""

    nodes: int = DEFAULT_NODES
    depth: int = DEFAULT_DEPTH
    cell_m: float = DEFAULT_CELL_M
    cell_deg: float = DEFAULT_CELL_DEG

    def __post_init__(self):
        if self.nodes < 1 or self.depth < 1:
            raise ValueError("expected a node budget and a depth of at least 1")
        cells = self.cell_m + self.cell_deg
        if not (self.cell_m >= 0.0 and self.cell_deg >= 0.0) or math.isinf(cells):
            raise ValueError("expected finite cells >= 0")

    def as_record(self) -> dict:
        return {"nodes": self.nodes, "depth": self.depth, "cell_m": self.cell_m,
                "cell_deg": self.cell_deg}


@dataclass(frozen=True)
class ChainLink:
    """One funnel of a chain and where it is placed."""

    funnel: int
    name: str
    placement: Placement

    def as_record(self) -> dict:
        p = self.placement
        return {"funnel": self.name, "index": self.funnel, "turn_rad": p.turn,
                "start": list(p.start), "position": list(p.position)}


@dataclass(frozen=True)
class CapacityResult:
    """The verdict on one forest and what the search did."""

    traversable: bool
    chain: tuple[ChainLink, ...]
    bound_hit: bool
    bound: SearchBound
    expanded: int  # funnels whose successors were placed and checked
    checked: int  # placed funnels checked
    clear: int  # of them, clear
    merged: int  # clear funnels not expanded: their pose cell was taken (pruning)
    depth_cut: int  # clear funnels not expanded: at the depth bound
    deepest: int  # the longest chain of clear funnels seen
    best_progress_m: float  # the most nominal progress of a clear funnel's end
    seconds: float

    @property
    def exact(self) -> bool:
        """The verdict holds for every chain, pruning aside: a chain was found, or
        the search ran out of funnels to expand with no bound hit and no pose merged."""
        return self.traversable or (not self.bound_hit and self.merged == 0)

    def as_record(self) -> dict:
        return {
            "traversable": self.traversable,
            "exact": self.exact,
            "chain": [link.as_record() for link in self.chain],
            "bound_hit": self.bound_hit,
            "bound": self.bound.as_record(),
            "statistics": {
                "expanded": self.expanded, "checked": self.checked, "clear": self.clear,
                "merged": self.merged, "depth_cut": self.depth_cut, "deepest": self.deepest,
                "best_progress_m": self.best_progress_m, "seconds": self.seconds,
            },
        }


def known_obstacles(geometry, forest):
    """The whole forest as the checker reads it (the walls and start edge included)."""
    return TreeSet.of(forest) if geometry.dimension == 2 else ObstacleSet.of(forest)


def outlet_shadow(geometry) -> np.ndarray:
    """``(F, d, d)``: each funnel's outlet shadow on the position, ``rho S^-1``."""
    pos = list(geometry.model.position)
    return np.array([f.rho[-1] * np.linalg.inv(f.S[-1])[np.ix_(pos, pos)]
                     for f in geometry.library.funnels])


def funnel_classes(geometry) -> np.ndarray:
    """``(F,)``: funnels with the same successors and the same start offsets of
    them have the same continuations from the same end pose; one class each."""
    keys = {}
    out = np.zeros(geometry.count, dtype=int)
    for f in range(geometry.count):
        key = (geometry.composable[f].tobytes(), np.round(geometry.chain_offset[f], 12).tobytes())
        out[f] = keys.setdefault(key, len(keys))
    return out


class _Nodes:
    """Placed, checked funnels of one search, as growing lists (parent links)."""

    def __init__(self):
        self.funnel, self.turn, self.start, self.position = [], [], [], []
        self.end, self.parent, self.depth = [], [], []

    def add(self, funnel, turn, start, position, end, parent, depth) -> int:
        for name, value in (("funnel", int(funnel)), ("turn", float(turn)), ("start", start),
                            ("position", position), ("end", end), ("parent", int(parent)),
                            ("depth", int(depth))):
            getattr(self, name).append(value)
        return len(self.funnel) - 1

    def chain(self, k: int, geometry) -> tuple[ChainLink, ...]:
        links = []
        while k >= 0:
            f = self.funnel[k]
            placement = Placement(self.turn[k], tuple(float(v) for v in self.start[k]),
                                  tuple(float(v) for v in self.position[k]), geometry.heading,
                                  geometry.sense, geometry.vectors)
            links.append(ChainLink(f, geometry.library.funnels[f].name, placement))
            k = self.parent[k]
        return tuple(reversed(links))


class ChainSearch:
    """The capacity search over one library's funnels (module docstring)."""

    def __init__(self, geometry, checker=None):
        self.geometry = geometry
        self.checker = checker if checker is not None else geometry.checker()
        self.classes = funnel_classes(geometry)
        self.shadow = outlet_shadow(geometry)
        self.axis = geometry.axis
        d = geometry.dimension
        self._radius, self._eps = None, 0.0
        if d == 2:  # only trees a funnel can reach are handed to the checker
            sec = geometry.sections
            F = geometry.count
            reach = float(np.max(np.where(sec.valid[:F], sec.reach[:F], 0.0)))
            offset = float(np.max(np.linalg.norm(geometry.chain_offset, axis=-1), initial=0.0))
            self._radius = reach + max(offset, geometry.start_offset)
            self._eps = float(np.max(np.where(sec.valid[:F], sec.grow[:F], 0.0)))

    def reaches_goal(self, funnel, turn, end, goal: float) -> np.ndarray:
        """Whether each placed funnel's whole outlet lies beyond the goal line: its
        nominal end minus the outlet shadow's half-width along the progress axis."""
        d = self.geometry.dimension
        v = np.zeros((len(funnel), d))
        v[:, self.axis] = 1.0
        c, s = np.cos(turn), np.sin(turn)  # the world direction in the own frame, R(turn) v
        v[:, 0], v[:, 1] = c * v[:, 0] - s * v[:, 1], s * v[:, 0] + c * v[:, 1]
        half = np.sqrt(np.einsum("ki,kij,kj->k", v, self.shadow[funnel], v))
        return end[:, self.axis] - half >= goal

    def _check(self, funnel, pose, trees):
        """Place ``funnel`` at start poses ``pose`` and check them: placement arrays
        and the verdicts."""
        turn, start, position, end = self.geometry.place_batch(pose, funnel)
        if self._radius is not None:
            trees = trees.near(pose[0, : self.geometry.dimension], self._radius
                               + float(np.max(np.linalg.norm(pose[:, :-1] - pose[0, :-1], axis=1))),
                               self._eps)
        n = len(funnel)
        batch = PlacedBatch(row=np.asarray(funnel, dtype=int), turn=turn, start=start,
                            position=position, first_interval=np.zeros(n, dtype=int),
                            shift=np.zeros(n), spin=np.zeros(n))
        clear = self.checker.check_batch(batch, trees)[0]
        return turn, start, position, end, np.asarray(clear, dtype=bool)

    def _key(self, funnel: int, end: np.ndarray, bound: SearchBound):
        d = self.geometry.dimension
        cell = tuple(np.floor(end[:d] / bound.cell_m).astype(int))
        if self.geometry.heading is None:
            return (int(self.classes[funnel]), *cell)
        heading = float(wrap_angle(end[d]))
        if not bound.cell_deg:
            return (int(self.classes[funnel]), *cell, heading)
        turn = int(math.floor(heading / math.radians(bound.cell_deg)))
        return (int(self.classes[funnel]), *cell, turn)

    def search(self, forest, x: np.ndarray, bound: SearchBound = SearchBound()) -> CapacityResult:
        """Best-first search for a chain from state ``x`` to ``forest``'s goal."""
        started = time.perf_counter()
        geometry, goal = self.geometry, float(forest.goal)
        trees = known_obstacles(geometry, forest)
        nodes, heap, seen = _Nodes(), [], set()
        stats = dict(expanded=0, checked=0, clear=0, merged=0, depth_cut=0, deepest=0)
        best = [-math.inf]

        def offer(funnel, pose, parent, depth):
            """Check the funnels; return a node that reaches the goal, or None."""
            turn, start, position, end, clear = self._check(funnel, pose, trees)
            stats["checked"] += len(funnel)
            ids = np.flatnonzero(clear)
            stats["clear"] += len(ids)
            if not len(ids):
                return None
            stats["deepest"] = max(stats["deepest"], depth)
            best[0] = max(best[0], float(np.max(end[ids, self.axis])))
            done = self.reaches_goal(funnel[ids], turn[ids], end[ids], goal)
            for q, reached in zip(ids, done):
                if reached:
                    return nodes.add(funnel[q], turn[q], start[q], position[q], end[q], parent,
                                     depth)
            for q in ids:
                if depth >= bound.depth:
                    stats["depth_cut"] += 1
                    continue
                if bound.cell_m > 0.0:
                    key = self._key(int(funnel[q]), end[q], bound)
                    if key in seen:
                        stats["merged"] += 1
                        continue
                    seen.add(key)
                k = nodes.add(funnel[q], turn[q], start[q], position[q], end[q], parent, depth)
                heapq.heappush(heap, (-float(end[q, self.axis]), k))
            return None

        first = np.flatnonzero(geometry.admits(x))
        found = offer(first, geometry.first_poses(x, first), -1, 1) if len(first) else None
        out_of_budget = False
        while found is None and heap:
            if stats["expanded"] >= bound.nodes:
                out_of_budget = True
                break
            _, k = heapq.heappop(heap)
            stats["expanded"] += 1
            parent = nodes.funnel[k]
            child = np.flatnonzero(geometry.composable[parent])
            if not len(child):
                continue
            end_pose = np.tile(nodes.end[k], (len(child), 1))
            pose = geometry.child_poses(end_pose, np.full(len(child), parent), child)
            found = offer(child, pose, k, nodes.depth[k] + 1)
        traversable = found is not None
        return CapacityResult(
            traversable=traversable,
            chain=nodes.chain(found, geometry) if traversable else (),
            bound_hit=not traversable and (out_of_budget or stats["depth_cut"] > 0),
            bound=bound,
            best_progress_m=best[0] if math.isfinite(best[0]) else 0.0,
            seconds=time.perf_counter() - started,
            **stats,
        )


#: Placements recomputed from a chain agree with the stored ones to this (m, rad).
PLACEMENT_TOL = 1e-9


@dataclass(frozen=True)
class ChainCheck:
    """A chain re-checked from scratch (:func:`validate_chain`)."""

    inlet: bool  # the first funnel's inlet holds the start state
    composable: bool  # every consecutive pair is in the relation
    placed: bool  # every placement is where the planner would place it
    clear: tuple[bool, ...]  # each funnel, checked alone against the whole forest
    goal: bool  # the last funnel's outlet lies beyond the goal line

    @property
    def ok(self) -> bool:
        return self.inlet and self.composable and self.placed and all(self.clear) and self.goal


def _same_placement(a: Placement, b: Placement) -> bool:
    return (abs(float(wrap_angle(a.turn - b.turn))) <= PLACEMENT_TOL
            and np.allclose(a.start, b.start, rtol=0.0, atol=PLACEMENT_TOL)
            and np.allclose(a.position, b.position, rtol=0.0, atol=PLACEMENT_TOL))


def validate_chain(geometry, forest, chain, x: np.ndarray, checker=None) -> ChainCheck:
    """Check ``chain`` again by another route than the search's: each placement
    recomputed one at a time (:meth:`FunnelGeometry.place` for the state at the
    predecessor's nominal end, moved to the world by its :class:`Placement`;
    ``shift-xyz-yaw``: :meth:`FunnelGeometry.place_after`, turned by the
    predecessor's nominal yaw change),
    each funnel checked alone against the whole forest, and the goal from the
    world-frame outlet shadow."""
    if not chain:
        return ChainCheck(False, False, False, (), False)
    checker = checker if checker is not None else geometry.checker()
    trees = known_obstacles(geometry, forest)
    funnels = geometry.library.funnels
    state, placed = np.asarray(x, dtype=float), True
    for k, link in enumerate(chain):
        prev = chain[k - 1] if k else None
        again = (geometry.place_after(prev.placement, prev.funnel, link.funnel, state)
                 if prev is not None and geometry.yaw else geometry.place(link.funnel, state))
        placed &= _same_placement(again, link.placement)
        state = link.placement.to_world(funnels[link.funnel].x0[-1])
    pairs = zip(chain[:-1], chain[1:])
    composable = all(bool(geometry.composable[a.funnel, b.funnel]) for a, b in pairs)
    clear = tuple(checker.check([PlacedFunnel(link.funnel, link.placement)], trees)[0].clear
                  for link in chain)
    last = chain[-1]
    R = last.placement.to_world_rotation
    W = R @ outlet_shadow(geometry)[last.funnel] @ R.T
    axis = geometry.axis
    goal = bool(state[axis] - math.sqrt(W[axis, axis]) >= forest.goal)
    inlet = bool(geometry.admits(np.asarray(x, dtype=float))[chain[0].funnel])
    return ChainCheck(inlet, composable, bool(placed), clear, goal)
