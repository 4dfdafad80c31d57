"""Monte Carlo check of funnels against the true nonlinear dynamics of any model.

The SOS certificate is computed on a Taylor model of the dynamics with a
polygon around the wind set.  This module is the independent check: start
trajectories on the boundary of the funnel's inlet ``{V(x, 0) = rho(0)}``,
fly them with the funnel's own controller through the exact dynamics and
the exact uncertainty set (interval or disc), and record whether any leaves
``{V(x, t) <= rho(t)}`` at any integration step.

Three disturbance strategies share the samples:

``worst_case``
    at every step the admissible ``(v, d)`` that maximises ``dV/dt``;
``switching``
    random extreme values, switched at random (Poisson) times;
``constant``
    one random extreme value held for the whole flight.

The uncertainty is held constant over each integration step (a zero-order
hold), so every simulated trajectory is, up to the RK4 error, an exact
solution for an admissible piecewise-constant disturbance signal.  The plant
gets the controller's input clipped to the model's input limits (the plane
that exists saturates); how often and how far the controller asked for more
is recorded.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from funnelkit.core.arrays import wrap_angle
from funnelkit.core.errors import ConfigError
from funnelkit.core.integrate import rk4_step
from funnelkit.library.types import Funnel, FunnelLibrary
from funnelkit.models import model_for_library
from funnelkit.models.base import Model

#: Relative slack on ``V <= rho``: absorbs rounding, since the samples start on the boundary.
ESCAPE_SLACK = 1e-9
#: Default integration step (s).
DEFAULT_DT = 1e-3
#: Range of the switching rates (1/s) of the ``switching`` strategy, drawn log-uniformly.
SWITCH_RATE_MIN = 1.0
SWITCH_RATE_MAX = 100.0
STRATEGIES = ("worst_case", "switching", "constant")


@dataclass(frozen=True)
class FunnelCheck:
    """Outcome of the Monte Carlo check of one funnel.

    ``max_ratio`` is the largest ``V(x, t) / rho(t)`` seen over all samples and
    all integration steps after the start (where it is 1 by construction, the
    samples starting on the boundary), so a funnel that every trajectory
    enters strictly has ``max_ratio < 1``.  A trajectory escapes when its
    ratio exceeds ``1 + ESCAPE_SLACK``.
    ``first_escape_time`` is in the funnel's time (s), NaN without escapes.
    ``saturated_steps`` counts the (trajectory, integration step) pairs at
    which the controller's input was clipped at some RK4 stage, out of
    ``samples * steps``; ``saturated_samples`` the trajectories clipped at least
    once; ``max_abs_input`` is the largest ``|u|`` demanded, per input, before
    clipping.
    """

    name: str
    samples: int
    escapes: int
    max_ratio: float
    worst_strategy: str
    first_escape_time: float
    strategy_max_ratio: dict[str, float]
    strategy_escapes: dict[str, int]
    dt: float
    steps: int
    saturated_steps: int
    saturated_samples: int
    max_abs_input: tuple[float, ...]
    worst_initial_state: np.ndarray = field(compare=False, repr=False)

    @property
    def passed(self) -> bool:
        return self.escapes == 0


def sample_boundary(funnel: Funnel, samples: int, rng: np.random.Generator) -> np.ndarray:
    """States (samples, n) uniform on the inlet boundary ``{V(x, t0) = rho(t0)}``.

    ``x0(t0) + sqrt(rho(t0)) S(t0)^(-1/2) u`` with ``u`` uniform on the unit sphere.
    """
    eigenvalues, vectors = np.linalg.eigh(funnel.S[0])
    inverse_root = (vectors / np.sqrt(eigenvalues)) @ vectors.T
    directions = rng.standard_normal((samples, funnel.S.shape[-1]))
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    return funnel.x0[0] + math.sqrt(funnel.rho[0]) * directions @ inverse_root


def worst_case_uncertainty(model: Model, x: np.ndarray, grad_V: np.ndarray) -> np.ndarray:
    """The ``theta`` (..., p) that maximises ``grad_V . f(x, u, theta)``.

    ``f`` is affine in ``theta`` through ``G(x)`` (:meth:`Model.uncertainty_gain`),
    so this is the member of the set maximising ``(G(x)' grad_V) . theta``
    (:meth:`UncertaintySet.maximise`): for the plane, the speed bound matching
    the sign of ``grad_V . (-cos psi, sin psi)`` and the wind of full radius
    along ``(dV/dx, dV/dy)``.
    """
    gain = np.einsum("...kp,...k->...p", model.uncertainty_gain(x), grad_V)
    return model.uncertainty.maximise(gain)


def random_extreme_uncertainty(uncertainty, count: int, rng: np.random.Generator) -> np.ndarray:
    """``count`` random extreme points (count, p) of an uncertainty set
    (:meth:`UncertaintySet.extremes`)."""
    return uncertainty.extremes(rng, count)


@dataclass(frozen=True)
class _Schedule:
    """The funnel's fields interpolated at the RK4 stage times (every half step)."""

    t: np.ndarray
    x0: np.ndarray
    u0: np.ndarray
    K: np.ndarray
    S: np.ndarray
    rho: np.ndarray


def _schedule(funnel: Funnel, steps: int) -> _Schedule:
    times = np.linspace(funnel.t[0], funnel.t[-1], 2 * steps + 1)
    fields = [funnel.interpolate_at(name, times) for name in ("x0", "u0", "K", "S", "rho")]
    return _Schedule(times, *fields)


def _strategy_slices(samples: int) -> dict[str, slice]:
    base, extra = divmod(samples, len(STRATEGIES))
    slices, start = {}, 0
    for k, name in enumerate(STRATEGIES):
        stop = start + base + (1 if k < extra else 0)
        slices[name] = slice(start, stop)
        start = stop
    return slices


class _ClosedLoop:
    """The funnel's controller ``u0 - K xbar`` at the schedule's stage ``j``,
    clipped to the input limits, around the true dynamics; it records which
    trajectories were clipped this step and the largest ``|u|`` demanded."""

    def __init__(self, funnel: Funnel, model: Model, plan: _Schedule, samples: int):
        self.model, self.plan = model, plan
        self.angular = np.flatnonzero(funnel.angular)
        self.max_abs_input = np.zeros(funnel.u0.shape[1])
        self.saturated = np.zeros(samples, dtype=bool)  # this step, per trajectory

    def deviation(self, x: np.ndarray, j: int) -> np.ndarray:
        xbar = x - self.plan.x0[j]
        xbar[:, self.angular] = wrap_angle(xbar[:, self.angular])
        return xbar

    def f(self, x: np.ndarray, j: int, theta: np.ndarray) -> np.ndarray:
        model, plan = self.model, self.plan
        demand = plan.u0[j] - self.deviation(x, j) @ plan.K[j].T
        outside = (demand < model.input_min) | (demand > model.input_max)
        self.saturated[:] |= outside.any(axis=1)
        # fmax: a blown-up trajectory (NaN) has escaped already; it sets no input record.
        np.fmax(self.max_abs_input, np.fmax.reduce(np.abs(demand), axis=0),
                out=self.max_abs_input)
        return model.dynamics_array(x, model.saturate(demand), theta)


def verify_funnel(
    funnel: Funnel,
    model: Model,
    *,
    samples: int,
    seed: int | np.random.SeedSequence,
    dt: float = DEFAULT_DT,
) -> FunnelCheck:
    """Fly ``samples`` trajectories from the inlet boundary through the true dynamics.

    ``model`` supplies ``dynamics_array`` and the uncertainty bounds (speed in
    m/s, wind in m/s) the funnel must hold for; ``dt`` is the fixed RK4 step
    (s), shortened so that it divides the funnel's duration.  The controller is
    the funnel's continuous-time ``u = u0(t) - K(t) (x - x0(t))``, evaluated
    at every RK4 stage and clipped to ``model.input_min``/``input_max``.
    ``V <= rho`` is checked after every step.
    """
    if int(samples) < 1:
        raise ConfigError("samples", f"expected a positive integer, found {samples}")
    if not dt > 0.0:
        raise ConfigError("dt", f"expected a positive step in seconds, found {dt}")
    rng = np.random.default_rng(seed)
    samples = int(samples)
    # The 1e-9 keeps rounding in duration / dt from adding a step when dt divides it.
    steps = max(1, math.ceil(funnel.duration / dt - 1e-9))
    h = funnel.duration / steps
    plan = _schedule(funnel, steps)
    slices = _strategy_slices(samples)
    worst, switching = slices["worst_case"], slices["switching"]
    loop = _ClosedLoop(funnel, model, plan, samples)
    x = sample_boundary(funnel, samples, rng)
    initial = x.copy()
    theta = random_extreme_uncertainty(model.uncertainty, samples, rng)
    n_switch = switching.stop - switching.start
    rates = np.exp(rng.uniform(math.log(SWITCH_RATE_MIN), math.log(SWITCH_RATE_MAX), n_switch))
    switch_probability = -np.expm1(-rates * h)
    max_ratio = np.full(samples, -np.inf)
    first_escape = np.full(samples, np.nan)
    saturated_steps = np.zeros(samples, dtype=int)

    for k in range(steps + 1):
        j = 2 * k
        xbar = loop.deviation(x, j)
        Sxbar = xbar @ plan.S[j]
        if k > 0:  # at k = 0 the ratio is 1 by construction
            ratio = np.einsum("ni,ni->n", Sxbar, xbar) / plan.rho[j]
            ratio = np.where(np.isfinite(ratio), ratio, np.inf)  # a blown-up state has escaped
            np.maximum(max_ratio, ratio, out=max_ratio)
            escaped_now = (ratio > 1.0 + ESCAPE_SLACK) & np.isnan(first_escape)
            first_escape[escaped_now] = plan.t[j]
        if k == steps:
            break
        theta[worst] = worst_case_uncertainty(model, x[worst], 2.0 * Sxbar[worst])
        flips = np.flatnonzero(rng.random(n_switch) < switch_probability) + switching.start
        theta[flips] = random_extreme_uncertainty(model.uncertainty, len(flips), rng)
        loop.saturated[:] = False
        x = rk4_step(lambda y, stage: loop.f(y, j + stage, theta), x, h)
        saturated_steps += loop.saturated

    return _funnel_check(funnel, slices, max_ratio, first_escape, saturated_steps,
                         loop.max_abs_input, initial, h, steps)


def _funnel_check(funnel: Funnel, slices: dict, max_ratio, first_escape, saturated_steps,
                  max_abs_input, initial, h: float, steps: int) -> FunnelCheck:
    """The per-trajectory records of :func:`verify_funnel` summed up."""
    samples = len(max_ratio)
    escaped = max_ratio > 1.0 + ESCAPE_SLACK
    used = {name: s for name, s in slices.items() if s.stop > s.start}
    strategy_max = {name: float(max_ratio[s].max()) for name, s in used.items()}
    strategy_escapes = {name: int(escaped[s].sum()) for name, s in used.items()}
    worst_index = int(np.argmax(max_ratio))
    initial.setflags(write=False)
    return FunnelCheck(
        name=funnel.name,
        samples=samples,
        escapes=int(escaped.sum()),
        max_ratio=float(max_ratio[worst_index]),
        worst_strategy=max(strategy_max, key=strategy_max.get),
        first_escape_time=float(np.nanmin(first_escape)) if escaped.any() else math.nan,
        strategy_max_ratio=strategy_max,
        strategy_escapes=strategy_escapes,
        dt=h,
        steps=steps,
        saturated_steps=int(saturated_steps.sum()),
        saturated_samples=int(np.count_nonzero(saturated_steps)),
        max_abs_input=tuple(float(v) for v in max_abs_input),
        worst_initial_state=initial[worst_index],
    )


def verify_library(
    library: FunnelLibrary,
    *,
    samples: int,
    seed: int | np.random.SeedSequence,
    progress: Callable[[int, int, FunnelCheck], None] | None = None,
) -> list[FunnelCheck]:
    """Check every funnel of ``library`` with :func:`verify_funnel` (``samples`` each).

    Each funnel gets its own child of ``SeedSequence(seed)``, so a funnel's
    result does not depend on the others.  ``progress(index, total, check)``
    is called after each funnel.
    """
    model = model_for_library(library)
    base = seed if isinstance(seed, np.random.SeedSequence) else np.random.SeedSequence(seed)
    # Built by hand rather than with ``spawn``, which would mutate a caller's sequence.
    children = [
        np.random.SeedSequence(base.entropy, spawn_key=(*base.spawn_key, index))
        for index in range(len(library.funnels))
    ]
    checks = []
    for index, (funnel, child) in enumerate(zip(library.funnels, children)):
        check = verify_funnel(funnel, model, samples=samples, seed=child)
        checks.append(check)
        if progress is not None:
            progress(index, len(library.funnels), check)
    return checks
