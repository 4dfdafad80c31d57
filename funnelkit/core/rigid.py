"""Rigid motions of a workspace: a translation in every position coordinate plus
a rotation about the vertical axis (the yaw), where the model allows one.

``x -> R(yaw) x + translation``.  In 2-D (no vertical axis) the rotation turns
the plane counter-clockwise; in 3-D it turns the two horizontal axes about the
vertical one, right-handed: about ``z`` it turns ``x`` towards ``y``.  A 3-D
workspace without a vertical axis has no yaw (``yaw`` must be 0).

The plane's :class:`~funnelkit.online.planning.placement.Placement` (turn ``D``,
own start ``s`` -> world ``P``) is the motion ``yaw = -D``, ``translation = P -
R(-D) s`` (:meth:`RigidMotion.of_placement`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from funnelkit.core.polytope import GeometryError


def horizontal_axes(dimension: int, vertical_axis: int | None) -> tuple[int, int] | None:
    """The two axes a yaw turns (first towards second), or None when there are none."""
    if dimension == 2:
        return (0, 1)
    if dimension == 3 and vertical_axis is not None:
        return ((vertical_axis + 1) % 3, (vertical_axis + 2) % 3)
    return None


@dataclass(frozen=True)
class RigidMotion:
    """``x -> R x + translation``, ``R`` the yaw about ``vertical_axis`` (see the module)."""

    translation: np.ndarray
    yaw: float = 0.0
    vertical_axis: int | None = None
    rotation: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        t = np.array(self.translation, dtype=float).reshape(-1)
        d = len(t)
        if d < 1 or not np.all(np.isfinite(t)) or not math.isfinite(self.yaw):
            raise GeometryError(f"translation, yaw: expected finite values, found "
                                f"{t.tolist()} and {self.yaw!r}")
        if self.vertical_axis is not None and not 0 <= self.vertical_axis < d:
            raise GeometryError(f"vertical_axis: expected an axis below {d}, found "
                                f"{self.vertical_axis}")
        if d == 2 and self.vertical_axis is not None:
            raise GeometryError("vertical_axis: a 2-D workspace has none")
        axes = horizontal_axes(d, self.vertical_axis)
        R = np.eye(d)
        if self.yaw != 0.0:
            if axes is None:
                raise GeometryError(f"yaw: a {d}-D motion without a vertical axis cannot turn")
            i, j = axes
            c, s = math.cos(self.yaw), math.sin(self.yaw)
            R[i, i], R[i, j], R[j, i], R[j, j] = c, -s, s, c
        for name, value in (("translation", t), ("rotation", R)):
            value.setflags(write=False)
            object.__setattr__(self, name, value)
        object.__setattr__(self, "yaw", float(self.yaw))

    @classmethod
    def identity(cls, dimension: int, vertical_axis: int | None = None) -> RigidMotion:
        return cls(np.zeros(dimension), 0.0, vertical_axis)

    @classmethod
    def of_placement(cls, placement) -> RigidMotion:
        """The own-to-world motion of a 2-D :class:`Placement`."""
        turn = cls(np.zeros(2), -placement.turn)  # core imports nothing of the online stage
        start = np.asarray(placement.start, dtype=float)
        return cls(np.asarray(placement.position) - turn.apply(start), -placement.turn)

    def ambient_dimension(self) -> int:
        return len(self.translation)

    def apply(self, points) -> np.ndarray:
        """Points ``(..., d)`` moved."""
        return np.asarray(points, dtype=float) @ self.rotation.T + self.translation

    def apply_vector(self, vectors) -> np.ndarray:
        """Free vectors ``(..., d)`` (velocities, normals) turned."""
        return np.asarray(vectors, dtype=float) @ self.rotation.T

    def inverse(self) -> RigidMotion:
        return RigidMotion(-self.rotation.T @ self.translation, -self.yaw, self.vertical_axis)

    def compose(self, other: RigidMotion) -> RigidMotion:
        """``self`` after ``other``: ``x -> self.apply(other.apply(x))``."""
        if other.ambient_dimension() != self.ambient_dimension() or (
            other.vertical_axis != self.vertical_axis
        ):
            raise GeometryError("compose: the motions act on different workspaces")
        return RigidMotion(self.rotation @ other.translation + self.translation,
                           self.yaw + other.yaw, self.vertical_axis)

    def apply_halfspaces(self, normals, offsets):
        """World half-spaces ``n . x <= b`` moved: ``(R n) . y <= b + (R n) . t``."""
        moved = np.asarray(normals, dtype=float) @ self.rotation.T
        return moved, np.asarray(offsets, dtype=float) + moved @ self.translation
