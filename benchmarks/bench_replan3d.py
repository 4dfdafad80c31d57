"""Benchmark: replanning latency of 3-D flights, as the flight pays it.  Prints
figures; asserts nothing (STYLE 12).

Flies the seeded 3-D forests that ``funnelkit evaluate --forests N`` flies
(``flight_seeds(0, k)``, the library's own ``forest:`` and ``flight:``
settings, default density) with the funnel planner, in one process, and
prints the median and p99 of every replan's wall time (``plan_time_ms`` of
``metrics.json``), with each flight's outcome and a digest of its log (so two
versions of the code can be compared flight by flight: ``--jsonl``).

    python benchmarks/bench_replan3d.py [--library trim3d.h5 ...] [--forests 8]
        [--wind random] [--planner funnel] [--jsonl out.jsonl] [--profile out.prof]
        [--one-at-a-time]

Without ``--library`` it builds the hand-made trim library
(``benchmarks/quad3d_trim_library.py``) into a temporary file and flies it and
``libraries/quad3d.h5`` (whose stored flight settings, ``horizon: 2``, find no
plan at the start: it is flown with ``horizon: 1, look_ahead: nominal``, as the
README says).
"""

from __future__ import annotations

import argparse
import cProfile
import dataclasses
import hashlib
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from funnelkit.config.flight import settings_from_config_text  # noqa: E402
from funnelkit.library.io import read_library  # noqa: E402
from funnelkit.online.experiment.runner import flight_seeds  # noqa: E402
from funnelkit.online.planning.funnels import FunnelGeometry  # noqa: E402
from funnelkit.online.simulation.simulate import Flight  # noqa: E402
from funnelkit.online.world.forest3d import generate_any_forest  # noqa: E402

#: The shipped quad3d library flies one funnel at a time (README "Known limits").
ONE_AT_A_TIME = {"horizon": 1, "look_ahead": "nominal"}


def digest(log) -> str:
    numbers = np.array([[v for v in row if not isinstance(v, str)] for row in log.rows])
    names = " ".join(v for row in log.rows for v in row if isinstance(v, str))
    return hashlib.sha256(numbers.tobytes() + names.encode()).hexdigest()[:16]


def fly_library(path: Path, forests: int, wind: str, planner: str, flight_override=None):
    """One record per flight: key, outcome, time, replan times (ms), digest."""
    library = read_library(path)
    forest_settings, flight_settings = settings_from_config_text(library.config_yaml)
    if flight_override:
        flight_settings = dataclasses.replace(flight_settings, **flight_override)
    geometry = FunnelGeometry(library)
    records = []
    for k in range(forests):
        forest_seed, wind_seed = flight_seeds(0, k)
        forest = generate_any_forest(forest_settings, forest_seed, 0)
        flight = Flight(library, forest, flight_settings, planner, wind, wind_seed,
                        geometry=geometry)
        cpu = []
        if planner == "funnel":
            flight.planner.replan = _cpu_timed(flight.planner.replan, cpu)
        log = flight.run()
        records.append({"key": f"{path.name} {wind} {planner} {k}", "outcome": log.outcome,
                        "time": log.time, "obstacles": len(forest),
                        "replan_ms": [float(v) for v in log.replan_ms], "cpu_ms": cpu,
                        "digest": digest(log)})
    return records


def _cpu_timed(replan, out: list):
    """``replan`` that also appends its CPU time (ms, this thread) to ``out``: on a
    shared machine the wall time includes waiting for a core."""

    def timed(x, trees):
        start = time.thread_time()
        result = replan(x, trees)
        out.append(1e3 * (time.thread_time() - start))
        return result

    return timed


def print_figures(label: str, records) -> None:
    ms = np.concatenate([r["replan_ms"] for r in records]) if records else np.zeros(0)
    outcomes = {}
    for r in records:
        outcomes[r["outcome"]] = outcomes.get(r["outcome"], 0) + 1
    if not len(ms):
        print(f"{label}: no replans; outcomes {outcomes}")
        return
    print(f"{label}: replan median {np.median(ms):.2f} ms, p99 {np.percentile(ms, 99):.2f} ms, "
          f"max {ms.max():.2f} ms over {len(ms)} replans in {len(records)} flights; "
          f"outcomes {outcomes}")
    cpu = np.concatenate([r["cpu_ms"] for r in records])
    if len(cpu):
        print(f"  CPU time per replan (this thread): median {np.median(cpu):.2f} ms, "
              f"p99 {np.percentile(cpu, 99):.2f} ms, max {cpu.max():.2f} ms")


def trim_library() -> Path:
    out = Path(tempfile.mkdtemp()) / "trim3d.h5"
    subprocess.run([sys.executable, str(ROOT / "benchmarks" / "quad3d_trim_library.py"),
                    str(out)], check=True, stdout=subprocess.DEVNULL)
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--library", action="append", type=Path)
    parser.add_argument("--forests", type=int, default=8)
    parser.add_argument("--wind", default="random")
    parser.add_argument("--planner", default="funnel")
    parser.add_argument("--jsonl", type=Path)
    parser.add_argument("--profile", type=Path)
    parser.add_argument("--one-at-a-time", action="store_true",
                        help="fly --library with horizon 1 and the nominal look-ahead")
    args = parser.parse_args()
    given = ONE_AT_A_TIME if args.one_at_a_time else None
    runs = ([(p, given) for p in args.library] if args.library else
            [(trim_library(), None), (ROOT / "libraries" / "quad3d.h5", ONE_AT_A_TIME)])
    profile = cProfile.Profile() if args.profile else None
    everything = []
    for path, override in runs:
        start = time.perf_counter()
        if profile:
            profile.enable()
        records = fly_library(path, args.forests, args.wind, args.planner, override)
        if profile:
            profile.disable()
        label = f"{path.name} ({args.planner}, wind {args.wind}, {args.forests} forests" + (
            ", horizon 1 + nominal look-ahead)" if override else ")")
        print_figures(label, records)
        print(f"  flights took {time.perf_counter() - start:.1f} s wall")
        everything += records
    if args.jsonl:
        args.jsonl.write_text("".join(json.dumps(r) + "\n" for r in everything))
    if profile:
        profile.dump_stats(str(args.profile))


if __name__ == "__main__":
    main()
