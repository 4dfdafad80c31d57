"""Benchmark: latency of a full replan (ReplanFunnels over all sequences) with
the default library at the default forest density.  Prints figures; asserts
nothing.

The states are the ones real flights replan from: each seed's forest is flown
once (funnel planner, random wind), every replan's state and known trees are
recorded, then each recorded replan is timed again ``--repeat`` times.
"""

from __future__ import annotations

import argparse
import gc
import os
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from funnelkit.libio import read_library  # noqa: E402
from funnelkit.online.collision import CollisionChecker  # noqa: E402
from funnelkit.online.forest import generate_forest  # noqa: E402
from funnelkit.online.planner import FunnelPlanner  # noqa: E402
from funnelkit.online.sections import library_sections  # noqa: E402
from funnelkit.online.settings import settings_from_config_text  # noqa: E402
from funnelkit.online.simulate import Flight  # noqa: E402


def recorded_replans(library, forest_settings, flight_settings, seeds):
    cases = []
    for seed in seeds:
        flight = Flight(
            library,
            generate_forest(forest_settings, seed),
            flight_settings,
            "funnel",
            "random",
            seed,
        )
        replan = flight.planner.replan

        def spy(x, trees, replan=replan):
            cases.append((np.array(x, copy=True), trees))
            return replan(x, trees)

        flight.planner.replan = spy
        flight.run()
    return cases


def time_replans(planner, cases, repeat):
    planner.replan(*cases[0])  # warm up (OSQP set-up, caches)
    times, sequences, acceptable = [], [], []
    gc.disable()
    try:
        for _ in range(repeat):
            for x, trees in cases:
                start = time.perf_counter()
                result = planner.replan(x, trees)
                times.append(time.perf_counter() - start)
                sequences.append(result.sequences)
                acceptable.append(result.acceptable)
    finally:
        gc.enable()
    return 1e3 * np.array(times), np.mean(sequences), np.mean(acceptable)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--library", default=str(ROOT / "libraries" / "plane2d.h5"))
    parser.add_argument("--seeds", type=int, default=10)
    parser.add_argument("--repeat", type=int, default=5)
    args = parser.parse_args()
    library = read_library(args.library)
    forest_settings, flight_settings = settings_from_config_text(library.config_yaml)
    cases = recorded_replans(library, forest_settings, flight_settings, range(args.seeds))
    trees = np.mean([len(t) for _, t in cases])
    sections = library_sections(library)
    print(
        f"online replan latency: {len(library.funnels)} funnels, "
        f"horizon {flight_settings.horizon}, "
        f"density {forest_settings.density_per_m2} trees/m^2, {len(cases)} recorded replans "
        f"from {args.seeds} flights x {args.repeat} repeats, {trees:.1f} known trees on average, "
        f"{os.cpu_count()} cores"
    )
    for objective, mode in (("progress", "prune"), ("margin", "prune"), ("progress", "qp")):
        checker = CollisionChecker(sections, mode=mode)
        planner = FunnelPlanner(
            library,
            sections,
            checker,
            flight_settings.horizon,
            objective,
            flight_settings.margin_cap,
            flight_settings.look_ahead,
        )
        ms, sequences, acceptable = time_replans(planner, cases, args.repeat)
        qps = checker.stats.qps / max(1, len(ms) + 1)
        label = f"objective {objective}, check {mode}"
        print(
            f"  full replan, {label:<28s} median {np.median(ms):6.2f} ms   "
            f"p99 {np.percentile(ms, 99):6.2f} ms   max {ms.max():6.2f} ms   "
            f"({sequences:.0f} sequences, {acceptable:.0f} acceptable, {qps:.1f} QPs per replan)"
        )


if __name__ == "__main__":
    main()
