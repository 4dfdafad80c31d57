"""Plain data objects shared by both halves: trajectories, controllers,
funnels and the funnel library.  Numpy only; validated once on creation."""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from funnelkit.core.arrays import ArrayValidationError, checked_array, wrap_angle
from funnelkit.library.derived import DerivedFunnel


@dataclass(frozen=True)
class Trajectory:
    """A nominal trajectory: ``x (N, n)``, ``u (N, m)`` at times ``t (N,)`` in seconds."""

    name: str
    t: np.ndarray
    x: np.ndarray
    u: np.ndarray
    cost: float = float("nan")
    max_defect: float = float("nan")

    def __post_init__(self):
        t = checked_array(f"{self.name}.t", self.t, (None,), increasing=True)
        object.__setattr__(self, "t", t)
        object.__setattr__(self, "x", checked_array(f"{self.name}.x", self.x, (len(t), None)))
        object.__setattr__(self, "u", checked_array(f"{self.name}.u", self.u, (len(t), None)))

    @property
    def duration(self) -> float:
        return float(self.t[-1] - self.t[0])


@dataclass(frozen=True)
class Controller:
    """Time-varying linear feedback ``u = u0 - K (x - x0)`` and its Riccati ``S``."""

    t: np.ndarray
    S: np.ndarray
    Sdot: np.ndarray
    K: np.ndarray
    gamma: float = float("inf")

    def __post_init__(self):
        t = checked_array("controller.t", self.t, (None,), increasing=True)
        n = np.shape(self.S)[-1]
        object.__setattr__(self, "t", t)
        object.__setattr__(
            self, "S", checked_array("controller.S", self.S, (len(t), n, n), positive_definite=True)
        )
        object.__setattr__(
            self,
            "Sdot",
            checked_array("controller.Sdot", self.Sdot, (len(t), n, n), symmetric=True),
        )
        object.__setattr__(self, "K", checked_array("controller.K", self.K, (len(t), None, n)))


@dataclass(frozen=True)
class Funnel:
    """``{x : (x - x0(t))' S(t) (x - x0(t)) <= rho(t)}`` in the funnel's own frame.

    Everything is linearly interpolated between the samples ``t``; angular
    state differences are wrapped to (-pi, pi].
    """

    name: str
    t: np.ndarray
    x0: np.ndarray
    u0: np.ndarray
    K: np.ndarray
    S: np.ndarray
    Sdot: np.ndarray
    rho: np.ndarray
    verified: bool = False
    min_gram_eig: float = float("nan")
    max_residual: float = float("nan")
    angular: tuple[bool, ...] = (False, False, True, False)
    diagnostics: dict = field(default_factory=dict, compare=False)

    def __post_init__(self):
        t = checked_array(f"{self.name}.t", self.t, (None,), increasing=True)
        N = len(t)
        n = np.shape(self.x0)[-1]
        m = np.shape(self.u0)[-1]
        set_ = object.__setattr__
        set_(self, "t", t)
        set_(self, "x0", checked_array(f"{self.name}.x0", self.x0, (N, n)))
        set_(self, "u0", checked_array(f"{self.name}.u0", self.u0, (N, m)))
        set_(self, "K", checked_array(f"{self.name}.K", self.K, (N, m, n)))
        set_(self, "S", checked_array(f"{self.name}.S", self.S, (N, n, n), positive_definite=True))
        set_(self, "Sdot", checked_array(f"{self.name}.Sdot", self.Sdot, (N, n, n), symmetric=True))
        set_(self, "rho", checked_array(f"{self.name}.rho", self.rho, (N,), positive=True))
        set_(self, "verified", bool(self.verified))
        set_(self, "angular", tuple(bool(a) for a in self.angular))

    @property
    def duration(self) -> float:
        return float(self.t[-1] - self.t[0])

    @cached_property
    def derived(self) -> DerivedFunnel:
        """Shape, shadows, half-widths and interpolation weights, computed once
        (:class:`~funnelkit.library.derived.DerivedFunnel`)."""
        return DerivedFunnel(self)

    def interpolate(self, name: str, t: float) -> np.ndarray:
        """Linear interpolation of field ``name`` (``x0``, ``u0``, ``K``, ``S``, ``rho``)."""
        i, a = self.derived.weights(t)
        data = getattr(self, name)
        return (1.0 - a) * data[i] + a * data[i + 1]

    def interpolate_at(self, name: str, times: np.ndarray) -> np.ndarray:
        """Field ``name`` linearly interpolated at each of ``times`` (vectorised)."""
        times = np.clip(np.asarray(times, dtype=float), self.t[0], self.t[-1])
        i = np.clip(np.searchsorted(self.t, times, side="right") - 1, 0, len(self.t) - 2)
        a = (times - self.t[i]) / (self.t[i + 1] - self.t[i])
        data = getattr(self, name)
        w = a.reshape(a.shape + (1,) * (data.ndim - 1))
        return (1.0 - w) * data[i] + w * data[i + 1]

    def deviation(self, x: np.ndarray, t: float) -> np.ndarray:
        xbar = np.asarray(x, dtype=float) - self.interpolate("x0", t)
        return np.where(self.angular, wrap_angle(xbar), xbar)

    def value(self, x: np.ndarray, t: float) -> float:
        """``V(x, t) = xbar' S(t) xbar``."""
        xbar = self.deviation(x, t)
        return float(xbar @ self.interpolate("S", t) @ xbar)

    def control(self, x: np.ndarray, t: float) -> np.ndarray:
        return self.interpolate("u0", t) - self.interpolate("K", t) @ self.deviation(x, t)

    def half_widths(self, index: int) -> np.ndarray:
        """Half-widths of the ellipsoid at sample ``index`` along each coordinate."""
        return self.derived.half_widths(index)

    def _input_spread(self) -> np.ndarray:
        """``(N, m)``: ``K_r S^-1 K_r'`` at each sample, for each input ``r``."""
        S_inv_Kt = np.linalg.solve(self.S, np.swapaxes(self.K, 1, 2))  # (N, n, m)
        return np.maximum(np.einsum("irk,ikr->ir", self.K, S_inv_Kt), 0.0)

    def input_demand(self) -> tuple[np.ndarray, np.ndarray]:
        """``(lower, upper)``, each ``(N, m)``: the extremes of the control
        ``u0_i - K_i xbar`` over the section ``xbar' S_i xbar <= rho_i`` at each sample.

        Row ``r`` of ``K_i xbar`` ranges over ``+-sqrt(rho_i K_r S_i^-1 K_r')`` on
        the ellipsoid (Cauchy-Schwarz in the ``S_i`` inner product).
        """
        radius = np.sqrt(self.rho[:, None] * self._input_spread())
        return self.u0 - radius, self.u0 + radius

    def input_range(self) -> tuple[np.ndarray, np.ndarray]:
        """Bounds ``(lo, hi)`` (m,) on ``u0 - K xbar`` over the whole funnel, at the
        samples and between them.

        On an interval ``u0`` is linear, ``K S^-1 K'`` is jointly convex in the
        linearly interpolated ``(K, S)`` and so at most its larger end value,
        and ``rho`` is at most its larger end: per interval, the control lies in
        the range of ``u0`` there widened by ``sqrt(max rho * max K S^-1 K')``.
        """
        spread = self._input_spread()
        if len(self.t) == 1:
            radius = np.sqrt(self.rho[0] * spread[0])
            return self.u0[0] - radius, self.u0[0] + radius
        rho = np.maximum(self.rho[:-1], self.rho[1:])[:, None]
        radius = np.sqrt(rho * np.maximum(spread[:-1], spread[1:]))
        lo = np.minimum(self.u0[:-1], self.u0[1:]) - radius
        hi = np.maximum(self.u0[:-1], self.u0[1:]) + radius
        return np.min(lo, axis=0), np.max(hi, axis=0)

    def max_input_demand(self) -> np.ndarray:
        """``(m,)``: the largest ``|u|`` the controller may demand inside the funnel,
        at the samples and between them (:meth:`input_range`)."""
        lo, hi = self.input_range()
        return np.maximum(-lo, hi)


@dataclass(frozen=True)
class FunnelLibrary:
    """Funnels in library order, the composability relation and their provenance."""

    model: str
    state_names: tuple[str, ...]
    #: The model's named parameters (:attr:`funnelkit.models.base.Model.parameter_kinds`),
    #: as stored in ``/model``: the plane's speed and wind bounds, the quadrotor's
    #: mass, arm, inertia, gravity and disturbance radius.
    parameters: dict
    funnels: tuple[Funnel, ...]
    composable: np.ndarray
    placement: str
    #: The plant's input limits, one entry per input (the model's input units).
    input_min: tuple[float, ...]
    input_max: tuple[float, ...]
    config_yaml: str = ""
    config_sha256: str = ""
    funnelkit_version: str = ""
    #: What ``composable`` means and where the online stage places a first funnel
    #: (:data:`funnelkit.core.choices.INLET_SETS`): ``slice``, condition (5), placed at
    #: the state's own pose; ``projection``, condition (4), placed at the pose
    #: that minimises ``V`` over the shifted coordinates.
    inlet_set: str = "slice"
    extras: dict = field(default_factory=dict, compare=False)

    def __post_init__(self):
        F = len(self.funnels)
        comp = np.asarray(self.composable)
        if comp.shape != (F, F):
            raise ArrayValidationError(f"composable: expected shape ({F}, {F}), found {comp.shape}")
        comp = comp.astype(bool)
        comp.setflags(write=False)
        object.__setattr__(self, "composable", comp)
        object.__setattr__(self, "funnels", tuple(self.funnels))
        object.__setattr__(self, "state_names", tuple(self.state_names))
        object.__setattr__(self, "parameters", dict(self.parameters))
        lower = checked_array("input_min", self.input_min, (None,))
        upper = checked_array("input_max", self.input_max, (len(lower),))
        if not np.all(lower < upper):
            raise ArrayValidationError(
                f"input limits: expected input_min < input_max, found {lower.tolist()} "
                f"and {upper.tolist()}"
            )
        for f in self.funnels:
            if f.u0.shape[1] != len(lower):
                raise ArrayValidationError(
                    f"input_min: expected {f.u0.shape[1]} entries (the inputs of funnel "
                    f"'{f.name}'), found {len(lower)}"
                )
        object.__setattr__(self, "input_min", tuple(float(v) for v in lower))
        object.__setattr__(self, "input_max", tuple(float(v) for v in upper))

    @property
    def names(self) -> list[str]:
        return [f.name for f in self.funnels]

    def funnel(self, name: str) -> Funnel:
        for f in self.funnels:
            if f.name == name:
                return f
        raise KeyError(name)

    def successors(self, index: int) -> list[int]:
        return [int(j) for j in np.flatnonzero(self.composable[index])]
