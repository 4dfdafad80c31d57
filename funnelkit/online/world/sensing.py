"""The sensor: trees enter the planner's map when they intersect the region
ahead of the robot, ``{p : |p - pos| <= range, (p - pos) . forward >= 0}``
(a half-disc of radius ``range`` facing the model's
:meth:`~funnelkit.models.base.Model.sensor_direction`: the plane's heading,
the quadrotor's velocity).  Once seen, a
tree stays known.  The forest's walls are not sensed: they are known from the
start (:class:`funnelkit.online.planning.collision.TreeSet` always carries them).
"""

from __future__ import annotations

import numpy as np

from funnelkit.online.world.forest import Forest
from funnelkit.online.world.geometry import clip_halfplane


def distance_to_convex(points: np.ndarray, position: np.ndarray) -> float:
    """Distance from ``position`` to the convex hull of CCW ``points`` (possibly degenerate)."""
    if len(points) == 1:
        return float(np.linalg.norm(points[0] - position))
    edge = np.roll(points, -1, axis=0) - points
    rel = position - points
    cross = edge[:, 0] * rel[:, 1] - edge[:, 1] * rel[:, 0]
    if len(points) >= 3 and np.all(cross >= 0.0):
        return 0.0
    length2 = np.maximum(np.sum(edge * edge, axis=1), 1e-300)
    s = np.clip(np.sum(rel * edge, axis=1) / length2, 0.0, 1.0)
    return float(np.min(np.linalg.norm(rel - s[:, None] * edge, axis=1)))


def sees_along(vertices, position, forward, sensor_range: float) -> bool:
    """Whether a convex tree meets the half-disc facing unit ``forward`` (exact)."""
    forward = np.asarray(forward, dtype=float)
    ahead = clip_halfplane(vertices, -forward, -float(forward @ position))
    if len(ahead) == 0:
        return False
    return distance_to_convex(ahead, position) <= sensor_range


class Sensor:
    """Accumulates the known trees of a forest as the plane advances."""

    def __init__(self, forest: Forest, sensor_range: float, model):
        """``model`` gives the facing direction (:meth:`Model.sensor_direction`)."""
        self.forest = forest
        self.model = model
        self.range = float(sensor_range)
        self.known = np.zeros(len(forest), dtype=bool)

    def update(self, x: np.ndarray) -> np.ndarray:
        """Sense from state ``x``; return the indices of newly seen trees."""
        if not len(self.forest):
            return np.zeros(0, dtype=int)
        position = np.asarray(x, dtype=float)[list(self.model.position)]
        near = self.forest.grid.within(position, self.range)  # the trees in range, not all
        forward = self.model.sensor_direction(x)
        fresh = [
            i
            for i in near[~self.known[near]]
            if sees_along(self.forest.obstacles[i], position, forward, self.range)
        ]
        self.known[fresh] = True
        return np.array(fresh, dtype=int)

    @property
    def indices(self) -> np.ndarray:
        return np.flatnonzero(self.known)
