"""The collision check of placed funnels in any dimension, for the planners and
the flight: the swept-shadow check (:mod:`swept_shadow`) behind the interface
the 2-D :class:`~funnelkit.online.planning.collision.CollisionChecker` offers
(``check``, ``check_batch``, ``prepare``, ``stats``), so the planner and the
flight use either without knowing the dimension (STYLE 15).

:class:`SweptLibrary` plays :class:`~funnelkit.online.planning.sections.LibrarySections`
for it: rows ``0..F-1`` are the funnels placed exactly; row ``F + i F + j`` is
funnel ``j`` as a look-ahead after ``i``: its shadows inflated by the largest
position error its start may have wherever in ``i``'s outlet the robot arrives
(``shift_ij``, the largest semi-axis of the start errors' ellipsoid,
:meth:`FunnelGeometry.position_start_error`).  A placement may turn the funnel
about the vertical axis (``shift-xyz-yaw``): the obstacles are then moved into
the funnel's own frame by the inverse motion (:mod:`swept_shadow`), which is
exact.  A successor's turn is fixed by its predecessor's nominal end yaw, so
wherever in the outlet the robot arrives only the successor's translation
changes: a start moved by at most ``e`` moves every point of the funnel by at
most ``e``, and the body ball grown by ``e`` covers it, whatever the turn.  A
further pose error ``shift`` (:class:`PlacedFunnel`) grows the ball the same
way; a turn error (``spin``) is refused.

:class:`ObstacleSet` plays :class:`~funnelkit.online.planning.collision.TreeSet`:
the known obstacles (convex polytopes) and the workspace's walls (the floor,
ceiling, sides and start edge of a 3-D forest), always known.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from funnelkit.online.planning.collision import CheckResult, PlacedBatch
from funnelkit.online.planning.placement import motion_of
from funnelkit.online.planning.swept_batch import BatchSweptChecker, ObstacleArrays
from funnelkit.online.planning.swept_shadow import SweptShadowChecker, SweptShadows, SweptStats


@dataclass(frozen=True)
class ObstacleSet:
    """Known obstacles: ``index`` into the forest, the polytopes, their bounding
    spheres, their boxes and padded faces (``arrays``, :class:`ObstacleArrays`);
    the forest's ``walls (W, d + 1)`` rows ``(n, b)`` of the outside."""

    index: np.ndarray
    obstacles: tuple
    centers: np.ndarray
    radii: np.ndarray
    walls: np.ndarray
    arrays: ObstacleArrays | None = None

    def __post_init__(self):
        if self.arrays is None:
            object.__setattr__(self, "arrays",
                               ObstacleArrays.of(self.obstacles, self.centers.shape[1]))

    @classmethod
    def of(cls, forest, indices=None) -> ObstacleSet:
        idx = np.arange(len(forest)) if indices is None else np.sort(np.asarray(indices, int))
        d = forest.dimension
        return cls(idx, tuple(forest.obstacles[i] for i in idx),
                   np.asarray(forest.centers, float)[idx].reshape(-1, d),
                   np.asarray(forest.radii, float)[idx], np.asarray(forest.walls, float),
                   _forest_arrays(forest).take(idx))

    def near(self, position, radius: float, eps: float = 0.0) -> ObstacleSet:
        """The obstacles whose bounding spheres come within ``radius`` of ``position``.
        ``eps`` is the 2-D tree set's growth: the swept check grows the funnel's
        shadows instead (:class:`SweptLibrary`), never an obstacle, so it is 0 here."""
        gap = np.linalg.norm(self.centers - np.asarray(position, float), axis=1) - self.radii
        keep = np.flatnonzero(gap <= radius)
        if len(keep) == len(self.index):
            return self
        return ObstacleSet(self.index[keep], tuple(self.obstacles[k] for k in keep),
                           self.centers[keep], self.radii[keep], self.walls,
                           self.arrays.take(keep))

    def __len__(self) -> int:
        return len(self.index)


#: The last forests' obstacle arrays (a flight asks for the same forest's at every
#: replan; an evaluation flies one forest after another).
_FOREST_ARRAYS: list = []


def _forest_arrays(forest) -> ObstacleArrays:
    for known, arrays in _FOREST_ARRAYS:
        if known is forest:
            return arrays
    arrays = ObstacleArrays.of(forest.obstacles, forest.dimension)
    _FOREST_ARRAYS.insert(0, (forest, arrays))
    del _FOREST_ARRAYS[4:]
    return arrays


class SweptLibrary:
    """The check rows of a library for the swept-shadow check (module docstring).
    ``start``, ``end (F, n)``: the funnels' nominal first and last states;
    ``reach (F, 1)`` (``valid`` all true): how far any point of a row's shadow
    lies from its start (m); ``outlet_shift (F,)``: the largest position error of
    a successor's start; ``outlet_turn``: zeros (no turning placement)."""

    #: The look-ahead grows the shadows, not the obstacles (unlike :class:`LibrarySections`).
    grows_trees = False

    def __init__(self, library, position, body_radius: float, start_error,
                 sense: float = -1.0):
        funnels = library.funnels
        self.sense = float(sense)  # the turn's sense (:class:`placement.Placement`)
        F = self.count = len(funnels)
        self.position = tuple(position)
        self.body_radius = float(body_radius)
        self.start = np.array([f.x0[0] for f in funnels])
        self.end = np.array([f.x0[-1] for f in funnels])
        self._funnels = funnels
        self._shadows = {}
        # The largest start error of j after i, per pair (m).
        self.grow = np.array([[float(np.sqrt(max(np.linalg.eigvalsh(start_error(i, j))[-1], 0.0)))
                               for j in range(F)] for i in range(F)])
        self.outlet_shift = self.grow.max(axis=1)
        self.outlet_turn = np.zeros(F)
        reach = []
        for k, f in enumerate(funnels):
            s = self.shadows(k)
            extent = np.maximum(np.abs(s.lo - self.start[k, list(self.position)]),
                                np.abs(s.hi - self.start[k, list(self.position)]))
            reach.append(float(np.linalg.norm(extent.max(axis=0))) + self.outlet_shift.max())
        self.reach = np.array(reach)[:, None]
        self.valid = np.ones((F, 1), dtype=bool)

    def look_ahead(self, parent, child):
        """The check row of funnel ``child`` placed after funnel ``parent``."""
        return self.count + np.asarray(parent) * self.count + np.asarray(child)

    def row_funnel(self, row: int) -> tuple[int, float]:
        """``(funnel, growth in m)`` of check row ``row``."""
        if row < self.count:
            return row, 0.0
        i, j = divmod(row - self.count, self.count)
        return j, float(self.grow[i, j])

    def row_key(self, row: int, shift: float = 0.0) -> tuple[int, float]:
        """``(funnel, growth)`` of check row ``row`` with a further pose error
        ``shift`` (m): the key of its :meth:`shadows`."""
        funnel, grow = self.row_funnel(row)
        return int(funnel), round(float(grow + shift), 9)

    def shadows(self, funnel: int, grow: float = 0.0) -> SweptShadows:
        """Funnel ``funnel``'s swept shadows, the body ball grown by ``grow`` (m)."""
        key = (int(funnel), round(float(grow), 9))
        if key not in self._shadows:
            self._shadows[key] = SweptShadows.from_funnel(
                self._funnels[funnel], self.position, self.body_radius + key[1])
        return self._shadows[key]


#: Turned shadows kept per checker (a first funnel turns to every state's yaw).
TURNED_CACHE_SIZE = 2048


class SweptCollisionChecker:
    """Placed funnels against an :class:`ObstacleSet` (see the module docstring)."""

    def __init__(self, sections: SweptLibrary, vertical_axis: int | None = None):
        self.sections = sections
        self.vertical_axis = vertical_axis
        self._swept = SweptShadowChecker()
        self._batch = BatchSweptChecker(self._swept.solver, self._swept.stats)
        self._turned: dict = {}  # (funnel, growth, turn) -> turned SweptShadows
        self.start_overhang = 0.0

    @property
    def stats(self) -> SweptStats:
        return self._swept.stats

    def prepare(self, sizes=(), margin_cap: float | None = None) -> None:
        """Nothing to set up ahead: OSQP is set up per problem size on first use."""

    def check(self, placed, trees: ObstacleSet, margin_cap: float | None = None):
        placed = list(placed)
        d = len(self.sections.position)
        batch = PlacedBatch(
            row=np.array([p.row for p in placed], dtype=int),
            turn=np.array([p.placement.turn for p in placed], dtype=float),
            start=np.array([p.placement.start for p in placed], dtype=float).reshape(-1, d),
            position=np.array([p.placement.position for p in placed], dtype=float).reshape(-1, d),
            first_interval=np.array([p.first_interval for p in placed], dtype=int),
            shift=np.array([p.shift for p in placed], dtype=float),
            spin=np.array([p.turn for p in placed], dtype=float),
        )
        clear, margin, tree, section, wall = self.check_batch(batch, trees, margin_cap)
        return [CheckResult(bool(c), float(m), int(t), int(k), int(w))
                for c, m, t, k, w in zip(clear, margin, tree, section, wall)]

    def check_batch(self, batch: PlacedBatch, trees: ObstacleSet,
                    margin_cap: float | None = None):
        """Arrays ``clear``, ``margin``, and the worst pair's forest obstacle index,
        section and wall (``-1`` when none), as :meth:`CollisionChecker.check_batch`."""
        if np.any(batch.spin != 0.0):
            raise ValueError("the swept-shadow check takes no turn error (spin)")
        if np.any(batch.turn != 0.0):
            keys, shadows, translation = self._turned_rows(batch)
        else:
            keys = [self.sections.row_key(int(r), float(sh))
                    for r, sh in zip(batch.row, batch.shift)]
            shadows = [self.sections.shadows(*key) for key in keys]
            translation = batch.position - batch.start
        verdicts = self._batch.check(shadows, translation, batch.first_interval,
                                     trees.obstacles, trees.arrays, trees.walls, margin_cap,
                                     keys, trees.index)
        clear, margin = verdicts.clear, verdicts.margin
        tree = np.where(verdicts.obstacle >= 0, trees.index[np.maximum(verdicts.obstacle, 0)]
                        if len(trees.index) else -1, -1)
        section, wall = verdicts.section, verdicts.wall
        if margin_cap is None:
            margin = np.where(clear, np.inf, 0.0)
        return clear, margin, tree, section, wall

    def _turned_rows(self, batch: PlacedBatch):
        """Keys, shadows and translations of placements that turn about the vertical
        axis: each funnel's shadows turned into the world's orientation (cached per
        funnel, growth and turn), so that the batch only translates them."""
        vertical = self.vertical_axis if batch.start.shape[1] == 3 else None
        keys, shadows = [], []
        translation = np.empty_like(batch.position, dtype=float)
        for q in range(len(batch.row)):
            funnel, grow = self.sections.row_key(int(batch.row[q]), float(batch.shift[q]))
            motion = motion_of(float(batch.turn[q]), batch.start[q], batch.position[q],
                               self.sections.sense, vertical)
            key = (funnel, grow, round(float(batch.turn[q]), 12))
            if key not in self._turned:
                if len(self._turned) >= TURNED_CACHE_SIZE:  # first in, first out
                    del self._turned[next(iter(self._turned))]
                self._turned[key] = self.sections.shadows(funnel, grow).turned(motion.rotation)
            keys.append(key)
            shadows.append(self._turned[key])
            translation[q] = motion.translation
        return keys, shadows, translation
