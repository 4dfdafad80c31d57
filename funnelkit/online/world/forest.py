"""Forests: convex polygonal trees in a corridor closed by two walls, and a goal line.

Positions are the model's first two states (the plane's ``x, y``, the
quadrotor's ``x, z``).  A flight starts at the origin and progresses along
the model's ``progress_axis`` (the plane: +y, axis 1; the quadrotor: +x,
axis 0); the other axis is *lateral*.  Trees fill the corridor
``lateral in [-width/2, width/2]``, ``progress in [clear_zone, length]`` with a
Poisson number of trees (``density * area``) at uniform positions.

The forest is a closed box.  The corridor's lateral bounds are walls (the
plane's sides, the quadrotor's floor and ceiling): a flight must stay strictly
between them.  Every planner treats each wall as an obstacle, the half-plane
beyond it (:mod:`walls`), known from the start (it is not sensed), and
crossing one ends a flight with the outcome ``left_forest``.  The start edge,
the lower bound on the progress axis, is a wall too: a flight starts on it (at
the origin) and ends ``left_forest`` once it is behind it, and a plan whose
funnels (or nominal path) reach behind it is not safe (:mod:`collision`,
:mod:`clearance`).  The far end is the goal line ``progress = goal_y`` (the
name is the file format's, kept from the plane), which ends the flight.  This
holds for generated forests and forest files alike (:mod:`forestio`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from funnelkit.config.flight import ForestSettings
from funnelkit.core.arrays import ArrayValidationError, checked_array
from funnelkit.core.errors import ConfigError
from funnelkit.core.limits import MAX_TREES
from funnelkit.online.world.geometry import validate_polygons
from funnelkit.online.world.spatial import TreeGrid
from funnelkit.online.world.walls import start_edge_halfplane, wall_distance, wall_halfplanes

#: Largest relative jitter of a vertex angle around the regular polygon's.
ANGLE_JITTER = 0.3


@dataclass(frozen=True)
class Forest:
    """Trees (convex CCW polygons, metres), the goal line ``y = goal_y`` and the
    corridor ``bounds = (xmin, xmax, ymin, ymax)``, whose sides ``x = xmin`` and
    ``x = xmax`` are walls (see the module docstring).

    Derived, read-only arrays for vectorised checks, padded to the largest
    vertex count ``K``: ``normals (T, K, 2)``, ``offsets (T, K)`` (padding rows
    are ``0 . p <= 1``), ``corners (T, K, 2)`` (padding repeats the first
    vertex), ``centers (T, 2)`` and ``radii (T,)`` of bounding discs; and
    ``walls (2, 3)``, the outside of each side wall as ``n . p <= b`` (rows
    ``n_x, n_y, b``; :func:`walls.wall_halfplanes`); ``start_edge (1, 3)``, the
    outside behind the start edge (:func:`walls.start_edge_halfplane`); and ``grid``, a
    :class:`~funnelkit.online.world.spatial.TreeGrid` of the bounding discs, which the
    sensor and the flight's clearance check query so that their cost grows
    with the trees near the plane, not with the forest.
    """

    goal_y: float
    bounds: tuple[float, float, float, float]
    obstacles: tuple[np.ndarray, ...]
    source: str = ""
    #: The position axis of progress (1: +y, the plane; 0: +x, the quadrotor).
    progress_axis: int = 1
    normals: np.ndarray = field(init=False, repr=False, compare=False)
    offsets: np.ndarray = field(init=False, repr=False, compare=False)
    edge_mask: np.ndarray = field(init=False, repr=False, compare=False)
    corners: np.ndarray = field(init=False, repr=False, compare=False)
    centers: np.ndarray = field(init=False, repr=False, compare=False)
    radii: np.ndarray = field(init=False, repr=False, compare=False)
    walls: np.ndarray = field(init=False, repr=False, compare=False)
    start_edge: np.ndarray = field(init=False, repr=False, compare=False)
    grid: TreeGrid = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        set_ = object.__setattr__
        set_(self, "obstacles", validate_polygons(self.obstacles))
        bounds = checked_array("bounds", self.bounds, (4,))
        if not (bounds[0] < bounds[1] and bounds[2] < bounds[3]):
            raise ArrayValidationError("bounds: expected xmin < xmax and ymin < ymax")
        set_(self, "bounds", tuple(float(b) for b in bounds))
        set_(self, "goal_y", float(checked_array("goal_y", self.goal_y, ())))
        if self.progress_axis not in (0, 1):
            raise ArrayValidationError(f"progress_axis: expected 0 or 1, found "
                                       f"{self.progress_axis!r}")
        T = len(self.obstacles)
        K = max((len(v) for v in self.obstacles), default=3)
        normals = np.zeros((T, K, 2))
        offsets = np.ones((T, K))
        mask = np.zeros((T, K), dtype=bool)
        corners = np.zeros((T, K, 2))
        centers = np.zeros((T, 2))
        radii = np.zeros(T)
        groups: dict[int, list[int]] = {}
        for i, v in enumerate(self.obstacles):
            groups.setdefault(len(v), []).append(i)
        for k, index in groups.items():  # the trees of k vertices at once
            index = np.asarray(index)
            V = np.stack([self.obstacles[i] for i in index])  # (n, k, 2)
            edges = np.roll(V, -1, axis=1) - V
            A = np.stack([edges[..., 1], -edges[..., 0]], axis=-1)
            A /= np.linalg.norm(A, axis=-1, keepdims=True)
            normals[index, :k] = A
            offsets[index, :k] = np.sum(A * V, axis=-1)
            mask[index, :k] = True
            corners[index] = V[:, :1]
            corners[index, :k] = V
            middle = 0.5 * (V.min(axis=1) + V.max(axis=1))
            centers[index] = middle
            radii[index] = np.max(np.linalg.norm(V - middle[:, None], axis=-1), axis=1)
        for name, value in (
            ("normals", normals),
            ("offsets", offsets),
            ("edge_mask", mask),
            ("corners", corners),
            ("centers", centers),
            ("radii", radii),
            ("walls", wall_halfplanes(self.bounds, self.lateral_axis)),
            ("start_edge", start_edge_halfplane(self.bounds, self.progress_axis)),
        ):
            value.setflags(write=False)
            set_(self, name, value)
        set_(self, "grid", TreeGrid.build(centers, radii))

    def __len__(self) -> int:
        return len(self.obstacles)

    @property
    def lateral_axis(self) -> int:
        """The position axis across the corridor, whose bounds are the walls."""
        return 1 - self.progress_axis

    @property
    def goal(self) -> float:
        """The goal line's coordinate along the progress axis."""
        return self.goal_y

    def lateral_bounds(self) -> tuple[float, float]:
        """The walls' positions on the lateral axis."""
        return self.bounds[2 * self.lateral_axis], self.bounds[2 * self.lateral_axis + 1]

    def progress_bounds(self) -> tuple[float, float]:
        return self.bounds[2 * self.progress_axis], self.bounds[2 * self.progress_axis + 1]

    def wall_distance(self, points) -> np.ndarray:
        """Signed distance (m) of ``points (..., 2)`` to the nearer wall: ``> 0``
        inside the forest, ``<= 0`` on or beyond a wall."""
        return wall_distance(self.walls, points)


def generate_forest(settings: ForestSettings, seed: int, progress_axis: int = 1) -> Forest:
    """A forest drawn from ``np.random.default_rng(seed)``; same seed, same forest
    (and the same trees, with the axes swapped, along either progress axis)."""
    rng = np.random.default_rng(seed)
    half = 0.5 * settings.corridor_width_m
    y_lo, y_hi = settings.clear_zone_m, settings.length_m
    count = int(rng.poisson(settings.density_per_m2 * 2.0 * half * (y_hi - y_lo)))
    if count > MAX_TREES:  # parse_forest_settings makes this (almost) impossible
        raise ConfigError("forest.density_per_m2", f"seed {seed} draws {count:,} trees; the "
                          f"limit is {MAX_TREES:,}")
    obstacles = []
    for _ in range(count):
        radius = rng.uniform(*settings.tree_radius_m)
        k = int(rng.integers(settings.vertices[0], settings.vertices[1] + 1))
        across = rng.uniform(-half, half)
        along = rng.uniform(y_lo + radius, max(y_hi, y_lo + radius))
        center = np.array([across, along] if progress_axis == 1 else [along, across])
        # Sorted angles on a circle give a convex, counter-clockwise polygon.
        jitter = rng.uniform(-ANGLE_JITTER, ANGLE_JITTER, size=k)
        angles = rng.uniform(0.0, 2.0 * math.pi) + 2.0 * math.pi * (np.arange(k) + jitter) / k
        obstacles.append(center + radius * np.stack([np.cos(angles), np.sin(angles)], axis=1))
    lateral, along = (-half, half), (0.0, settings.length_m)
    return Forest(
        goal_y=settings.length_m if settings.goal_y_m is None else settings.goal_y_m,
        bounds=(*lateral, *along) if progress_axis == 1 else (*along, *lateral),
        obstacles=tuple(obstacles),
        source=f"seed{seed}",
        progress_axis=progress_axis,
    )
