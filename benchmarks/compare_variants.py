"""What the design choices of the sample-based sweep cost
(``configs/plane2d_riccati.yaml``, the paper's program): the library against
variants with the Taylor-only program and with the x-interval wind /
translation-only placement.  Prints a table; asserts nothing."""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from funnelkit.config.build import parse_config  # noqa: E402
from funnelkit.offline.build import build_library  # noqa: E402

BASE = (ROOT / "configs" / "plane2d_riccati.yaml").read_text()
VARIANTS = {
    "default (disc, remainder, shift-xy-heading)": BASE,
    "Taylor only (remainder: false)": BASE.replace("remainder: true", "remainder: false"),
    "x-interval wind, shift-xy": BASE.replace("wind_set: disc", "wind_set: x-interval").replace(
        "placement: shift-xy-heading", "placement: shift-xy"
    ),
}


def main() -> None:
    results = {}
    for label, text in VARIANTS.items():
        start = time.perf_counter()
        library, _ = build_library(parse_config(text), jobs=2)
        seconds = time.perf_counter() - start
        results[label] = library
        rhoT = np.array([f.rho[-1] for f in library.funnels])
        lateral = max(
            max(f.half_widths(i)[0] for i in range(len(f.t) // 2)) for f in library.funnels
        )
        print(f"{label}: {seconds:.1f} s, composable {int(library.composable.sum())}/"
              f"{library.composable.size}, funnels with a successor "
              f"{int(library.composable.any(axis=1).sum())}/{len(library.funnels)}, "
              f"verified {sum(f.verified for f in library.funnels)}, "
              f"largest x half-width in the first half {lateral:.3f} m")
        base = results[next(iter(VARIANTS))]
        ratio = rhoT / np.array([f.rho[-1] for f in base.funnels])
        print("  rho(T) / default rho(T): " + ", ".join(
            f"{f.name} {r:.3f}" for f, r in zip(library.funnels, ratio)))


if __name__ == "__main__":
    main()
