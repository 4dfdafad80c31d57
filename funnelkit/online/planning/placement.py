"""Placing a funnel in the world by a rigid motion of its cyclic coordinates.

The position is the first two states.  A model with a heading coordinate
(:attr:`Model.heading_index`, the plane's psi) may be placed with a turn;
otherwise (the quadrotor, whose gravity breaks rotation) placements only
translate, ``turn = 0``.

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

from funnelkit.arrays import wrap_angle
from funnelkit.choices import PLACEMENTS
from funnelkit.online.world.geometry import rotation


@dataclass(frozen=True)
class Placement:
    """The rigid motion own frame -> world: turn ``turn`` (rad), ``start`` (own
    start position, m) -> ``position`` (world, m); ``heading`` is the state
    coordinate the turn adds to (None: the model has none, and ``turn`` is 0)."""

    turn: float
    start: tuple[float, float]
    position: tuple[float, float]
    heading: int | None

    @property
    def to_world_rotation(self) -> np.ndarray:
        return rotation(-self.turn)

    def to_world(self, x: np.ndarray) -> np.ndarray:
        """Own-frame states ``(..., n)`` (or positions ``(..., 2)``) to world."""
        x = np.asarray(x, dtype=float)
        out = x.copy()
        out[..., :2] = (x[..., :2] - self.start) @ rotation(-self.turn).T + self.position
        if x.shape[-1] > 2 and self.heading is not None:
            out[..., self.heading] = x[..., self.heading] + self.turn
        return out

    def to_own(self, x: np.ndarray) -> np.ndarray:
        """World states ``(..., n)`` (or positions ``(..., 2)``) to the own frame."""
        x = np.asarray(x, dtype=float)
        out = x.copy()
        out[..., :2] = (x[..., :2] - self.position) @ rotation(self.turn).T + self.start
        if x.shape[-1] > 2 and self.heading is not None:
            out[..., self.heading] = x[..., self.heading] - self.turn
        return out

    def vector_to_world(self, v: np.ndarray) -> np.ndarray:
        """A free vector in the x-y plane (wind, velocity) from own frame to world."""
        return np.asarray(v, dtype=float) @ rotation(-self.turn).T

    def vector_to_own(self, v: np.ndarray) -> np.ndarray:
        return np.asarray(v, dtype=float) @ rotation(self.turn).T


def place(start: np.ndarray, pose, mode: str, heading: int | None) -> Placement:
    """The placement putting a funnel that starts at own-frame state ``start``
    at the world pose ``pose = (x, y, heading value)`` (:func:`pose_of`)."""
    if mode not in PLACEMENTS:
        raise ValueError(f"unknown placement {mode!r}")
    rotate = mode == "shift-xy-heading" and heading is not None
    turn = float(wrap_angle(pose[2] - start[heading])) if rotate else 0.0
    return Placement(
        turn=turn,
        start=(float(start[0]), float(start[1])),
        position=(float(pose[0]), float(pose[1])),
        heading=heading,
    )


def pose_of(x: np.ndarray, heading: int | None) -> tuple[float, float, float]:
    """``(position, heading value)`` of a state (heading 0 for a model without one)."""
    return float(x[0]), float(x[1]), float(x[heading]) if heading is not None else 0.0


def halfplanes_to_own(placement: Placement, normals: np.ndarray, offsets: np.ndarray):
    """World half-planes ``a . p <= b`` as own-frame ones ``a' . p <= b'``."""
    c, s = math.cos(placement.turn), math.sin(placement.turn)
    ax, ay = normals[..., 0], normals[..., 1]
    own = np.stack([c * ax - s * ay, s * ax + c * ay], axis=-1)
    px, py = placement.position
    sx, sy = placement.start
    shifted = offsets - (ax * px + ay * py) + (own[..., 0] * sx + own[..., 1] * sy)
    return own, shifted
