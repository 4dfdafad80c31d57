"""Benchmark: the planar quadrotor's library (libraries/quad2d.h5) and flights.

Prints figures, asserts nothing:
- per funnel, what the build spent (from the stored diagnostics), its
  samples, SDP solve times, outlet half-widths and input range;
- the Monte Carlo verification (``--samples`` per funnel): escapes, largest
  ``V/rho``, wall time;
- flights of both planners on the same forests (``--forests`` seeds, the
  library's stored forest and flight settings, ``--wind`` modes): goal and
  crash rates, and the replanning time in flight (median, p99).

    python benchmarks/bench_quad2d.py [--samples 1000] [--forests 10] [--wind random,right]
        [--density 0.06] [--horizon 1] [--preview 2] [--flights-only]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from funnelkit.config.flight import settings_from_config_text  # noqa: E402
from funnelkit.library.io import read_library  # noqa: E402
from funnelkit.models import model_for_library  # noqa: E402
from funnelkit.offline.verify import verify_library  # noqa: E402
from funnelkit.online.planning.funnels import FunnelGeometry  # noqa: E402
from funnelkit.online.simulation.simulate import Flight  # noqa: E402
from funnelkit.online.world.forest import generate_forest  # noqa: E402

CRASHES = ("collision", "left_forest")


def library_figures(library) -> None:
    names = library.state_names
    print(f"library: {len(library.funnels)} funnels, "
          f"{int(library.composable.sum())} of {len(library.funnels) ** 2} pairs composable "
          f"(inlet set {library.inlet_set})")
    total = 0.0
    for f in library.funnels:
        d = f.diagnostics
        seconds = float(d.get("seconds", np.nan))
        total += seconds
        solves = np.asarray(d.get("solve_time_s", []), float)
        hw = f.half_widths(len(f.t) - 1)
        lo, hi = f.input_range()
        print(f"  {f.name:<7s} {seconds:6.1f} s, {len(f.t):3d} samples, SDP "
              f"{np.mean(solves):.2f} s mean over {len(solves)}, outlet "
              + ", ".join(f"{n} {w:.3f}" for n, w in zip(names, hw))
              + f"; u in [{lo.min():.2f}, {hi.max():.2f}] N")
    print(f"  funnel time summed over funnels: {total:.0f} s")


def tightness_figures(library, samples: int = 300, dt: float = 1e-3) -> None:
    """Outlet half-width / the largest deviation reached at T, per coordinate.

    Trajectories of the true dynamics (explicit Euler, 1 ms) start on the inlet's boundary
    where a placed funnel starts (zero position deviation for the slice inlet set, anywhere
    for projection) and fly the funnel's
    controller (input clipped at the limits) under three disturbances: the
    Monte Carlo worst case (the member maximising dV/dt), a random extreme held,
    and random extremes switched every 0.1 s."""
    from funnelkit.offline.verify import random_extreme_uncertainty, worst_case_uncertainty

    model = model_for_library(library)
    rng = np.random.default_rng(0)
    names = library.state_names
    print(f"tightness (outlet half-width / largest deviation reached at T, {samples} "
          "trajectories per funnel):")
    for f in library.funnels:
        # Where a placed funnel can start: the inlet's slice at zero position
        # (inlet_set slice), or the whole inlet (projection: the placement puts the
        # state at the best position offset, a point of the inlet).
        free = ~model.shifted_coordinates(library.placement)
        if library.inlet_set == "projection":
            free = np.ones_like(free)
        A = f.S[0][np.ix_(free, free)] / f.rho[0]
        vals, vecs = np.linalg.eigh(A)
        u = rng.standard_normal((samples, int(free.sum())))
        u /= np.linalg.norm(u, axis=1, keepdims=True)
        x = np.repeat(f.x0[:1], samples, axis=0)
        x[:, free] += u @ ((vecs / np.sqrt(vals)) @ vecs.T)
        steps = int(np.ceil(f.duration / dt))
        h = f.duration / steps
        times = np.arange(steps + 1) * h  # the funnel, interpolated once per funnel
        x0s, u0s, Ks, Ss, rhos = (f.interpolate_at(key, times)
                                  for key in ("x0", "u0", "K", "S", "rho"))
        held = random_extreme_uncertainty(model.uncertainty, samples, rng)
        third = samples // 3
        worst = 0.0  # the largest V/rho after the start (where it is 1 by construction)
        for k in range(steps + 1):
            xbar = x - x0s[k]
            if k > 0:
                worst = max(worst, float(np.max(
                    np.einsum("ni,ij,nj->n", xbar, Ss[k], xbar) / rhos[k])))
            if k == steps:
                break
            theta = held.copy()
            theta[:third] = worst_case_uncertainty(model, x[:third], 2.0 * xbar[:third] @ Ss[k])
            if k % max(1, int(0.1 / h)) == 0:
                held[third:2 * third] = random_extreme_uncertainty(model.uncertainty, third, rng)
            demand = u0s[k] - xbar @ Ks[k].T
            x = x + h * model.dynamics_array(x, model.saturate(demand), theta)
        reached = np.max(np.abs(x - f.x0[-1]), axis=0)
        outlet = f.half_widths(len(f.t) - 1)
        print(f"  {f.name:<7s} " + ", ".join(
            f"{n} {o:.3f}/{r:.3f} ({o / r:.1f}x)" for n, o, r in zip(names, outlet, reached))
            + f"; largest V/rho {worst:.3f}")


def verify_figures(library, samples: int) -> None:
    start = time.perf_counter()
    checks = verify_library(library, samples=samples, seed=0)
    wall = time.perf_counter() - start
    escapes = sum(c.escapes for c in checks)
    worst = max(c.max_ratio for c in checks)
    print(f"verify: {samples} samples per funnel, {escapes} escapes, largest V/rho "
          f"{worst:.3f}, {wall:.1f} s")


def flight_figures(library, forests: int, winds, density=None, horizon=None,
                   preview=None) -> None:
    """Flights with the library's stored settings, or with the density, horizon
    or preview given instead."""
    import dataclasses

    forest_settings, flight_settings = settings_from_config_text(library.config_yaml)
    if density is not None:
        forest_settings = dataclasses.replace(forest_settings, density_per_m2=density)
    changes = {k: v for k, v in (("horizon", horizon), ("preview", preview)) if v is not None}
    flight_settings = dataclasses.replace(flight_settings, **changes)
    print(f"  density {forest_settings.density_per_m2:g} obstacles/m^2, horizon "
          f"{flight_settings.horizon}, preview {flight_settings.preview}")
    axis = model_for_library(library).progress_axis
    geometry = FunnelGeometry(library)  # derived once, shared by every flight
    woods = [generate_forest(forest_settings, seed, axis) for seed in range(forests)]
    for wind in winds:
        for planner in ("funnel", "nominal"):
            outcomes, replan, guaranteed, replans = [], [], 0, 0
            for seed, forest in enumerate(woods):
                log = Flight(library, forest, flight_settings, planner, wind, seed,
                             geometry=geometry).run()
                outcomes.append(log.outcome)
                replan.extend(log.replan_ms)
                guaranteed += log.plans_guaranteed
                replans += log.replans
            n = len(outcomes)
            goal = outcomes.count("goal") / n
            crash = sum(o in CRASHES for o in outcomes) / n
            refused = outcomes.count("no_safe_plan") / n
            ms = np.asarray(replan)
            print(f"  wind {wind:<11s} {planner:<7s}: goal {100 * goal:5.1f}%, crash "
                  f"{100 * crash:5.1f}%, no_safe_plan {100 * refused:5.1f}% of {n}; replan "
                  f"{np.median(ms):.2f} ms median, {np.percentile(ms, 99):.2f} ms p99; "
                  f"guaranteed plans {guaranteed} of {replans} replans")


def main() -> int:
    parser = argparse.ArgumentParser()
    parser.add_argument("--library", default=str(ROOT / "libraries" / "quad2d.h5"))
    parser.add_argument("--samples", type=int, default=1000)
    parser.add_argument("--forests", type=int, default=10)
    parser.add_argument("--wind", default="random,right,adversarial")
    parser.add_argument("--density", type=float, default=None, help="instead of the stored one")
    parser.add_argument("--horizon", type=int, default=None, help="instead of the stored one")
    parser.add_argument("--preview", type=int, default=None, help="instead of the stored one")
    parser.add_argument("--flights-only", action="store_true")
    args = parser.parse_args()
    library = read_library(args.library)
    if not args.flights_only:
        library_figures(library)
        tightness_figures(library)
        verify_figures(library, args.samples)
    print(f"flights: {args.forests} forests (seeds 0..{args.forests - 1}), both planners")
    flight_figures(library, args.forests, args.wind.split(","), args.density, args.horizon,
                   args.preview)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
