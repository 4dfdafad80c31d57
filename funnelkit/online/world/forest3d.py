"""3-D forests: convex polytopes in a box whose faces are walls, and a goal plane.

Positions are ``x, y, z`` with ``z`` up (``vertical_axis = 2``).  A flight
starts at the origin and progresses along ``progress_axis`` (0: +x, as the
quadrotor flies; 1: +y) to the goal plane ``p[progress_axis] = goal``; the
goal region is the half-space beyond it.  The box ``bounds = (xmin, xmax, ymin,
ymax, zmin, zmax)`` is closed by walls on every side a flight could leave by:
the floor and the ceiling, the two sides, and the start edge (the progress
axis's minimum, behind the start).  The far end, beyond the goal plane, only
frames the forest: a flight has ended before it gets there (a wall there would
block the funnels that carry it across the goal).

An obstacle is the convex hull of its vertices (:class:`funnelkit.core.HPolytope`).
The generated forests (:func:`generate_forest3d`) hold *trunks*, vertical prisms
from floor to ceiling with a convex polygonal cross-section (the 2-D forest's
trees, extruded), and *branches*: boxes at a yaw that span part of the height,
standing on the floor, hanging from the ceiling, or floating as a beam, so that
some gaps are passed only by climbing or descending.  Density is obstacles per
m^2 of floor.  For range queries, the shadows of the obstacles' bounding spheres
on the ``x-y`` plane (discs of the same radius) go into a
:class:`~funnelkit.online.world.spatial.TreeGrid`: a sphere within ``r`` of a
point in 3-D has its shadow within ``r`` of the point's shadow, so the grid's
answer holds every such obstacle, and :meth:`Forest3D.within` then filters
exactly by the bounding spheres.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from funnelkit.config.flight import Forest3DSettings
from funnelkit.core.arrays import ArrayValidationError, checked_array
from funnelkit.core.errors import ConfigError
from funnelkit.core.limits import MAX_TREES
from funnelkit.core.polytope import GeometryError, HPolytope
from funnelkit.core.rigid import horizontal_axes
from funnelkit.online.world.spatial import TreeGrid
from funnelkit.online.world.walls import bound_halfspaces

#: z is up.
VERTICAL_AXIS = 2
#: The axes of the floor, which the obstacles' grid indexes (the position axes but the vertical).
HORIZONTAL_AXES = horizontal_axes(3, VERTICAL_AXIS)
#: Largest relative jitter of a trunk vertex's angle around the regular polygon's.
ANGLE_JITTER = 0.3


class ObstacleError(GeometryError):
    """An obstacle's vertices do not make a solid convex polytope; ``index`` is its place."""

    def __init__(self, reason: str, index: int):
        self.reason = reason
        self.index = index
        super().__init__(f"obstacles[{index}]: {reason}")


@dataclass(frozen=True)
class Forest3D:
    """Obstacles (:class:`HPolytope`, or vertex lists: their convex hulls), the goal
    plane ``p[progress_axis] = goal`` and the box ``bounds`` (see the module
    docstring).  Derived, read-only: bounding spheres ``centers (T, 3)``,
    ``radii (T,)``, boxes ``box_lo``, ``box_hi (T, 3)``, ``walls (W, 4)`` rows
    ``(n, b)`` of ``{p : n . p <= b}`` (the outside of each wall), and ``grid``."""

    goal: float
    bounds: tuple[float, float, float, float, float, float]
    obstacles: tuple[HPolytope, ...]
    source: str = ""
    progress_axis: int = 0
    centers: np.ndarray = field(init=False, repr=False, compare=False)
    radii: np.ndarray = field(init=False, repr=False, compare=False)
    box_lo: np.ndarray = field(init=False, repr=False, compare=False)
    box_hi: np.ndarray = field(init=False, repr=False, compare=False)
    walls: np.ndarray = field(init=False, repr=False, compare=False)
    grid: TreeGrid = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        set_ = object.__setattr__
        bounds = checked_array("bounds", self.bounds, (6,))
        if not np.all(bounds[0::2] < bounds[1::2]):
            raise ArrayValidationError("bounds: expected xmin < xmax, ymin < ymax and "
                                       "zmin < zmax")
        set_(self, "bounds", tuple(float(b) for b in bounds))
        set_(self, "goal", float(checked_array("goal", self.goal, ())))
        if self.progress_axis not in (0, 1):
            raise ArrayValidationError(f"progress_axis: expected 0 (x) or 1 (y), found "
                                       f"{self.progress_axis!r}")
        polys = []
        for i, item in enumerate(self.obstacles):
            try:
                poly = item if isinstance(item, HPolytope) else HPolytope.from_vertices(item)
            except GeometryError as exc:
                raise ObstacleError(str(exc), i) from None
            if poly.ambient_dimension() != 3 or not poly.is_bounded():
                raise ObstacleError("expected a bounded polytope in 3-D", i)
            polys.append(poly)
        set_(self, "obstacles", tuple(polys))
        T = len(polys)
        centers = np.array([p.center for p in polys]).reshape(T, 3)
        radii = np.array([p.radius for p in polys], dtype=float)
        box_lo = np.array([p.vertices.min(axis=0) for p in polys]).reshape(T, 3)
        box_hi = np.array([p.vertices.max(axis=0) for p in polys]).reshape(T, 3)
        for name, value in (("centers", centers), ("radii", radii), ("box_lo", box_lo),
                            ("box_hi", box_hi), ("walls", self._walls())):
            value.setflags(write=False)
            set_(self, name, value)
        set_(self, "grid", TreeGrid.build(centers[:, list(HORIZONTAL_AXES)].copy(), radii.copy()))

    def _walls(self) -> np.ndarray:
        lateral = self.lateral_axis
        return bound_halfspaces(self.bounds, [(self.progress_axis, 0), (lateral, 0),
                                              (lateral, 1), (VERTICAL_AXIS, 0),
                                              (VERTICAL_AXIS, 1)])

    def __len__(self) -> int:
        return len(self.obstacles)

    @property
    def dimension(self) -> int:
        return 3

    @property
    def vertical_axis(self) -> int:
        return VERTICAL_AXIS

    @property
    def lateral_axis(self) -> int:
        """The horizontal axis across the flight."""
        return 1 - self.progress_axis

    def wall_distance(self, points) -> np.ndarray:
        """Signed distance (m) of ``points (..., 3)`` to the nearest wall: ``> 0``
        inside, ``<= 0`` on or beyond one."""
        points = np.asarray(points, dtype=float)
        d = self.dimension
        return np.min(points @ self.walls[:, :d].T - self.walls[:, d], axis=-1)

    def within(self, position, radius: float) -> np.ndarray:
        """Sorted indices of the obstacles whose bounding sphere comes within
        ``radius`` of ``position (3,)``: ``|c - p| - r <= radius``."""
        position = np.asarray(position, dtype=float)
        index = self.grid.within(position[list(HORIZONTAL_AXES)], radius)
        if not len(index):
            return index
        gap = np.linalg.norm(self.centers[index] - position, axis=1) - self.radii[index]
        return index[gap <= radius]


def _prism(polygon: np.ndarray, z_lo: float, z_hi: float) -> np.ndarray:
    """The vertices of a vertical prism over a horizontal polygon ``(k, 2)``."""
    k = len(polygon)
    return np.vstack([np.column_stack([polygon, np.full(k, z_lo)]),
                      np.column_stack([polygon, np.full(k, z_hi)])])


def generate_forest3d(settings: Forest3DSettings, seed: int) -> Forest3D:
    """A 3-D forest drawn from ``np.random.default_rng(seed)``: same seed, same forest."""
    rng = np.random.default_rng(seed)
    half = 0.5 * settings.width_m
    x_lo, x_hi = settings.clear_zone_m, settings.length_m
    floor = -settings.start_height_m
    ceiling = settings.height_m - settings.start_height_m
    count = int(rng.poisson(settings.density_per_m2 * 2.0 * half * (x_hi - x_lo)))
    if count > MAX_TREES:
        raise ConfigError("forest.density_per_m2", f"seed {seed} draws {count:,} obstacles; the "
                          f"limit is {MAX_TREES:,}")
    obstacles = []
    for _ in range(count):
        centre = np.array([rng.uniform(x_lo, x_hi), rng.uniform(-half, half)])
        if rng.uniform() < settings.trunk_fraction:
            radius = rng.uniform(*settings.trunk_radius_m)
            k = int(rng.integers(settings.vertices[0], settings.vertices[1] + 1))
            jitter = rng.uniform(-ANGLE_JITTER, ANGLE_JITTER, size=k)
            angles = rng.uniform(0, 2 * math.pi) + 2 * math.pi * (np.arange(k) + jitter) / k
            polygon = centre + radius * np.stack([np.cos(angles), np.sin(angles)], axis=1)
            obstacles.append(_prism(polygon, floor, ceiling))
            continue
        length = rng.uniform(*settings.branch_length_m)
        width = rng.uniform(*settings.branch_thickness_m)
        thick = rng.uniform(*settings.branch_thickness_m)
        yaw = rng.uniform(0, math.pi)
        c, s = math.cos(yaw), math.sin(yaw)
        corners = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]]) * [0.5 * length, 0.5 * width]
        polygon = centre + corners @ np.array([[c, s], [-s, c]])
        kind = rng.integers(3)  # standing on the floor, hanging from the ceiling, a beam
        level = rng.uniform(0.2, 0.8) * settings.height_m + floor
        if kind == 0:
            z_lo, z_hi = floor, level
        elif kind == 1:
            z_lo, z_hi = level, ceiling
        else:
            z_lo, z_hi = max(floor, level - 0.5 * thick), min(ceiling, level + 0.5 * thick)
        obstacles.append(_prism(polygon, z_lo, z_hi))
    return Forest3D(
        goal=settings.length_m if settings.goal_m is None else settings.goal_m,
        bounds=(-settings.start_margin_m, settings.length_m, -half, half, floor, ceiling),
        obstacles=tuple(obstacles),
        source=f"seed{seed}",
        progress_axis=0,
    )


def generate_any_forest(settings, seed: int, progress_axis: int):
    """The seeded forest of ``settings``: a 3-D one for :class:`Forest3DSettings`
    (which progresses along +x), else the 2-D corridor along ``progress_axis``."""
    if isinstance(settings, Forest3DSettings):
        return generate_forest3d(settings, seed)
    from funnelkit.online.world.forest import generate_forest

    return generate_forest(settings, seed, progress_axis)
