"""The 3-D sensor: range and field of view.

The true sensed region at position ``a`` facing unit ``f`` is
``B ∩ C``: the ball ``B = {p : |p - a| <= range}`` and the cone
``C = {p : (p - a) . f >= |p - a| cos(alpha)}`` of half-angle ``alpha``
(``0 < alpha <= 90`` degrees; 90 is the half-ball, the 2-D sensor's half-disc
one dimension up).

*What is claimed, exactly.*  An obstacle is reported once it meets
``B ∩ Pi``, where ``Pi`` is the pyramid of ``PYRAMID_FACES`` faces through
``a`` circumscribing ``C`` (``Pi = C``'s half-space for 90 degrees).  So

- no obstacle that meets the true region ``B ∩ C`` is ever missed (``C`` lies
  in ``Pi``);
- an obstacle that is reported meets ``B ∩ Pi``, and ``Pi`` lies in the cone of
  half-angle ``atan(tan(alpha) / cos(pi / k))`` (:func:`pyramid_half_angle`:
  30 degrees becomes 30.6 with 16 faces): an obstacle may be seen up to that
  much off axis, never further, and never beyond ``range``;
- near-tangent cases are decided by a certified lower bound on the obstacle's
  distance from ``a`` inside ``Pi`` (:func:`funnelkit.core.ellipsoid.touch_value`),
  so an obstacle within the QP's tolerance of ``B ∩ Pi`` may be reported too.

Decisions before the QP are exact: the bounding sphere beyond range or
outside the pyramid's wide cone, or every vertex beyond one of the pyramid's
faces (not seen); a vertex in ``B ∩ C``, or ``a``
inside the obstacle (seen).  Once seen, an obstacle stays known.  The walls
are not sensed: they are known.
"""

from __future__ import annotations

import math

import numpy as np

from funnelkit.core.ellipsoid import touch_value
from funnelkit.core.osqp_adapter import OsqpSweptSolver
from funnelkit.core.polytope import HPolytope

#: Faces of the pyramid that stands for the cone (module docstring).
PYRAMID_FACES = 16


def pyramid_half_angle(half_angle: float, faces: int = PYRAMID_FACES) -> float:
    """The half-angle of the cone that contains the circumscribed pyramid."""
    if half_angle >= 0.5 * math.pi:
        return 0.5 * math.pi
    return math.atan(math.tan(half_angle) / math.cos(math.pi / faces))


def _basis(forward: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit vectors completing ``forward`` to an orthonormal basis."""
    helper = np.eye(3)[int(np.argmin(np.abs(forward)))]
    u = np.cross(forward, helper)
    u /= np.linalg.norm(u)
    return u, np.cross(forward, u)


def pyramid_normals(forward, half_angle: float, faces: int = PYRAMID_FACES) -> np.ndarray:
    """Inward unit normals ``m_j (k, 3)``: ``Pi = {p : m_j . (p - a) >= 0}``.  Face
    ``j`` touches the cone along ``cos(alpha) f + sin(alpha) u_j``; its normal is
    ``sin(alpha) f - cos(alpha) u_j``."""
    f = np.asarray(forward, dtype=float)
    f = f / np.linalg.norm(f)
    if half_angle >= 0.5 * math.pi:
        return f[None, :]
    u, v = _basis(f)
    theta = 2.0 * math.pi * np.arange(faces) / faces
    ring = np.cos(theta)[:, None] * u + np.sin(theta)[:, None] * v
    # The pyramid whose faces touch the cone along these generators contains it.
    return math.sin(half_angle) * f - math.cos(half_angle) * ring


def in_cone(points, apex, forward, half_angle: float) -> np.ndarray:
    rel = np.asarray(points, dtype=float) - apex
    f = np.asarray(forward, dtype=float) / np.linalg.norm(forward)
    return rel @ f >= np.linalg.norm(rel, axis=-1) * math.cos(half_angle)


def sees(obstacle: HPolytope, apex, forward, sensor_range: float, half_angle: float,
         solver=None, faces: int = PYRAMID_FACES, normals=None) -> bool:
    """Whether the sensor at ``apex`` facing ``forward`` reports ``obstacle``
    (the module docstring says exactly what that means); ``normals``: the
    pyramid's (:func:`pyramid_normals`), when the caller has them."""
    apex = np.asarray(apex, dtype=float)
    if np.linalg.norm(obstacle.center - apex) - obstacle.radius > sensor_range:
        return False
    rel = obstacle.center - apex
    distance = float(np.linalg.norm(rel))
    f = np.asarray(forward, dtype=float) / np.linalg.norm(forward)
    if distance > obstacle.radius:  # the bounding sphere outside the pyramid's wide cone
        off_axis = math.acos(max(-1.0, min(1.0, float(rel @ f) / distance)))
        if off_axis - math.asin(obstacle.radius / distance) > pyramid_half_angle(half_angle,
                                                                                 faces):
            return False
    v = obstacle.vertices
    near = np.linalg.norm(v - apex, axis=1) <= sensor_range
    if np.any(near & in_cone(v, apex, forward, half_angle)) or obstacle.point_in_set(apex):
        return True
    m = pyramid_normals(forward, half_angle, faces) if normals is None else normals
    if np.any(np.all((v - apex) @ m.T < 0.0, axis=0)):  # a face separates the hull
        return False
    region = HPolytope(np.vstack([obstacle.A, -m]), np.concatenate([obstacle.b, -m @ apex]))
    W = sensor_range**2 * np.eye(3)
    result = touch_value(W, apex, np.zeros(3), region, solver, s_bounds=(0.0, 0.0))
    return result.lower <= 1.0


class Sensor3D:
    """Accumulates the known obstacles of a :class:`Forest3D` as the robot flies."""

    def __init__(self, forest, sensor_range: float, half_angle: float, model,
                 solver: OsqpSweptSolver | None = None):
        """``half_angle`` (rad, in ``(0, pi/2]``); ``model`` gives the positions
        (``model.position``) and the facing direction (``model.sensor_direction``,
        a 3-vector)."""
        if not 0.0 < half_angle <= 0.5 * math.pi:
            raise ValueError(f"half_angle: expected (0, pi/2], found {half_angle!r}")
        self.forest = forest
        self.model = model
        self.range = float(sensor_range)
        self.half_angle = float(half_angle)
        self.solver = solver or OsqpSweptSolver()
        self.known = np.zeros(len(forest), dtype=bool)

    def update(self, x: np.ndarray) -> np.ndarray:
        """Sense from state ``x``; return the indices of newly seen obstacles."""
        if not len(self.forest):
            return np.zeros(0, dtype=int)
        position = np.asarray(x, dtype=float)[list(self.model.position)]
        forward = np.asarray(self.model.sensor_direction(x), dtype=float)
        near = self.forest.within(position, self.range)
        normals = pyramid_normals(forward, self.half_angle)
        fresh = [i for i in near[~self.known[near]]
                 if sees(self.forest.obstacles[i], position, forward, self.range,
                         self.half_angle, self.solver, normals=normals)]
        self.known[fresh] = True
        return np.array(fresh, dtype=int)

    @property
    def indices(self) -> np.ndarray:
        return np.flatnonzero(self.known)
