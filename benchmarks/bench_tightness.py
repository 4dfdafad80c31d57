"""Funnel tightness: how much larger each funnel of a library is than what the
true plane can reach.  Prints figures; asserts nothing.

    .venv/bin/python benchmarks/bench_tightness.py [LIB.h5 ...] [--samples 200] [--seed 0]

Funnel side.  The half-width of ``{xbar' S xbar <= rho}`` in a unit direction
``c`` is ``sqrt(rho c' S^-1 c)``.  The directions come from the model's path
frame at the nominal state: along-track (the nominal velocity), cross-track,
heading and yaw rate.  The outlet half-widths are taken at ``t = T``; the
shadow cross-track is the largest cross-track half-width of the x-y shadow
over the funnel's samples and a dense grid between them (``S`` and ``rho``
linearly interpolated, cross-track from the nominal heading of the moment).
The input demanded is the largest ``|u0 - K xbar|`` on the ellipsoid, the
maximum over the samples of ``|u0| + sqrt(rho K S^-1 K')``.

Reached side.  Trajectories of the true nonlinear dynamics (RK4, 1 ms steps,
the controller ``u0 - K xbar`` evaluated at every stage, the plant input
clipped at the library's limits) start where a placed funnel starts: zero
x, y and heading deviation, and a yaw-rate deviation on a grid across the
inlet's yaw-rate extent ``sqrt(rho0 / c' S0 c)``.  The uncertainty is held
over each step (zero-order hold) and chosen by one of four strategies:

``constant``   one random extreme (speed bound, wind on the disc's circle);
``switching``  random extremes, switched at Poisson times;
``greedy``     at every step the admissible ``(v, d)`` that maximises the
               rate of change of ``+-c' xbar`` (along- and cross-track at the
               outlet, cross-track of the moment); the disturbance does not
               drive heading and yaw rate directly, so greedy has no move there;
``adjoint``    the Pontryagin worst case of the closed loop linearised about
               the nominal: the costate ``lambda' = -(A - B K)' lambda`` runs
               backwards from ``lambda(tau) = +-c``, and at every step the
               ``(v, d)`` maximising ``lambda' G theta`` is applied, which
               maximises ``c' xbar(tau)`` exactly for the linear system.
               ``tau = T`` for the outlet directions, and a few interior
               times (cross-track) for the shadow.

Reached is the largest ``|c' xbar|`` over all trajectories, at ``T`` for the
outlet directions and over the whole flight for the shadow; the ratio is
funnel / reached (1 would be a funnel no larger than what the plane reaches).
The largest ``V / rho`` over all trajectories is printed as a sanity check:
above 1, a trajectory left its funnel.
"""

from __future__ import annotations

import argparse
import math
import shutil
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import funnelkit.library.io as libio  # noqa: E402
from funnelkit.core.arrays import wrap_angle  # noqa: E402
from funnelkit.core.errors import LibraryFormatError  # noqa: E402
from funnelkit.library.types import Funnel  # noqa: E402
from funnelkit.models import model_for_library  # noqa: E402
from funnelkit.models.base import Model  # noqa: E402
from funnelkit.offline.verify import (  # noqa: E402
    SWITCH_RATE_MAX,
    SWITCH_RATE_MIN,
    random_extreme_uncertainty,
    worst_case_uncertainty,
)

#: The measured directions, in the order of the table.
DIRECTIONS = ("along", "cross", "heading", "yaw rate")
ALONG, CROSS, HEADING, YAW_RATE = range(4)
#: ``Plane2D.path_frame`` columns are (cross-track, along-track, heading, yaw rate).
PATH_FRAME_COLUMNS = (1, 0, 2, 3)
#: Integration step (s).
DT = 1e-3
#: Input bound (rad/s^2) when the library does not carry one: the config's
#: ``trajectories.input_bound``.
DEFAULT_INPUT_BOUND = 20.0
#: Yaw-rate deviations at the start, across the inlet's extent.
YAW_RATE_STARTS = 5
#: Interior target times (fractions of the duration) of the adjoint shadow cases.
SHADOW_TARGETS = (1 / 6, 2 / 6, 3 / 6, 4 / 6, 5 / 6)
STRATEGIES = ("constant", "switching", "greedy", "adjoint")


def direction_rows(model: Model, x0: np.ndarray) -> np.ndarray:
    """Unit directions (..., 4, n) in ``DIRECTIONS`` order at nominal states ``x0 (..., n)``."""
    flat = np.reshape(x0, (-1, x0.shape[-1]))
    rows = np.stack([model.path_frame(x)[:, PATH_FRAME_COLUMNS].T for x in flat])
    return rows.reshape(x0.shape[:-1] + rows.shape[1:])


def half_width(S: np.ndarray, rho: np.ndarray, c: np.ndarray) -> np.ndarray:
    """``sqrt(rho c' S^-1 c)`` for ``S (..., n, n)``, ``rho (...)``, ``c (..., n)``."""
    Sinv_c = np.linalg.solve(S, c[..., None])[..., 0]
    return np.sqrt(rho * np.einsum("...i,...i->...", c, Sinv_c))


@dataclass(frozen=True)
class Schedule:
    """The funnel, its measuring directions and its linearised closed loop at
    the RK4 stage times (every half step ``h / 2``, ``2 steps + 1`` of them)."""

    h: float
    steps: int
    t: np.ndarray
    x0: np.ndarray
    u0: np.ndarray
    K: np.ndarray
    S: np.ndarray
    rho: np.ndarray
    rows: np.ndarray
    A_cl: np.ndarray


def build_schedule(funnel: Funnel, model: Model, dt: float = DT) -> Schedule:
    steps = max(1, math.ceil(funnel.duration / dt - 1e-9))
    t = np.linspace(funnel.t[0], funnel.t[-1], 2 * steps + 1)
    x0, u0, K = (funnel.interpolate_at(name, t) for name in ("x0", "u0", "K"))
    A_cl = []
    for x, u, gain in zip(x0, u0, K):
        A, B, _ = model.linearize(x, u)
        A_cl.append(A - B @ gain)
    return Schedule(
        h=funnel.duration / steps,
        steps=steps,
        t=t,
        x0=x0,
        u0=u0,
        K=K,
        S=funnel.interpolate_at("S", t),
        rho=funnel.interpolate_at("rho", t),
        rows=direction_rows(model, x0),
        A_cl=np.array(A_cl),
    )


@dataclass(frozen=True)
class FunnelSize:
    """Half-widths of a funnel (m, m, rad, rad/s) and the input it may demand (rad/s^2)."""

    outlet: np.ndarray
    shadow_cross: float
    input_demanded: float


def measure_funnel(funnel: Funnel, model: Model, plan: Schedule) -> FunnelSize:
    """Outlet and shadow half-widths and the input demanded (see the module docstring)."""
    outlet = half_width(funnel.S[-1], funnel.rho[-1], direction_rows(model, funnel.x0[-1]))
    at_samples = half_width(funnel.S, funnel.rho, direction_rows(model, funnel.x0)[:, CROSS])
    between = half_width(plan.S, plan.rho, plan.rows[:, CROSS])
    # Largest |u0 - K xbar| on the ellipsoid, input by input.
    KSinvK = np.einsum("nij,njk,nlk->nil", funnel.K, np.linalg.inv(funnel.S), funnel.K)
    spread = np.sqrt(funnel.rho[:, None] * np.diagonal(KSinvK, axis1=1, axis2=2))
    return FunnelSize(
        outlet=outlet,
        shadow_cross=float(max(at_samples.max(), between.max())),
        input_demanded=float((np.abs(funnel.u0) + spread).max()),
    )


def adjoint_costates(plan: Schedule, targets: list[tuple[int, np.ndarray]]) -> np.ndarray:
    """Costates (steps + 1, len(targets), n) at the steps, for targets ``(step, c)``.

    ``lambda(s) = Phi(tau, s)' c`` for ``s <= tau`` and 0 after, ``Phi`` the
    transition matrix of ``A - B K``: so ``c' xbar(tau)`` grows by
    ``lambda' G (theta - theta_nominal)`` per second of flight.  Integrated
    backwards with RK4 on the stage grid, each target injected at its step.
    """
    n = plan.A_cl.shape[-1]
    inject = np.zeros((plan.steps + 1, len(targets), n))
    for m, (step, c) in enumerate(targets):
        inject[step, m] = c
    lam = np.zeros((len(targets), n))
    costates = np.empty_like(inject)
    h = plan.h
    for k in range(plan.steps, -1, -1):
        lam = lam + inject[k]
        costates[k] = lam
        if k == 0:
            break
        j = 2 * k  # d lambda / d(-t) = A_cl' lambda, written for row vectors
        k1 = lam @ plan.A_cl[j]
        k2 = (lam + 0.5 * h * k1) @ plan.A_cl[j - 1]
        k3 = (lam + 0.5 * h * k2) @ plan.A_cl[j - 1]
        k4 = (lam + h * k3) @ plan.A_cl[j - 2]
        lam = lam + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    return costates


@dataclass(frozen=True)
class WorstCases:
    """Steering vectors (steps + 1, W, n) of the worst-case strategies.

    At step ``k`` trajectory ``w`` takes the ``theta`` maximising
    ``steer[k, w] . f(x, u, theta)``, ``f`` evaluated at the nominal state
    where ``about_nominal`` (adjoint) and at the actual state elsewhere (greedy).
    """

    steer: np.ndarray
    about_nominal: np.ndarray
    strategy: tuple[str, ...]


def worst_case_count() -> int:
    """Trajectories per funnel that :func:`plan_worst_cases` steers, over all starts:
    greedy along, cross and shadow, adjoint per outlet direction and shadow target,
    each with both signs."""
    return YAW_RATE_STARTS * 2 * (3 + len(DIRECTIONS) + len(SHADOW_TARGETS))


def plan_worst_cases(plan: Schedule) -> WorstCases:
    steps, rows = plan.steps, plan.rows[0::2]  # rows at the steps
    greedy = []
    for sign in (1.0, -1.0):
        greedy += [np.broadcast_to(sign * rows[-1, d], rows[:, d].shape) for d in (ALONG, CROSS)]
        greedy.append(sign * rows[:, CROSS])
    targets = [(steps, sign * rows[-1, d]) for d in range(len(DIRECTIONS)) for sign in (1, -1)]
    for fraction in SHADOW_TARGETS:
        k = round(fraction * steps)
        targets += [(k, sign * rows[k, CROSS]) for sign in (1, -1)]
    steer = np.concatenate([np.stack(greedy, axis=1), adjoint_costates(plan, targets)], axis=1)
    strategy = ("greedy",) * len(greedy) + ("adjoint",) * len(targets)
    return WorstCases(steer, np.array([s == "adjoint" for s in strategy]), strategy)


@dataclass(frozen=True)
class Reach:
    """What the simulations reached: ``outlet`` |c' xbar(T)| per direction,
    ``shadow_cross`` the largest cross-track deviation over the flight, the
    strategy that reached each, the largest input the controller asked for
    (before clipping, rad/s^2) and the largest ``V / rho`` after the start."""

    outlet: np.ndarray
    shadow_cross: float
    outlet_by: tuple[str, ...]
    shadow_by: str
    input_seen: float
    max_value_ratio: float
    trajectories: int


def simulate_reach(
    funnel: Funnel,
    model: Model,
    plan: Schedule,
    input_limits: tuple[np.ndarray, np.ndarray],
    *,
    samples: int,
    rng: np.random.Generator,
) -> Reach:
    """Fly ``samples`` trajectories per funnel (worst cases first, the rest
    random: half constant, half switching), all integrated together."""
    uncertainty, h, steps = model.uncertainty, plan.h, plan.steps
    worst = plan_worst_cases(plan)
    starts = YAW_RATE_STARTS
    n_worst = starts * len(worst.strategy)
    n_random = samples - n_worst
    if n_random < 2:
        raise ValueError(f"samples: expected at least {n_worst + 2}, found {samples}")
    n_constant = n_random // 2
    n_switch = n_random - n_constant
    strategy = np.array(
        list(worst.strategy) * starts + ["constant"] * n_constant + ["switching"] * n_switch
    )
    steer_of = np.tile(np.arange(len(worst.strategy)), starts)
    about_nominal = worst.about_nominal[steer_of]
    switching = slice(n_worst + n_constant, samples)

    # Zero x, y, heading deviation; yaw rate across the inlet's extent.
    yaw = plan.rows[0, YAW_RATE]
    extent = math.sqrt(funnel.rho[0] / (yaw @ funnel.S[0] @ yaw))
    grid = extent * np.linspace(-1.0, 1.0, starts)
    offsets = np.concatenate(
        [np.repeat(grid, len(worst.strategy)), rng.uniform(-extent, extent, n_random)]
    )
    x = funnel.x0[0] + offsets[:, None] * yaw

    theta = np.empty((samples, uncertainty.dim))
    theta[n_worst:] = random_extreme_uncertainty(uncertainty, n_random, rng)
    rates = np.exp(rng.uniform(math.log(SWITCH_RATE_MIN), math.log(SWITCH_RATE_MAX), n_switch))
    switch_probability = -np.expm1(-rates * h)
    angular = np.flatnonzero(funnel.angular)
    lo, hi = input_limits

    def deviation(x: np.ndarray, j: int) -> np.ndarray:
        xbar = x - plan.x0[j]
        xbar[:, angular] = wrap_angle(xbar[:, angular])
        return xbar

    def demand(x: np.ndarray, j: int) -> np.ndarray:
        return plan.u0[j] - deviation(x, j) @ plan.K[j].T

    def f(x: np.ndarray, j: int) -> np.ndarray:
        return model.dynamics_array(x, np.clip(demand(x, j), lo, hi), theta)

    shadow = np.zeros(samples)
    value_ratio = np.zeros(samples)
    input_seen = np.zeros(samples)
    for k in range(steps + 1):
        j = 2 * k
        xbar = deviation(x, j)
        np.maximum(shadow, np.abs(xbar @ plan.rows[j, CROSS]), out=shadow)
        if k > 0:  # the yaw-rate starts at +-extent sit on the boundary
            ratio = np.einsum("wi,ij,wj->w", xbar, plan.S[j], xbar) / plan.rho[j]
            np.maximum(value_ratio, ratio, out=value_ratio)
        if k == steps:
            break
        at = np.where(about_nominal[:, None], plan.x0[j], x[:n_worst])
        theta[:n_worst] = worst_case_uncertainty(model, at, worst.steer[k, steer_of])
        flips = np.flatnonzero(rng.random(n_switch) < switch_probability) + switching.start
        theta[flips] = random_extreme_uncertainty(uncertainty, len(flips), rng)
        np.maximum(input_seen, np.abs(demand(x, j)).max(axis=1), out=input_seen)
        k1 = f(x, j)
        k2 = f(x + 0.5 * h * k1, j + 1)
        k3 = f(x + 0.5 * h * k2, j + 1)
        k4 = f(x + h * k3, j + 2)
        x = x + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)

    outlet = np.abs(deviation(x, 2 * steps) @ plan.rows[-1].T)
    best = outlet.argmax(axis=0)
    return Reach(
        outlet=outlet.max(axis=0),
        shadow_cross=float(shadow.max()),
        outlet_by=tuple(str(strategy[w]) for w in best),
        shadow_by=str(strategy[shadow.argmax()]),
        input_seen=float(input_seen.max()),
        max_value_ratio=float(value_ratio.max()),
        trajectories=samples,
    )


def load_library(path):
    """Read a library; one of an older format version is read from an upgraded copy.

    The libraries built before the input limits were stored (format v1) are
    the "old shape" this benchmark compares against, so rather than refuse
    them, a temporary copy gets the current version number and the default
    limits +-DEFAULT_INPUT_BOUND, and the current reader validates it.
    """
    import h5py

    try:
        return libio.read_library(path)
    except LibraryFormatError:
        try:
            with h5py.File(path, "r") as h5:
                version = int(h5.attrs.get("format_version", -1))
        except OSError:
            raise LibraryFormatError(path, "not an HDF5 file (or truncated)") from None
        if not 0 < version < libio.FORMAT_VERSION:
            raise
    with tempfile.TemporaryDirectory() as folder:
        copy = Path(folder) / Path(path).name
        shutil.copyfile(path, copy)
        with h5py.File(copy, "r+") as h5:
            h5.attrs["format_version"] = libio.FORMAT_VERSION
            for key, limit in (
                ("input_min", -DEFAULT_INPUT_BOUND),
                ("input_max", DEFAULT_INPUT_BOUND),
            ):
                if key not in h5["model"].attrs:
                    h5["model"].attrs[key] = np.array([limit])
        print(
            f"{path}: format v{version}, read as v{libio.FORMAT_VERSION} with input "
            f"limits +-{DEFAULT_INPUT_BOUND:g}"
        )
        return libio.read_library(copy)


def library_input_limits(library) -> tuple[np.ndarray, np.ndarray]:
    """The plant's input limits: the library's, else +-DEFAULT_INPUT_BOUND."""
    hi = getattr(library, "input_max", None)
    lo = getattr(library, "input_min", None)
    hi = np.full(1, DEFAULT_INPUT_BOUND) if hi is None else np.asarray(hi, dtype=float)
    lo = -hi if lo is None else np.asarray(lo, dtype=float)
    return lo, hi


def cell(funnel_value: float, reached: float) -> str:
    ratio = funnel_value / reached if reached > 0.0 else math.inf
    return f"{funnel_value:.3g}/{reached:.3g} {ratio:.1f}x"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("libraries", nargs="*", default=[str(ROOT / "libraries" / "plane2d.h5")])
    parser.add_argument("--samples", type=int, default=200, help="trajectories per funnel")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    if args.samples < worst_case_count() + 2:
        parser.error(
            f"--samples {args.samples} is too few: the worst-case strategies alone "
            f"fly {worst_case_count()} trajectories per funnel; give at least "
            f"{worst_case_count() + 2}"
        )
    rng = np.random.default_rng(args.seed)
    columns = [*DIRECTIONS, "shadow cross"]
    header = (
        f"{'funnel':<9}"
        + "".join(f"{name:>22}" for name in columns)
        + f"{'input demanded/sim/limit':>28}"
    )
    for path in args.libraries:
        started = time.perf_counter()
        library = load_library(path)
        model = model_for_library(library)
        lo, hi = library_input_limits(library)
        limit = float(np.max(np.maximum(np.abs(lo), np.abs(hi))))
        params = library.parameters
        print(
            f"{path}: {len(library.funnels)} funnels, v in [{params['v_min']:g}, "
            f"{params['v_max']:g}] m/s, wind {params['wind_set']} of radius "
            f"{model.bounds.wind_radius:g} m/s, input limit {limit:g} rad/s^2, "
            f"{args.samples} trajectories per funnel"
        )
        print("  cells: funnel half-width / largest deviation reached, ratio (m, m, rad, rad/s, m)")
        print(header)
        largest = np.zeros(len(columns) + 1)
        value_ratio, found_by = 0.0, {name: 0 for name in STRATEGIES}
        for funnel in library.funnels:
            plan = build_schedule(funnel, model)
            size = measure_funnel(funnel, model, plan)
            reach = simulate_reach(funnel, model, plan, (lo, hi), samples=args.samples, rng=rng)
            sizes = [*size.outlet, size.shadow_cross]
            reached = [*reach.outlet, reach.shadow_cross]
            largest[:-1] = np.maximum(largest[:-1], np.divide(sizes, reached))
            largest[-1] = max(largest[-1], size.input_demanded / limit)
            value_ratio = max(value_ratio, reach.max_value_ratio)
            for name in (*reach.outlet_by, reach.shadow_by):
                found_by[name] += 1
            inputs = f"{size.input_demanded:.0f}/{reach.input_seen:.3g}/{limit:g}"
            print(
                f"{funnel.name:<9}"
                + "".join(f"{cell(a, b):>22}" for a, b in zip(sizes, reached))
                + f"{inputs:>28}"
            )
        print(
            "largest ratio: "
            + ", ".join(f"{name} {r:.1f}x" for name, r in zip(columns, largest[:-1]))
            + f"; input demanded {largest[-1]:.1f}x the limit"
        )
        print(
            "largest deviation found by: "
            + ", ".join(f"{name} {count}" for name, count in found_by.items())
            + f"; largest V/rho in any simulation {value_ratio:.3f} (above 1: escaped)"
        )
        print(f"  {time.perf_counter() - started:.1f} s")


if __name__ == "__main__":
    main()
