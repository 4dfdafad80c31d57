"""Evaluation throughput: flights per second with one process and with all
cores, on the default library, and the parallel speed-up.

    .venv/bin/python benchmarks/bench_evaluate.py [--forests 4] [--jobs N]

The same flights (both planners, random wind, the library's density) are
flown twice through ``run_evaluation`` (journal, summary and worker start-up
included), into temporary folders.
"""

from __future__ import annotations

import argparse
import os
import resource
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from funnelkit.core.executor import default_jobs  # noqa: E402
from funnelkit.online.experiment.evaluate import make_plan, run_evaluation  # noqa: E402


def _cpu() -> float:
    """CPU seconds of this process and its finished children (the pool's workers)."""
    own, kids = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(
        resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + kids.ru_utime + kids.ru_stime


def measure(plan, jobs: int) -> tuple[float, float, int]:
    """Wall seconds, CPU seconds and flights of one evaluation of ``plan``."""
    with tempfile.TemporaryDirectory() as folder:
        started, cpu = time.perf_counter(), _cpu()
        result = run_evaluation(plan, Path(folder) / "run", jobs=jobs)
        return time.perf_counter() - started, _cpu() - cpu, result.flown


def report(jobs: int, wall: float, cpu: float, n: int) -> None:
    print(f"  --jobs {jobs}: {wall:6.1f} s wall  {n / wall:6.2f} flights/s  "
          f"({cpu / n:.2f} CPU s per flight)")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--library", default=str(ROOT / "libraries" / "plane2d.h5"))
    parser.add_argument("--forests", type=int, default=4)
    parser.add_argument("--jobs", type=int, default=default_jobs(), help="the parallel run")
    args = parser.parse_args()
    plan = make_plan([args.library], None, args.forests, ["random"], ["funnel", "nominal"], 0)
    print(f"evaluate: {len(plan.jobs())} flights (funnel + nominal, random wind, "
          f"density {plan.densities[0]:g} /m^2, {args.forests} forests); load average "
          f"{os.getloadavg()[0]:.2f} on {os.cpu_count()} cores")
    serial, cpu, n = measure(plan, 1)
    report(1, serial, cpu, n)
    if args.jobs > 1:
        parallel, cpu, n = measure(plan, args.jobs)
        report(args.jobs, parallel, cpu, n)
        print(f"  speed-up {serial / parallel:.2f}x on {args.jobs} processes "
              f"(efficiency {serial / parallel / args.jobs:.0%}); a load average above 0 "
              "means other work shared the cores")
    else:
        print("  one core only: no parallel run")


if __name__ == "__main__":
    main()
