"""A flight's cost against the size of its forest: the default library through
forest seed42, alone and with N extra trees far off the path (x from 200 to
2,000 m), timing the forest's construction (validation, padded arrays, grid)
and the flight (sensing, clearance, planning) separately.

    .venv/bin/python benchmarks/bench_forest_size.py [--extra 100000]

The flight should take about the same time with and without the extra trees
(issue 10): the sensor and the clearance check ask the forest's grid for the
trees near the plane.  Building the forest is linear in its size.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from funnelkit.config.flight import settings_from_config_text  # noqa: E402
from funnelkit.library.io import read_library  # noqa: E402
from funnelkit.online.simulation.simulate import Flight  # noqa: E402
from funnelkit.online.world.forest import Forest, generate_forest  # noqa: E402


def far_trees(forest: Forest, count: int) -> list:
    rng = np.random.default_rng(1)
    centres = np.stack([rng.uniform(200.0, 2000.0, count),
                        rng.uniform(0.0, forest.bounds[3], count)], axis=1)
    angle = np.linspace(0.0, 2.0 * np.pi, 6, endpoint=False)
    hexagon = 0.7 * np.stack([np.cos(angle), np.sin(angle)], axis=1)
    return [c + hexagon for c in centres]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--extra", type=int, default=100_000)
    args = parser.parse_args()
    library = read_library(ROOT / "libraries" / "plane2d.h5")
    forest_settings, flight_settings = settings_from_config_text(library.config_yaml)
    base = generate_forest(forest_settings, 42)
    extra = far_trees(base, args.extra)
    print(f"{'trees':>8} {'build forest (s)':>17} {'flight (s)':>11}  outcome")
    for obstacles in (list(base.obstacles), list(base.obstacles) + extra):
        started = time.perf_counter()
        forest = Forest(base.goal_y, base.bounds, tuple(obstacles))
        built = time.perf_counter() - started
        started = time.perf_counter()
        log = Flight(library, forest, flight_settings, "funnel", "zero", 0).run()
        flown = time.perf_counter() - started
        print(f"{len(forest):>8} {built:>17.2f} {flown:>11.2f}  {log.outcome}, "
              f"min clearance {log.min_clearance:.2f} m")


if __name__ == "__main__":
    main()
