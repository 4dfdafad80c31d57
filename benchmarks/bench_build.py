"""Benchmark: wall time of building the default library, per stage and per
funnel, and of the Monte Carlo verification.  Prints figures; asserts nothing."""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from funnelkit.config.build import load_config  # noqa: E402
from funnelkit.library.io import read_library, write_library  # noqa: E402
from funnelkit.offline.build import build_library  # noqa: E402
from funnelkit.offline.verify import verify_library  # noqa: E402


def main() -> None:
    config = load_config(ROOT / "configs" / "plane2d.yaml")
    start = time.perf_counter()
    library, timings = build_library(config, jobs=2)
    total = time.perf_counter() - start
    print(f"build, default library ({len(library.funnels)} funnels, --jobs 2): {total:.1f} s wall")
    for stage in ("trajectory", "controller", "funnel"):
        print(f"  {stage:<14s} {timings[stage]:7.2f} s summed over funnels")
    print(f"  composability  {timings['composability']:7.2f} s")
    for f in library.funnels:
        x, y, psi, _ = f.half_widths(len(f.t) - 1)
        print(
            f"  {f.name:<10s} {f.diagnostics['seconds']:5.1f} s  {len(f.t):4d} samples  "
            f"outlet x/y/psi {x:.3f} m / {y:.3f} m / {psi:.3f} rad  verified={f.verified}"
        )
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "lib.h5"
        write_library(library, path)
        library = read_library(path)
    start = time.perf_counter()
    checks = verify_library(library, samples=1000, seed=0)
    print(
        f"verify, 1000 samples per funnel: {time.perf_counter() - start:.1f} s, "
        f"escapes {sum(c.escapes for c in checks)}, "
        f"largest V/rho {max(c.max_ratio for c in checks):.4f}"
    )


if __name__ == "__main__":
    main()
