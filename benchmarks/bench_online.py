"""Benchmark: what a replan costs a flight, for both planners.  Prints figures;
asserts nothing.

Each forest is flown as ``evaluate`` flies it (the library's own flight
settings, walls, random wind, one process), and every replan the flight
makes is timed where it happens: that is what ``plan_time_ms`` in
``metrics.json`` reports.  The funnel planner's replans are then replayed
from their recorded states and known trees, in the same process, once with
the garbage collector on and once with it off, to show how much of a
flight's latency is the replan itself and how much the flight around it
(cold caches after the simulation steps, garbage-collector pauses).
"""

from __future__ import annotations

import argparse
import gc
import os
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from funnelkit.online.experiment.runner import flight_seeds, load_library  # noqa: E402
from funnelkit.online.simulation.simulate import Flight  # noqa: E402
from funnelkit.online.world.forest import generate_forest  # noqa: E402


def fly(library, forest_settings, flight_settings, planner, seeds, record=False):
    """In-flight replan times (ms) of one flight per seed, and (``record``) the
    replans' inputs."""
    times, cases = [], []
    for k in seeds:
        forest_seed, wind_seed = flight_seeds(0, k)
        flight = Flight(
            library, generate_forest(forest_settings, forest_seed), flight_settings, planner,
            "random", wind_seed,
        )
        if record:
            replan = flight.planner.replan

            def spy(x, trees, replan=replan):
                cases.append((np.array(x, copy=True), trees))
                return replan(x, trees)

            flight.planner.replan = spy
        log = flight.run()
        times += log.replan_ms
    return np.array(times), cases


def replay(planner, cases, collect: bool) -> np.ndarray:
    times = []
    if not collect:
        gc.disable()
    try:
        for x, trees in cases:
            start = time.perf_counter()
            planner.replan(x, trees)
            times.append(time.perf_counter() - start)
    finally:
        gc.enable()
    return 1e3 * np.array(times)


def line(label: str, ms: np.ndarray) -> str:
    return (
        f"  {label:<34s} median {np.median(ms):6.2f} ms   p99 {np.percentile(ms, 99):6.2f} ms"
        f"   max {ms.max():6.2f} ms   ({len(ms)} replans)"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--library", default=str(ROOT / "libraries" / "plane2d.h5"))
    parser.add_argument("--flights", type=int, default=8)
    parser.add_argument("--density", default="0.006,0.04")
    args = parser.parse_args()
    loaded = load_library(args.library)
    library, flight_settings = loaded.library, loaded.flight_settings
    from funnelkit.config.flight import settings_from_config_text

    forest_defaults, _ = settings_from_config_text(library.config_yaml)
    s = flight_settings
    print(
        f"online replan latency, as flights pay it: {len(library.funnels)} funnels, "
        f"horizon {s.horizon} + preview {s.preview}, look-ahead {s.look_ahead}, "
        f"improve every {s.improve_every_s:g} s, {args.flights} flights per density, "
        f"random wind, walls, {os.cpu_count()} cores"
    )
    seeds = range(args.flights)
    for density in (float(d) for d in args.density.split(",")):
        forest_settings = replace(forest_defaults, density_per_m2=density)
        print(f"density {density:g} trees/m^2")
        funnel_ms, cases = fly(library, forest_settings, s, "funnel", seeds, record=True)
        nominal_ms, _ = fly(library, forest_settings, s, "nominal", seeds)
        print(line("funnel planner, in flight", funnel_ms))
        print(line("nominal baseline, in flight", nominal_ms))
        planner = Flight(
            library, generate_forest(forest_settings, 0), s, "funnel", "random", 0
        ).planner
        planner.replan(*cases[0])  # warm up (OSQP set-up, caches)
        print(line("funnel, replayed (gc on)", replay(planner, cases, collect=True)))
        print(line("funnel, replayed (gc off)", replay(planner, cases, collect=False)))
        ratio = np.median(nominal_ms) / np.median(funnel_ms)
        print(f"  baseline / funnel planner, median: {ratio:.1f}x")


if __name__ == "__main__":
    main()
