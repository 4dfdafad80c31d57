"""Part 6 of issue 9: the plane's results are unchanged by the model refactor.

1. Rebuild ``configs/plane2d.yaml`` and compare every funnel's ``rho``, ``S``
   and time grid with the shipped ``libraries/plane2d.h5`` (built before it).
2. Re-fly flights of the n = 50 evaluation (``runs/issue8/results.csv``,
   written before the refactor) and compare each outcome and flight time.

    python benchmarks/check_plane_unchanged.py [--flights 24] [--rebuilt PATH]
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


def compare_libraries(shipped_path, rebuilt_path) -> float:
    from funnelkit.library.io import read_library

    old, new = read_library(shipped_path), read_library(rebuilt_path)
    assert old.names == new.names, (old.names, new.names)
    worst = 0.0
    for a, b in zip(old.funnels, new.funnels):
        same_grid = a.t.shape == b.t.shape and np.allclose(a.t, b.t, rtol=0, atol=1e-9)
        if not same_grid:
            print(f"  {a.name}: time grid differs ({len(a.t)} vs {len(b.t)} samples)")
            worst = np.inf
            continue
        d_rho = float(np.max(np.abs(a.rho - b.rho)))
        # S relative to its size at each sample, and the half-widths it gives.
        d_S = float(np.max(np.abs(a.S - b.S).max(axis=(1, 2)) / np.abs(a.S).max(axis=(1, 2))))
        hw = [np.sqrt(np.diagonal(np.linalg.inv(f.S), axis1=1, axis2=2) * f.rho[:, None])
              for f in (a, b)]
        d_hw = float(np.max(np.abs(hw[0] - hw[1]) / hw[0]))
        worst = max(worst, d_rho, d_S)
        print(f"  {a.name}: max |rho - rho'| = {d_rho:.2e}, max |S - S'| / max |S| = {d_S:.2e},"
              f" half-widths {d_hw:.2e} (relative)")
    same = bool(np.array_equal(old.composable, new.composable))
    print(f"  composability relation identical: {same}")
    return worst if same else np.inf


def refly(results_csv, count: int, library_path) -> tuple[int, int]:
    """Fly again ``count`` flights of ``results_csv`` that flew the very file
    ``library_path`` (matched by its SHA-256, not by name)."""
    from funnelkit.config.flight import settings_from_config_text
    from funnelkit.library.io import file_sha256, read_library
    from funnelkit.online.planning.funnels import FunnelGeometry
    from funnelkit.online.simulation.simulate import Flight
    from funnelkit.online.world.forest import generate_forest

    if not Path(results_csv).exists():
        raise SystemExit(f"error: {results_csv} not found: run the issue-8 evaluation first "
                         "(README, 'What the guarantee costs and buys')")
    sha = file_sha256(library_path)
    rows = [r for r in csv.DictReader(open(results_csv)) if r["library_sha256"] == sha]
    if not rows:
        raise SystemExit(f"error: no flight of {results_csv} flew {library_path} (sha256 {sha})")
    rng = np.random.default_rng(0)
    picks = [rows[i] for i in rng.choice(len(rows), size=min(count, len(rows)), replace=False)]
    library = read_library(library_path)
    forest_settings, flight_settings = settings_from_config_text(library.config_yaml)
    geometry = FunnelGeometry(library)
    same = 0
    for r in picks:
        settings = dataclasses.replace(forest_settings, density_per_m2=float(r["density"]))
        forest = generate_forest(settings, int(r["forest_seed"]))
        log = Flight(library, forest, flight_settings, r["planner"], r["wind"],
                     int(r["wind_seed"]), geometry=geometry).run()
        match = log.outcome == r["outcome"] and abs(log.time - float(r["sim_time_s"])) < 1e-6
        same += match
        print(f"  {r['planner']:7s} {r['wind']:11s} density {r['density']:5s} forest "
              f"{r['forest']:>3s}: {r['outcome']:>12s} at {float(r['sim_time_s']):7.3f} s, now "
              f"{log.outcome:>12s} at {log.time:7.3f} s {'same' if match else 'DIFFERENT'}")
    return same, len(picks)


def main() -> int:
    parser = argparse.ArgumentParser()
    parser.add_argument("--flights", type=int, default=24)
    parser.add_argument("--rebuilt", default=None, help="a rebuilt plane2d.h5 (else built now)")
    parser.add_argument("--shipped", default=str(ROOT / "libraries/plane2d.h5"),
                        help="the library to compare with")
    args = parser.parse_args()
    rebuilt = args.rebuilt
    if rebuilt is None:
        from funnelkit.api import build

        rebuilt = "/tmp/plane2d_rebuilt.h5"
        started = time.perf_counter()
        build(str(ROOT / "configs/plane2d.yaml"), rebuilt, jobs=2, force=True)
        print(f"rebuilt in {time.perf_counter() - started:.0f} s")
    print("1. rebuilt library against the shipped one")
    worst = compare_libraries(args.shipped, rebuilt)
    print(f"   largest difference {worst:.2e} (target <= 1e-6)")
    print("2. flights of runs/issue8 flown again")
    same, total = refly(ROOT / "runs/issue8/results.csv", args.flights, args.shipped)
    print(f"   {same} of {total} flights give the same outcome and flight time")
    return 0 if worst <= 1e-6 and same == total else 1


if __name__ == "__main__":
    raise SystemExit(main())
