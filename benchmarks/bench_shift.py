"""Shifted funnels (sec. 6.2): what ``flight: {shift: true}`` adds, and costs.

    .venv/bin/python benchmarks/bench_shift.py [--forests 3] [--density 0.04]
    .venv/bin/python benchmarks/bench_shift.py --table DIR [DIR ...]

The first form flies the same seeded forests with the funnel planner, with and
without shifting (a copy of each library whose stored flight settings turn it
on, :mod:`shift_library`), beside the baseline, and prints goal and crash
counts and the replan time in flight (median, p99 over every replan of every
flight).  The second prints the same table from ``funnelkit evaluate``
folders (their ``results.csv``), e.g. the README's measurement.
"""

from __future__ import annotations

import argparse
import csv
import os
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

from shift_library import write_shift_copy  # noqa: E402

from funnelkit.online.experiment.evaluate import make_plan, run_evaluation  # noqa: E402


def shift_of(row: dict) -> str:
    return "shift" if row["library_path"].endswith("_shift.h5") else "-"


def replan_ms(value) -> np.ndarray:
    """A row's replan times (ms): a list (in memory) or ``a;b;c`` (results.csv)."""
    if isinstance(value, (list, tuple, np.ndarray)):
        return np.asarray(value, dtype=float)
    return np.array([float(v) for v in str(value).split(";") if v])


def table(rows) -> list[str]:
    """One line per library, density, planner and shift setting."""
    groups = {}
    for r in rows:
        key = (r["library"].removesuffix("_shift"), float(r["density"]), r["planner"],
               shift_of(r))
        groups.setdefault(key, []).append(r)
    out = ["| library | trees/m^2 | planner | shift | goal | crash | no_safe_plan | "
           "replan ms median | p99 |", "|---|---|---|---|---|---|---|---|---|"]
    for key in sorted(groups):
        g = groups[key]
        outcomes = [r["outcome"] for r in g]
        ms = np.concatenate([replan_ms(r["replan_ms"]) for r in g])
        med, p99 = (np.median(ms), np.percentile(ms, 99)) if len(ms) else (np.nan, np.nan)
        out.append(f"| {key[0]} | {key[1]:g} | {key[2]} | {key[3]} | "
                   f"{outcomes.count('goal')}/{len(g)} | {outcomes.count('collision')}/{len(g)} | "
                   f"{outcomes.count('no_safe_plan')}/{len(g)} | {med:.2f} | {p99:.2f} |")
    return out


def read_rows(folder: Path) -> list[dict]:
    with open(folder / "results.csv", newline="") as f:
        return list(csv.DictReader(f))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--library", default=str(ROOT / "libraries" / "plane2d_gusty.h5"))
    parser.add_argument("--forests", type=int, default=3)
    parser.add_argument("--density", type=float, default=0.04)
    parser.add_argument("--seed", type=int, default=11)
    parser.add_argument("--table", nargs="+", type=Path, help="evaluate folders to tabulate")
    args = parser.parse_args()
    if args.table:
        print("\n".join(table([r for d in args.table for r in read_rows(d)])))
        return
    with tempfile.TemporaryDirectory() as folder:
        copy = Path(folder) / (Path(args.library).stem + "_shift.h5")
        write_shift_copy(args.library, str(copy))
        rows = []
        for libraries, planners in (([args.library], ["funnel", "nominal"]), ([copy], ["funnel"])):
            plan = make_plan([str(p) for p in libraries], [args.density], args.forests,
                             ["random"], planners, args.seed)
            result = run_evaluation(plan, Path(folder) / f"run{len(rows)}", jobs=1)
            rows += [dict(r) for r in result.rows]
    print(f"shifted funnels: {Path(args.library).name}, {args.forests} forests at "
          f"{args.density:g} trees/m^2, random wind, seed {args.seed}; load average "
          f"{os.getloadavg()[0]:.2f} on {os.cpu_count()} cores")
    print("\n".join(table(rows)))


if __name__ == "__main__":
    main()
