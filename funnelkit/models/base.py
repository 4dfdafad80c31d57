"""The interface a dynamical model offers the pipeline.

A model is written once and used three ways: symbolically by CasADi
(trajectory optimisation), numerically by numpy (Riccati, simulation, Monte
Carlo), and as polynomials in the deviation (SOS funnels).  The pipeline only
talks to this interface, and never names a state: adding a robot is one
module (a :class:`Model` subclass), one config, and a row in the conformance
suite (``tests/model_cases.py``).

A model declares:

- its state and input names, and its input limits;
- its dynamics ``xdot = F(x) + B(x) u + G(x) theta``, in numpy (one state and
  vectorised) and as Taylor polynomials in the deviation with a bound on the
  remainder (:meth:`Model.taylor_parts`, :meth:`Model.remainder_bound`,
  :meth:`Model.interval_disturbance`);
- its uncertainty set as an object (:class:`funnelkit.models.uncertainty.UncertaintySet`);
- its geometry: which coordinates are cyclic (a funnel may be moved along
  them) and angular, which two (or, in 3-D, three) are the position, which
  position axis (in 3-D) is vertical, which coordinate (if any) is a heading
  that placements may turn, and the direction in which a flight progresses;
- its parameters by name, which the library file stores (``/model``);
- its mirror symmetry, if any.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass

import numpy as np

from funnelkit.core.arrays import ArrayValidationError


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


@dataclass(frozen=True)
class TaylorParts:
    """``xdot = F(x) + B(x) u + G(x) theta`` expanded about ``x0`` as polynomials
    in the deviation ``xbar`` (``n`` variables): ``F[k]``, ``B[k][j]``, ``G[k][p]``."""

    F: list
    B: list
    G: list


class Model(ABC):
    """A control-affine model with additive polytopic uncertainty."""

    name: str
    state_names: tuple[str, ...]
    input_names: tuple[str, ...]
    #: True for the coordinates along which the dynamics are invariant.
    cyclic: tuple[bool, ...]
    #: True for angle coordinates whose differences are wrapped to (-pi, pi].
    angular: tuple[bool, ...]
    #: The state coordinates that are the position: two in a 2-D world (the
    #: obstacles' plane), three in a 3-D one.  The online stage reads positions as
    #: the first states, so this is (0, 1) or (0, 1, 2); its 2-D code reads (0, 1).
    position: tuple[int, ...] = (0, 1)
    #: Axis labels of the position space (one per position axis), for pictures.
    position_labels: tuple[str, ...] = ("x [m]", "y [m]")
    #: In a 3-D world, the position axis (an index into ``position``) that points
    #: up, against gravity: placements turn about it.  None in a 2-D world, which
    #: has no vertical axis (the plane's obstacle plane is horizontal, the planar
    #: quadrotor's vertical, and neither turns out of itself).
    vertical_axis: int | None = None
    #: The heading coordinate that a ``shift-xy-heading`` placement turns (the
    #: position plane, or in 3-D the space about ``vertical_axis``, turning with
    #: it), or None when only translations are allowed.
    heading_index: int | None = None
    #: State coordinates that are vectors of the position space besides the position
    #: itself (a velocity), one tuple per vector, components in position-axis order:
    #: a placement that turns about ``vertical_axis`` must turn them too (the 2-D
    #: placements turn only the position and the heading, so a model with such
    #: vectors does not allow ``shift-xy-heading`` until they do).
    position_vectors: tuple[tuple[int, ...], ...] = ()
    #: The sense of the turn that adding ``a`` to the heading makes, seen from
    #: above: ``+1`` counter-clockwise (the quadrotor's yaw), ``-1`` clockwise (the
    #: plane's psi, whose velocity is ``(-cos psi, sin psi)``).
    heading_sense: float = -1.0
    #: The placements (:data:`funnelkit.core.choices.PLACEMENTS`) this model allows.  In
    #: 3-D, ``shift-xy`` translates along every position axis (x, y and z) and
    #: ``shift-xy-heading`` also turns about ``vertical_axis``.
    placements: tuple[str, ...] = ("shift-xy",)
    #: The position axis along which a flight progresses (to the goal).
    progress_axis: int = 1
    #: Names of the disturbance components of ``theta`` (after its scalars), one per
    #: component of ``d`` (``uncertainty.disturbance_dim``: two, or three in 3-D).
    disturbance_names: tuple[str, ...] = ("d_x", "d_y")
    #: The model's named parameters as stored in ``/model``: name -> "real" (a
    #: number), "reals" (a vector of numbers, such as an inertia diagonal) or "text".
    parameter_kinds: dict = {}
    #: Defaults of the build config's model-shaped entries: ``start``, ``Q``, ``S_T``,
    #: ``x0_des`` (half-widths) and ``shape_weights``.
    config_defaults: dict = {}
    #: ``trajectories:`` keys that bound one state each, by state name (the plane's
    #: ``psidot_bound``); their defaults are ``config_defaults["state_bounds"]``.
    state_bound_keys: dict = {}

    def __init__(self, input_min=None, input_max=None):
        """``input_min``/``input_max``: the plant's input limits, one entry per
        input; ``None`` leaves that side unlimited (stored as -inf / +inf)."""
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

    # -- parameters ---------------------------------------------------------------

    @abstractmethod
    def parameters(self) -> dict:
        """The model's parameters by name (``parameter_kinds``): what ``/model`` stores
        besides ``state_names``, ``input_min`` and ``input_max``."""

    @classmethod
    @abstractmethod
    def from_parameters(cls, parameters: dict, input_min, input_max) -> "Model":
        """The model of stored parameters (the inverse of :meth:`parameters`).
        Raises ValueError naming the parameter when they are inconsistent."""

    # -- dynamics -------------------------------------------------------------------

    @property
    @abstractmethod
    def uncertainty(self):
        """The uncertainty set (:class:`funnelkit.models.uncertainty.UncertaintySet`)."""

    @abstractmethod
    def dynamics(self, x, u, theta, ops=np):
        """State derivative for state ``x``, input ``u`` and uncertainty ``theta``.

        ``ops`` is ``numpy`` or ``casadi``: anything with ``cos``, ``sin`` and
        ``vertcat``-free indexing works, so one definition serves both.
        """

    @abstractmethod
    def dynamics_array(self, x: np.ndarray, u: np.ndarray, theta: np.ndarray) -> np.ndarray:
        """Vectorised numpy dynamics: ``x (..., n)``, ``u (..., m)``, ``theta (..., p)``."""

    @abstractmethod
    def uncertainty_gain(self, x: np.ndarray) -> np.ndarray:
        """``G(x)`` (..., n, p), through which ``theta`` enters (affinely)."""

    def nominal_theta(self) -> np.ndarray:
        """The uncertainty value of the nominal model."""
        return self.uncertainty.nominal

    def theta_vertices(self, extra_disturbance: float = 0.0) -> np.ndarray:
        """Vertices (k, n_theta) of a polytope containing every uncertainty value.

        ``extra_disturbance`` enlarges the additive part by a bound on the
        Taylor remainder (see :meth:`remainder_bound`).
        """
        return self.uncertainty.vertices(extra_disturbance)

    def input_reference(self) -> np.ndarray:
        """The input the trajectory cost penalises deviations from (hover thrust for
        a quadrotor, zero for the plane)."""
        return np.zeros(self.n_inputs)

    def nominal_speed(self) -> float:
        """A typical speed (m/s) in the position plane: the trajectory optimiser's
        first guess of a manoeuvre's duration is its chord over this."""
        return 1.0

    def guess_speed(self, start, end) -> float:
        """The speed (m/s) of the trajectory optimiser's first guess between two states."""
        return self.nominal_speed()

    @classmethod
    def deviation_degree(cls, order: int) -> int:
        """Degree of the Taylor model of the closed-loop deviation dynamics for Taylor
        order ``order`` (``order + 1`` when the input matrix depends on the state)."""
        return order

    @classmethod
    @abstractmethod
    def config_parameters(cls, parameters, uncertainty) -> dict:
        """The model's parameters from a build config's ``parameters:`` and
        ``uncertainty:`` sections (:class:`funnelkit.config.section.Section` objects:
        ``number``, ``integer``, ``choice``; unknown keys are refused after)."""

    # -- geometry -------------------------------------------------------------------

    def sensor_direction(self, x: np.ndarray) -> np.ndarray:
        """The unit vector in the position space that the sensor faces at state ``x``."""
        out = np.zeros(len(self.position))
        out[self.progress_axis] = 1.0
        return out

    def speed_bound(self, x: np.ndarray) -> float:
        """A bound (m/s) on the speed in the position space near state ``x`` over
        the next fraction of a second (the flight's clearance filter)."""
        raise NotImplementedError

    def shifted_coordinates(self, mode: str) -> np.ndarray:
        """Which state coordinates a placement moves a funnel along: the position,
        and the heading for ``shift-xy-heading``.  Placed at a state's pose, the
        state's deviation there is zero; the inlet test is over every other one."""
        if mode not in self.placements:
            raise ValueError(f"the {self.name} model does not allow placement {mode!r} "
                             f"(only {', '.join(self.placements)})")
        out = np.zeros(self.n_states, dtype=bool)
        out[list(self.position)] = True
        if mode in ("shift-xy-heading", "shift-xyz-yaw"):
            out[self.heading_index] = True
        return out

    def turn_matrix(self, angle: float) -> np.ndarray:
        """``P (n, n)``, orthogonal: the linear part of the state map of a turn that
        adds ``angle`` (rad) to the heading, ``x -> P x + angle e_heading`` (then
        a translation).  It turns the horizontal position axes and every
        ``position_vectors`` entry by ``heading_sense * angle`` about the vertical
        axis (in the plane in 2-D) and leaves every other coordinate alone."""
        from funnelkit.core.rigid import horizontal_axes

        n, d = self.n_states, len(self.position)
        P = np.eye(n)
        axes = horizontal_axes(d, self.vertical_axis)
        if axes is None or angle == 0.0:
            return P
        c, s = np.cos(self.heading_sense * angle), np.sin(self.heading_sense * angle)
        for group in ((*self.position,), *self.position_vectors):
            i, j = group[axes[0]], group[axes[1]]
            P[i, i], P[i, j], P[j, i], P[j, j] = c, -s, s, c
        return P

    @abstractmethod
    def linearize(self, x0: np.ndarray, u0: np.ndarray):
        """``A, B, D`` of the linearisation about ``(x0, u0)`` at the nominal
        uncertainty; ``D`` maps the disturbance directions used by the
        H-infinity design."""

    @abstractmethod
    def taylor_parts(self, x0: np.ndarray, order: int) -> TaylorParts:
        """Polynomials in the state deviation for the SOS stage: the Taylor
        expansions of ``F(x0 + xbar)``, ``B(x0 + xbar)`` and ``G(x0 + xbar)``
        of degree ``order`` (the remainder is bounded by :meth:`remainder_bound`)."""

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
    def remainder_bound(self, S: np.ndarray, rho: float, order: int, K=None, u0=None) -> float:
        """Bound on the additive disturbance (a radius in the disturbance plane of
        ``theta``) that the Taylor remainder causes on the sublevel set
        ``xbar' S xbar <= rho``, with the controller ``u = u0 - K xbar``.  Models
        whose remainder the disturbance cannot cover raise NotImplementedError
        (and offer :meth:`taylor_error_bound`)."""

    def taylor_error_bound(self, x0, u0, K, half_widths, order: int) -> np.ndarray:
        """Per-row bound (n,) on ``|f(x0 + xbar, u0 - K xbar, theta) - (F_T + B_T (u0 -
        K xbar) + G_T theta)|`` over the box ``|xbar_i| <= half_widths[i]``, with the
        Taylor parts of degree ``order`` about ``x0``.  For models whose remainder
        falls on states the disturbance does not reach (the 12-state quadrotor),
        where :meth:`remainder_bound` cannot be a radius.  Optional: models without
        it raise."""
        raise NotImplementedError(f"{self.name} has no per-row Taylor error bound")

    def interval_disturbance(self, M_a, r_out: float, a, b, order: int) -> float:
        """Bound on the additive disturbance that makes the deviation dynamics
        affine in time over an interval (see :mod:`funnelkit.offline.interval`).

        It covers the Taylor remainder on the shell ``|zeta|^2 <= r_out`` of the
        scaled deviation ``xbar = M_a^(-1/2) zeta``, and the error of
        interpolating the nonlinear terms linearly between the ends ``a`` and
        ``b`` (:class:`funnelkit.offline.interval.EndPoint`: ``x0``, ``u0``, ``K``).
        Models that do not support interval certificates raise.
        """
        raise NotImplementedError(f"{self.name} has no interval disturbance bound")

    def uncertainty_parts(self, extra_disturbance: float = 0.0) -> list[np.ndarray]:
        """The uncertainty polytope as a Minkowski sum of parts (vertex arrays)."""
        return self.uncertainty.parts(extra_disturbance)

    def mirror(self):
        """The model's mirror symmetry (:class:`funnelkit.offline.mirror.Mirror`),
        or ``None`` if it has none."""
        return None
