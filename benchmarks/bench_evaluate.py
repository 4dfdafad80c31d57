"""Evaluation throughput: flights per second with one process and with all
cores, on the default library, and the parallel speed-up.

    .venv/bin/python benchmarks/bench_evaluate.py [--forests 4] [--jobs N]

The same flights (both planners, random wind, the library's density) are
flown twice through ``run_evaluation`` (journal, summary and worker start-up
included), into temporary folders.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from funnelkit.executor import default_jobs  # noqa: E402
from funnelkit.online.evaluate import make_plan, run_evaluation  # noqa: E402


def measure(plan, jobs: int) -> tuple[float, int]:
    with tempfile.TemporaryDirectory() as folder:
        started = time.perf_counter()
        result = run_evaluation(plan, Path(folder) / "run", jobs=jobs)
        return time.perf_counter() - started, result.flown


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--library", default=str(ROOT / "libraries" / "plane2d.h5"))
    parser.add_argument("--forests", type=int, default=4)
    parser.add_argument("--jobs", type=int, default=default_jobs(), help="the parallel run")
    args = parser.parse_args()
    plan = make_plan([args.library], None, args.forests, ["random"], ["funnel", "nominal"], 0)
    print(f"evaluate: {len(plan.jobs())} flights (funnel + nominal, random wind, "
          f"density {plan.densities[0]:g} /m^2, {args.forests} forests)")
    serial, n = measure(plan, 1)
    print(f"  --jobs 1: {serial:6.1f} s  {n / serial:6.2f} flights/s")
    if args.jobs > 1:
        parallel, n = measure(plan, args.jobs)
        print(f"  --jobs {args.jobs}: {parallel:6.1f} s  {n / parallel:6.2f} flights/s")
        print(f"  speed-up {serial / parallel:.2f}x on {args.jobs} processes "
              f"(efficiency {serial / parallel / args.jobs:.0%})")
    else:
        print("  one core only: no parallel run")


if __name__ == "__main__":
    main()
