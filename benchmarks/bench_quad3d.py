"""Benchmark: the 12-state quadrotor's library (libraries/quad3d.h5).

Prints figures, asserts nothing:
- per funnel, what the build spent (the stored diagnostics), its samples, the
  interval programs' solve times (wall, so inflated by other load on the
  machine), outlet half-widths and input range; the composability counts;
- the Monte Carlo verification (``--samples`` per funnel);
- tightness: outlet half-width / the largest deviation the true quadrotor
  reaches at T, per coordinate, from the inlet's boundary under the worst-case,
  held-extreme and switched-extreme disturbances of the 3-D ball (the same
  measure as ``bench_quad2d.py``).

With ``--build CONFIG`` the library is first rebuilt (``funnelkit build
--jobs 2``) and the wall time of the whole build printed.

    python benchmarks/bench_quad3d.py [--library libraries/quad3d.h5] [--samples 1000]
        [--tightness-samples 300] [--build configs/quad3d.yaml]
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

from bench_quad2d import library_figures, tightness_figures, verify_figures  # noqa: E402

from funnelkit.library.io import read_library  # noqa: E402


def build_figures(config: str) -> Path:
    out = Path(tempfile.mkdtemp()) / "quad3d.h5"
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    start = time.perf_counter()
    subprocess.run([sys.executable, "-m", "funnelkit", "build", config, "-o", str(out),
                    "--jobs", "2"], check=True, env=env, cwd=ROOT)
    print(f"build: {time.perf_counter() - start:.0f} s wall, --jobs 2 "
          f"(load average {os.getloadavg()[0]:.1f} at the end)")
    return out


def interval_figures(library) -> None:
    solves = np.concatenate([np.asarray(f.diagnostics.get("solve_time_s", []), float)
                             for f in library.funnels])
    seconds = sum(float(f.diagnostics.get("seconds", np.nan)) for f in library.funnels)
    print(f"interval programs: {solves.size}, wall per program median {np.median(solves):.2f} s, "
          f"mean {np.mean(solves):.2f} s, max {np.max(solves):.2f} s; funnel stages summed "
          f"{seconds:.0f} s")
    C = library.composable
    print(f"successors per funnel: min {int(C.sum(axis=1).min())}, "
          f"predecessors min {int(C.sum(axis=0).min())}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--library", default=str(ROOT / "libraries" / "quad3d.h5"))
    parser.add_argument("--samples", type=int, default=1000)
    parser.add_argument("--tightness-samples", type=int, default=300)
    parser.add_argument("--build", default=None, help="rebuild from this config first")
    args = parser.parse_args()
    path = build_figures(args.build) if args.build else Path(args.library)
    library = read_library(path)
    library_figures(library)
    interval_figures(library)
    verify_figures(library, args.samples)
    tightness_figures(library, samples=args.tightness_samples)


if __name__ == "__main__":
    main()
