"""The workspace a flight happens in, built once from what the model declares and
the forest's bounds: the position coordinates, the vertical axis (if any), the
walls, the goal region and the allowed placements (STYLE 14-15).

- *Position coordinates*: the model's ``position`` (state indices); their number
  is the workspace's dimension, and the forest must have the same (a 3-D forest
  given to a 2-D model, or the reverse, is refused with one line).
- *Vertical axis*: the model's ``vertical_axis`` (an index into the positions),
  None in 2-D.  A 3-D forest's ``z`` is up, so a 3-D model must declare 2.
- *Walls*: the forest's own (:attr:`Forest.walls` in 2-D, exactly as today;
  :attr:`Forest3D.walls` in 3-D: floor, ceiling, sides and the start edge), as
  rows ``(n, b)`` of the outside ``{p : n . p <= b}`` and as half-space
  :class:`~funnelkit.core.HPolytope` objects.
- *Goal region*: the half-space ``p[progress_axis] >= goal``.
- *Body*: a ball of radius ``body_radius`` (m) about the position, the model's
  ``body_radius`` if it declares one (the 3-D quadrotor's 0.25 m), else 0: the
  2-D models are points, as today.
- *Placements*: the model's; one that turns (:data:`TURNING_PLACEMENTS`) makes a
  :class:`~funnelkit.core.RigidMotion` with a yaw (about the vertical axis in
  3-D, in the plane in 2-D), the others translate only.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from funnelkit.core.errors import LibraryFormatError
from funnelkit.core.polytope import HPolytope
from funnelkit.core.rigid import RigidMotion

#: Placements that turn a funnel about the vertical axis (the plane's heading; a
#: 3-D model's yaw).  Every other placement translates only.
TURNING_PLACEMENTS = frozenset({"shift-xy-heading", "shift-xyz-yaw"})
AXIS_NAMES = "xyz"


def forest_dimension(forest) -> int:
    return int(getattr(forest, "dimension", 2))


def check_forest_for_model(forest, model) -> None:
    """Refuse (one-line LibraryFormatError naming the forest) a forest the model
    cannot fly in: another dimension, another progress axis, another vertical axis."""
    where = forest.source or "<forest>"
    dimension, flies = forest_dimension(forest), len(model.position)
    if dimension != flies:
        raise LibraryFormatError(where, f"a {dimension}-D forest; the {model.name} model flies "
                                        f"in {flies}-D: give it a {flies}-D forest")
    if forest.progress_axis != model.progress_axis:
        raise LibraryFormatError(where, f"a forest progressing along "
                                        f"{AXIS_NAMES[forest.progress_axis]}, but the "
                                        f"{model.name} model flies along "
                                        f"{AXIS_NAMES[model.progress_axis]}")
    vertical = getattr(forest, "vertical_axis", None)
    declared = getattr(model, "vertical_axis", None)
    if dimension == 3 and declared != vertical:
        raise LibraryFormatError(where, f"a 3-D forest with {AXIS_NAMES[vertical]} up; the "
                                        f"{model.name} model declares vertical axis "
                                        f"{declared!r}")


@dataclass(frozen=True)
class Workspace:
    """See the module docstring.  ``walls (W, d + 1)``; ``bounds`` ``(min_0, max_0, ...)``."""

    position: tuple[int, ...]
    vertical_axis: int | None
    progress_axis: int
    bounds: tuple[float, ...]
    walls: np.ndarray
    goal: float
    placements: tuple[str, ...]
    heading_index: int | None = None
    body_radius: float = 0.0

    @classmethod
    def of(cls, model, forest) -> Workspace:
        """The workspace of ``model`` flying in ``forest`` (refused as
        :func:`check_forest_for_model` says)."""
        check_forest_for_model(forest, model)
        walls = np.array(forest.walls, dtype=float, copy=True)
        walls.setflags(write=False)
        goal = forest.goal if forest_dimension(forest) == 3 else forest.goal_y
        return cls(
            position=tuple(int(i) for i in model.position),
            vertical_axis=getattr(model, "vertical_axis", None),
            progress_axis=int(forest.progress_axis),
            bounds=tuple(forest.bounds),
            walls=walls,
            goal=float(goal),
            placements=tuple(model.placements),
            heading_index=model.heading_index,
            body_radius=float(getattr(model, "body_radius", 0.0)),
        )

    @property
    def dimension(self) -> int:
        return len(self.position)

    def ambient_dimension(self) -> int:
        return self.dimension

    def positions(self, x) -> np.ndarray:
        """The position coordinates of states ``x (..., n)``."""
        return np.asarray(x, dtype=float)[..., list(self.position)]

    def wall_polytopes(self) -> tuple[HPolytope, ...]:
        d = self.dimension
        return tuple(HPolytope.halfspace(row[:d], row[d]) for row in self.walls)

    def wall_distance(self, points) -> np.ndarray:
        """Signed distance (m) of positions ``(..., d)`` to the nearest wall (``> 0``
        inside, ``inf`` without walls)."""
        points = np.asarray(points, dtype=float)
        if not len(self.walls):
            return np.full(points.shape[:-1], np.inf)
        d = self.dimension
        return np.min(points @ self.walls[:, :d].T - self.walls[:, d], axis=-1)

    def goal_region(self) -> HPolytope:
        """``{p : p[progress_axis] >= goal}`` as a half-space."""
        normal = np.zeros(self.dimension)
        normal[self.progress_axis] = -1.0
        return HPolytope.halfspace(normal, -self.goal)

    def reached_goal(self, points) -> np.ndarray:
        return np.asarray(points, dtype=float)[..., self.progress_axis] >= self.goal

    def turns(self, mode: str) -> bool:
        """Whether placement ``mode`` (one the model allows) turns a funnel."""
        if mode not in self.placements:
            raise ValueError(f"placement {mode!r} is not allowed here (only "
                             f"{', '.join(self.placements)})")
        return mode in TURNING_PLACEMENTS and self.heading_index is not None

    def motion(self, own_start, world_position, yaw: float, mode: str) -> RigidMotion:
        """The own-to-world motion that puts the own-frame position ``own_start`` at
        ``world_position``, turned by ``yaw`` (rad, counter-clockwise seen from
        above; 0 unless ``mode`` turns)."""
        if not self.turns(mode) and yaw != 0.0:
            raise ValueError(f"placement {mode!r} does not turn (yaw {yaw!r})")
        vertical = self.vertical_axis if self.dimension == 3 else None
        turn = RigidMotion(np.zeros(self.dimension), float(yaw), vertical)
        start = np.asarray(own_start, dtype=float)
        return RigidMotion(np.asarray(world_position, dtype=float) - turn.apply(start),
                           float(yaw), vertical)
