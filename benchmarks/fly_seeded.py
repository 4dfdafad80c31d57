"""Seeded flights of the shipped libraries, for comparing two versions of the
code flight by flight (issue 16: the start edge, the split of ``Flight.run``).

    python benchmarks/fly_seeded.py > after.jsonl          # with this tree's code
    python benchmarks/fly_seeded.py --compare before.jsonl after.jsonl

Each line is one flight: its outcome, flight time, the lowest progress it
reached, and a digest of every row of its log (``flight.csv``'s numbers), so
two runs agree bit for bit exactly when their digests do.  The set: plane2d at
0.02 and 0.04 trees/m^2 (random, right, adversarial wind, 4 forests),
plane2d_gusty at 0.05 (random, right, 8 forests) and quad2d at 0.04 (random,
right, 3 forests), both planners: 92 flights, about 5 minutes on one core.
"""

from __future__ import annotations

import argparse
import dataclasses
import hashlib
import json
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
CASES = (
    ("plane2d.h5", (0.02, 0.04), ("random", "right", "adversarial"), 4),
    ("plane2d_gusty.h5", (0.05,), ("random", "right"), 8),
    ("quad2d.h5", (0.04,), ("random", "right"), 3),
)


def fly_all(libraries: Path):
    from funnelkit.config.flight import settings_from_config_text
    from funnelkit.library.io import read_library
    from funnelkit.models import MODELS
    from funnelkit.online.planning.funnels import FunnelGeometry
    from funnelkit.online.simulation.simulate import Flight
    from funnelkit.online.world.forest import generate_forest

    for name, densities, winds, forests in CASES:
        library = read_library(libraries / name)
        forest_settings, flight_settings = settings_from_config_text(library.config_yaml)
        geometry = FunnelGeometry(library)
        axis = MODELS[library.model].progress_axis
        for density in densities:
            settings = dataclasses.replace(forest_settings, density_per_m2=density)
            for wind in winds:
                for k in range(forests):
                    forest = generate_forest(settings, 1000 + k, axis)
                    for planner in ("funnel", "nominal"):
                        log = Flight(library, forest, flight_settings, planner, wind, 77 + k,
                                     geometry=geometry).run()
                        yield {"key": f"{name} {density} {wind} {k} {planner}", **_summary(log,
                                                                                        axis)}


def _summary(log, axis: int) -> dict:
    numbers = np.array([[v for v in row if not isinstance(v, str)] for row in log.rows])
    names = " ".join(v for row in log.rows for v in row if isinstance(v, str))
    digest = hashlib.sha256(numbers.tobytes() + names.encode()).hexdigest()[:16]
    lowest = float(numbers[:, 1 + axis].min()) if len(numbers) else 0.0
    return {"outcome": log.outcome, "time": log.time, "min_progress": lowest, "digest": digest}


def compare(before: Path, after: Path) -> int:
    old = {r["key"]: r for r in map(json.loads, before.read_text().splitlines())}
    new = {r["key"]: r for r in map(json.loads, after.read_text().splitlines())}
    same = [k for k in new if k in old and old[k]["digest"] == new[k]["digest"]]
    print(f"{len(new)} flights, {len(same)} identical bit for bit")
    for key in new:
        a, b = old.get(key), new[key]
        if a is None or a["digest"] != b["digest"]:
            was = "absent" if a is None else (f"{a['outcome']} at {a['time']:.3f} s, lowest "
                                              f"progress {a['min_progress']:.2f} m")
            print(f"  {key}: {was} -> {b['outcome']} at {b['time']:.3f} s, lowest progress "
                  f"{b['min_progress']:.2f} m")
    return 0 if len(same) == len(new) else 1


def main() -> int:
    parser = argparse.ArgumentParser()
    parser.add_argument("--compare", nargs=2, type=Path, metavar=("BEFORE", "AFTER"))
    parser.add_argument("--libraries", type=Path, default=ROOT / "libraries")
    args = parser.parse_args()
    if args.compare:
        return compare(*args.compare)
    for record in fly_all(args.libraries):
        print(json.dumps(record), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
