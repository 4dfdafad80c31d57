"""The small interface a dynamical model offers the pipeline.

A model is written once and used three ways: symbolically by CasADi
(trajectory optimisation), numerically by numpy (Riccati, simulation), and as
polynomials in the deviation (SOS funnels).  The pipeline only talks to this
interface, so a second model can be added without touching it.

Uncertainty enters as ``xdot = F(x, u) + G(x) theta`` with ``theta`` in a
polytope whose vertices the model enumerates; this is what makes the vertex
treatment of the uncertainty exact.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass

import numpy as np

from funnelkit.arrays import ArrayValidationError


@dataclass(frozen=True)
class UncertaintyBounds:
    """Bounds of the uncertain speed (m/s) and cross-wind (m/s)."""

    v_nominal: float
    v_min: float
    v_max: float
    wind_min: float
    wind_max: float
    wind_set: str = "x-interval"  # or "disc": a wind vector of norm <= max(|wind_min|, |wind_max|)
    disc_polygon_vertices: int = 8

    @property
    def wind_radius(self) -> float:
        return max(abs(self.wind_min), abs(self.wind_max))

    def contains(self, theta, tol: float = 1e-9) -> bool:
        """Is ``theta = (v, w_x, w_y)`` in the set (the true set, not a polygon)?"""
        v, wx, wy = theta
        if not self.v_min - tol <= v <= self.v_max + tol:
            return False
        if self.wind_set == "disc":
            return math.hypot(wx, wy) <= self.wind_radius + tol
        return self.wind_min - tol <= wx <= self.wind_max + tol and abs(wy) <= tol


@dataclass(frozen=True)
class Mirror:
    """``x_m = state_scale * x + state_offset``, ``u_m = input_scale * u``,
    ``theta_m = theta_scale * theta``; deviations map by ``state_scale``."""

    state_scale: np.ndarray
    state_offset: np.ndarray
    input_scale: np.ndarray
    theta_scale: np.ndarray

    def state(self, x: np.ndarray) -> np.ndarray:
        return self.state_scale * np.asarray(x, float) + self.state_offset


class Model(ABC):
    """A control-affine model with additive polytopic uncertainty."""

    name: str
    state_names: tuple[str, ...]
    input_names: tuple[str, ...]
    #: True for the coordinates along which the dynamics are invariant.
    cyclic: tuple[bool, ...]
    #: True for angle coordinates whose differences are wrapped to (-pi, pi].
    angular: tuple[bool, ...]

    def __init__(self, bounds: UncertaintyBounds, input_min=None, input_max=None):
        """``input_min``/``input_max``: the plant's input limits, one entry per
        input; ``None`` leaves that side unlimited (stored as -inf / +inf)."""
        self.bounds = bounds
        m = self.n_inputs
        lower = np.full(m, -np.inf) if input_min is None else np.array(input_min, dtype=float)
        upper = np.full(m, np.inf) if input_max is None else np.array(input_max, dtype=float)
        for name, limit in (("input_min", lower), ("input_max", upper)):
            if limit.shape != (m,) or np.isnan(limit).any():
                raise ArrayValidationError(
                    f"{name}: expected {m} numbers (one per input), found {limit.tolist()}"
                )
        if not np.all(lower < upper):
            raise ArrayValidationError(
                f"input limits: expected input_min < input_max, found {lower.tolist()} "
                f"and {upper.tolist()}"
            )
        lower.setflags(write=False)
        upper.setflags(write=False)
        self.input_min = lower
        self.input_max = upper

    def saturate(self, u):
        """The input the plant receives when the controller asks for ``u`` (..., n_inputs):
        ``u`` clipped to ``[input_min, input_max]``."""
        return np.clip(u, self.input_min, self.input_max)

    @property
    def n_states(self) -> int:
        return len(self.state_names)

    @property
    def n_inputs(self) -> int:
        return len(self.input_names)

    @abstractmethod
    def dynamics(self, x, u, theta, ops=np):
        """State derivative for state ``x``, input ``u`` and uncertainty ``theta``.

        ``ops`` is ``numpy`` or ``casadi``: anything with ``cos``, ``sin`` and
        ``vertcat``-free indexing works, so one definition serves both.
        """

    @abstractmethod
    def nominal_theta(self) -> np.ndarray:
        """The uncertainty value of the nominal model."""

    @abstractmethod
    def theta_vertices(self, extra_disturbance: float = 0.0) -> np.ndarray:
        """Vertices (k, n_theta) of a polytope containing every uncertainty value.

        ``extra_disturbance`` enlarges the additive part by a bound on the
        Taylor remainder (see :meth:`remainder_bound`).
        """

    @abstractmethod
    def linearize(self, x0: np.ndarray, u0: np.ndarray):
        """``A, B, D`` of the linearisation about ``(x0, u0)`` at the nominal
        uncertainty; ``D`` maps the disturbance directions used by the
        H-infinity design."""

    @abstractmethod
    def taylor_parts(self, x0: np.ndarray, order: int):
        """Polynomials in the state deviation for the SOS stage.

        Returns ``(F, G)``: ``F[k]`` is the Taylor expansion of component k of
        ``F(x0 + xbar, 0)`` (the input enters linearly through :meth:`input_matrix`),
        ``G[k][m]`` that of ``G(x0 + xbar)[k, m]``.
        """

    @abstractmethod
    def input_matrix(self) -> np.ndarray:
        """The constant matrix through which the input enters (n_states, n_inputs)."""

    def path_frame(self, x0: np.ndarray) -> np.ndarray:
        """Orthogonal ``E`` with world deviation ``= E @`` path-frame deviation.

        Controller weights are given in the path frame, so that (for the plane)
        the cross-track and along-track errors are weighted the same way on
        every trajectory whatever its heading.  Default: the identity.
        """
        return np.eye(self.n_states)

    def path_weight(self, x0: np.ndarray, M: np.ndarray) -> np.ndarray:
        """A weight matrix ``M`` given in the path frame at ``x0``, in world coordinates."""
        E = self.path_frame(x0)
        return E @ np.asarray(M, dtype=float) @ E.T

    @abstractmethod
    def remainder_bound(self, S: np.ndarray, rho: float, order: int) -> float:
        """Bound on the additive disturbance that the Taylor remainder of
        ``G(x) theta`` causes on the sublevel set ``xbar' S xbar <= rho``."""

    def interval_disturbance(self, M_a, r_out: float, x0_a, x0_b, order: int) -> float:
        """Bound on the additive disturbance that makes the deviation dynamics
        affine in time over an interval (see :mod:`funnelkit.offline.interval`).

        It covers the Taylor remainder on the shell ``|zeta|^2 <= r_out`` of the
        scaled deviation ``xbar = M_a^(-1/2) zeta``, and the error of
        interpolating the nonlinear terms linearly between the ends ``x0_a``
        and ``x0_b``.  Models that do not support interval certificates raise.
        """
        raise NotImplementedError(f"{self.name} has no interval disturbance bound")

    def uncertainty_parts(self, extra_disturbance: float = 0.0) -> list[np.ndarray]:
        """The uncertainty polytope as a Minkowski sum of parts (vertex arrays).

        The default is one part, :meth:`theta_vertices`.  A product set such as
        the plane's speed interval plus wind polygon is cheaper as two parts.
        """
        return [self.theta_vertices(extra_disturbance)]

    def mirror(self):
        """The model's mirror symmetry (:class:`funnelkit.offline.mirror.Mirror`),
        or ``None`` if it has none."""
        return None
