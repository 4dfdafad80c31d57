"""Placing a funnel in the world by a rigid motion of its cyclic coordinates.

The position is the leading states, as many as the workspace has dimensions
(``len(start)``: two for the plane, three for the 3-D quadrotor).  A turn acts
on the first two position coordinates: the plane, or the horizontal ones of a
3-D workspace whose vertical axis is the third (z up).  A model with a heading coordinate
(:attr:`Model.heading_index`, the plane's psi) may be placed with a turn;
otherwise placements only translate, ``turn = 0``.  The 3-D quadrotor's
``shift-xyz-yaw`` turns about z, counter-clockwise (``sense = +1``), and turns
its horizontal velocity with the position (``vectors``).

The plane's velocity direction is ``(-cos psi, sin psi)``: adding ``D`` to the
heading turns it *clockwise* by ``D``.  So the motion that maps solutions of
the dynamics to solutions (wind rotated along, which a wind disc allows) is

    p_world = R(-D) (p_own - p_start) + P,   psi_world = psi_own + D,   psidot unchanged,

with ``R(a)`` the counter-clockwise rotation by ``a``, ``(P, Psi)`` the pose the
funnel is placed at and ``D = Psi - psi_start`` (``D = 0`` for placement
``shift-xy``: translation only).  The motion is affine, so a placed funnel is
``{x : V_own(to_own(x), t) <= rho(t)}``: we never build world-frame ``S``;
states and trees are moved into the funnel's own frame instead.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from funnelkit.core.arrays import wrap_angle
from funnelkit.core.choices import PLACEMENTS
from funnelkit.online.world.geometry import rotation


@dataclass(frozen=True)
class Placement:
    """The rigid motion own frame -> world: turn ``turn`` (rad), ``start`` (own
    start position, m) -> ``position`` (world, m); ``heading`` is the state
    coordinate the turn adds to (None: the model has none, and ``turn`` is 0)."""

    turn: float
    start: tuple[float, ...]
    position: tuple[float, ...]
    heading: int | None
    #: The sense of the turn (:attr:`Model.heading_sense`): the position turns by
    #: ``sense * turn`` counter-clockwise (the plane's ``-1``: ``R(-D)`` above).
    sense: float = -1.0
    #: Pairs of state coordinates besides the position that turn with it (the
    #: quadrotor's horizontal velocity, :attr:`Model.position_vectors`).
    vectors: tuple[tuple[int, int], ...] = ()

    @property
    def dimension(self) -> int:
        return len(self.start)

    def _rotation(self, angle: float) -> np.ndarray:
        """``rotation(angle)`` on the first two position coordinates, identity else."""
        R = np.eye(self.dimension)
        R[:2, :2] = rotation(angle)
        return R

    @property
    def to_world_rotation(self) -> np.ndarray:
        return self._rotation(self.sense * self.turn)

    def motion(self, vertical_axis: int | None = None):
        """This placement as a :class:`~funnelkit.core.RigidMotion` (own -> world)."""
        return motion_of(self.turn, self.start, self.position, self.sense, vertical_axis)

    def state_matrix(self, n: int) -> np.ndarray:
        """``P (n, n)``: the linear part of :meth:`to_world` on states (a funnel's
        ``S`` placed in the world is ``P S P'``)."""
        P = np.eye(n)
        R = rotation(self.sense * self.turn)
        for pair in ((0, 1), *(self.vectors if self.turn != 0.0 else ())):
            P[np.ix_(pair, pair)] = R
        return P

    def _turn_vectors(self, x: np.ndarray, out: np.ndarray, angle: float) -> None:
        if not self.vectors or angle == 0.0 or x.shape[-1] <= self.dimension:
            return
        R = rotation(angle)
        for i, j in self.vectors:
            out[..., [i, j]] = x[..., [i, j]] @ R.T

    def to_world(self, x: np.ndarray) -> np.ndarray:
        """Own-frame states ``(..., n)`` (or positions ``(..., d)``) to world."""
        x = np.asarray(x, dtype=float)
        d = self.dimension
        out = x.copy()
        out[..., :d] = ((x[..., :d] - self.start) @ self._rotation(self.sense * self.turn).T
                        + self.position)
        if x.shape[-1] > d and self.heading is not None:
            out[..., self.heading] = x[..., self.heading] + self.turn
        self._turn_vectors(x, out, self.sense * self.turn)
        return out

    def to_own(self, x: np.ndarray) -> np.ndarray:
        """World states ``(..., n)`` (or positions ``(..., d)``) to the own frame."""
        x = np.asarray(x, dtype=float)
        d = self.dimension
        out = x.copy()
        out[..., :d] = ((x[..., :d] - self.position) @ self._rotation(-self.sense * self.turn).T
                        + self.start)
        if x.shape[-1] > d and self.heading is not None:
            out[..., self.heading] = x[..., self.heading] - self.turn
        self._turn_vectors(x, out, -self.sense * self.turn)
        return out

    def vector_to_world(self, v: np.ndarray) -> np.ndarray:
        """A free vector of the position space (wind, velocity) from own frame to world
        (a 2-vector turns in the plane; a 3-vector about the vertical axis)."""
        v = np.asarray(v, dtype=float)
        R = np.eye(v.shape[-1])
        R[:2, :2] = rotation(self.sense * self.turn)
        return v @ R.T

    def vector_to_own(self, v: np.ndarray) -> np.ndarray:
        v = np.asarray(v, dtype=float)
        R = np.eye(v.shape[-1])
        R[:2, :2] = rotation(-self.sense * self.turn)
        return v @ R.T


def motion_of(turn: float, start, position, sense: float = -1.0,
              vertical_axis: int | None = None):
    """The :class:`~funnelkit.core.RigidMotion` (own -> world) of a placement that
    turns by ``turn`` (sense ``sense``) and puts own ``start`` at world ``position``."""
    from funnelkit.core.rigid import RigidMotion

    start = np.asarray(start, dtype=float)
    d = len(start)
    R = np.eye(d)
    R[:2, :2] = rotation(sense * turn)
    t = np.asarray(position, dtype=float) - R @ start
    return RigidMotion(t, sense * turn, vertical_axis if d == 3 else None)


def place(start: np.ndarray, pose, mode: str, heading: int | None, sense: float = -1.0,
          vectors: tuple = ()) -> Placement:
    """The placement putting a funnel that starts at own-frame state ``start``
    at the world pose ``pose = (position..., heading value)`` (:func:`pose_of`;
    ``d + 1`` entries).  ``sense``, ``vectors``: see :class:`Placement`."""
    if mode not in PLACEMENTS:
        raise ValueError(f"unknown placement {mode!r}")
    d = len(pose) - 1
    rotate = mode in ("shift-xy-heading", "shift-xyz-yaw") and heading is not None
    turn = float(wrap_angle(pose[d] - start[heading])) if rotate else 0.0
    return Placement(
        turn=turn,
        start=tuple(float(v) for v in start[:d]),
        position=tuple(float(v) for v in pose[:d]),
        heading=heading,
        sense=sense,
        vectors=tuple(vectors),
    )


def turned_pairs(model) -> tuple[tuple[int, int], ...]:
    """The pairs of state coordinates besides the position that a turn about the
    vertical axis turns (the horizontal components of ``position_vectors``)."""
    from funnelkit.core.rigid import horizontal_axes

    axes = horizontal_axes(len(model.position), model.vertical_axis)
    if axes is None:
        return ()
    return tuple((int(v[axes[0]]), int(v[axes[1]])) for v in model.position_vectors)


def pose_of(x: np.ndarray, heading: int | None, dimension: int = 2) -> tuple[float, ...]:
    """``(position..., heading value)`` of a state (heading 0 for a model without
    one); ``dimension`` position coordinates, the leading states."""
    return (*(float(v) for v in x[:dimension]),
            float(x[heading]) if heading is not None else 0.0)


def halfplanes_to_own(placement: Placement, normals: np.ndarray, offsets: np.ndarray):
    """World half-planes ``a . p <= b`` as own-frame ones ``a' . p <= b'``."""
    c, s = math.cos(placement.turn), math.sin(placement.turn)
    ax, ay = normals[..., 0], normals[..., 1]
    own = np.stack([c * ax - s * ay, s * ax + c * ay], axis=-1)
    px, py = placement.position
    sx, sy = placement.start
    shifted = offsets - (ax * px + ay * py) + (own[..., 0] * sx + own[..., 1] * sy)
    return own, shifted
