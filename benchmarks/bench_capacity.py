"""Library capacity (sec. 6.4) beside both planners' online goal rates on the
same forests, and what the capacity search costs.

    .venv/bin/python benchmarks/bench_capacity.py [--library plane2d] [--forests 4]
        [--density 0.02,0.04,0.06] [--wind random] [--seed 5] [--jobs 1]

Forest ``k`` of a density is ``funnelkit evaluate``'s forest ``k`` with the same
``--seed`` (5 by default: forests the tests do not use), flown through
``run_evaluation`` into a temporary folder.  The same figures come from

    funnelkit capacity LIB --density D --forests N --wind W --seed S --out DIR
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from funnelkit.library.shipped import resolve_library  # noqa: E402
from funnelkit.online.experiment.capacity import SearchBound  # noqa: E402
from funnelkit.online.experiment.capacity_runs import (  # noqa: E402
    PLANNERS,
    run_capacity,
    summarize_capacity,
)
from funnelkit.online.experiment.evaluate import make_plan, run_evaluation  # noqa: E402


def _rate(rate) -> str:
    if rate is None:
        return "-"
    return f"{rate.count}/{rate.n} [{100 * rate.lo:.0f}, {100 * rate.hi:.0f}]%"


def crashes(row) -> str:
    """Collisions or walls of (funnel, baseline)."""
    return ", ".join(str(row.crash[p].count) for p in PLANNERS if p in row.crash) or "-"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--library", default="plane2d")
    parser.add_argument("--forests", type=int, default=4)
    parser.add_argument("--density", default="0.02,0.04,0.06")
    parser.add_argument("--wind", default="random")
    parser.add_argument("--seed", type=int, default=5)
    parser.add_argument("--jobs", type=int, default=1)
    args = parser.parse_args()
    library = resolve_library(Path(args.library))
    densities = [float(d) for d in args.density.split(",")]
    plan = make_plan([library], densities, args.forests, [args.wind], PLANNERS, args.seed)
    print(f"capacity: {library.name}, densities {args.density} /m^2, {args.forests} forests "
          f"each, seed {args.seed}, wind {args.wind}; load average {os.getloadavg()[0]:.2f} on "
          f"{os.cpu_count()} cores")
    bound = SearchBound()
    started = time.perf_counter()
    verdicts = run_capacity(plan, bound)
    searched = time.perf_counter() - started
    with tempfile.TemporaryDirectory() as folder:
        started = time.perf_counter()
        rows = run_evaluation(plan, Path(folder) / "eval", jobs=args.jobs).rows
        flown = time.perf_counter() - started
    print(f"  bound: {bound.nodes} expansions, depth {bound.depth}, cells {bound.cell_m} m / "
          f"{bound.cell_deg} deg")
    print(f"  {'density':>8}  {'capacity':>16}  {'funnel: goal':>16}  {'baseline: goal':>16}  "
          f"{'crashes':>9}  {'bound hit':>9}  {'pruned':>6}  {'search s (median / max)':>24}")
    for row in summarize_capacity(verdicts, rows):
        times = [v.result.seconds for v in verdicts if v.density == row.density]
        print(f"  {row.density:8g}  {_rate(row.capacity):>16}  "
              f"{_rate(row.goal.get('funnel')):>16}  {_rate(row.goal.get('nominal')):>16}  "
              f"{crashes(row):>9}  {row.bound_hits:>9}  {row.merged_forests:>6}  "
              f"{statistics.median(times):11.3f} / {max(times):.3f}")
    print(f"  searches {searched:.1f} s in all ({len(verdicts)} forests), flights {flown:.1f} s "
          f"({len(rows)} flights, --jobs {args.jobs}); every chain re-checked: "
          f"{all(v.valid for v in verdicts)}")


if __name__ == "__main__":
    main()
