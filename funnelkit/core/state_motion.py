"""A placement's map of the whole state: ``x -> P x + offset``, ``P`` orthogonal.

A rigid motion of the workspace (:class:`~funnelkit.core.RigidMotion`) moves the
position; a model whose dynamics are invariant under it moves the rest of the
state with it: a turn about the vertical axis turns the velocity too and adds
the turn to the heading (:meth:`Model.turn_matrix`).  The map is affine, so a
funnel ``(x - x0)' S (x - x0) <= rho`` with ``u = u0 - K (x - x0)`` maps to the
funnel with

    x0 -> P x0 + offset,   S -> P S P',   K -> K P',   u0, rho unchanged,

(:meth:`StateMotion.place_funnel`): the placed funnel's control law on a moved
state is the original's on the original state, and its ``V`` is the same.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from funnelkit.core.polytope import GeometryError

#: How far ``P' P`` may be from the identity.
ORTHOGONAL_TOL = 1e-12


@dataclass(frozen=True)
class StateMotion:
    """``x -> P x + offset`` (own frame -> world), ``P (n, n)`` orthogonal."""

    P: np.ndarray
    offset: np.ndarray

    def __post_init__(self):
        P = np.array(self.P, dtype=float)
        offset = np.array(self.offset, dtype=float).reshape(-1)
        n = len(offset)
        if P.shape != (n, n) or not np.all(np.isfinite(P)) or not np.all(np.isfinite(offset)):
            raise GeometryError(f"P, offset: expected finite ({n}, {n}) and ({n},), found "
                                f"{P.shape} and {offset.shape}")
        if np.abs(P.T @ P - np.eye(n)).max() > ORTHOGONAL_TOL:
            raise GeometryError("P: expected an orthogonal matrix")
        for name, value in (("P", P), ("offset", offset)):
            value.setflags(write=False)
            object.__setattr__(self, name, value)

    @classmethod
    def turn(cls, model, angle: float, offset=None) -> StateMotion:
        """The model's turn by ``angle`` (added to its heading) then ``offset``
        (zero outside the position coordinates, unless given)."""
        out = np.zeros(model.n_states) if offset is None else np.array(offset, dtype=float)
        if angle != 0.0:
            out[model.heading_index] += angle
        return cls(model.turn_matrix(angle), out)

    def apply(self, x) -> np.ndarray:
        """States ``(..., n)`` moved (angles are not wrapped)."""
        return np.asarray(x, dtype=float) @ self.P.T + self.offset

    def apply_vector(self, v) -> np.ndarray:
        """Deviations ``(..., n)`` moved (no offset)."""
        return np.asarray(v, dtype=float) @ self.P.T

    def inverse(self) -> StateMotion:
        return StateMotion(self.P.T, -self.P.T @ self.offset)

    def compose(self, other: StateMotion) -> StateMotion:
        """``self`` after ``other``."""
        return StateMotion(self.P @ other.P, self.P @ other.offset + self.offset)

    def place_funnel(self, x0, S, K):
        """Arrays ``x0 (N, n)``, ``S (N, n, n)``, ``K (N, m, n)`` of the placed funnel."""
        P = self.P
        return (self.apply(x0), P @ np.asarray(S, dtype=float) @ P.T,
                np.asarray(K, dtype=float) @ P.T)
