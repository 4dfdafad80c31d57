"""Seeded 3-D flights of the shipped quad3d library, for comparing two versions
of the code flight by flight, as :mod:`fly_seeded` does for the 2-D libraries
(same records, same ``--compare``).

    python benchmarks/fly_seeded3d.py > after3d.jsonl          # with this tree's code
    python benchmarks/fly_seeded.py --compare before3d.jsonl after3d.jsonl

The flights are the ones ``funnelkit figures`` flies
(:func:`funnelkit.plots.figures3d.fly_figure3d`: the library's stored flight
settings, one funnel at a time while its funnels do not compose): forests
``seed12`` and ``seed13``, winds zero and random, both planners (8 flights).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from fly_seeded import ROOT, _summary  # noqa: E402

FORESTS = (12, 13)
WINDS = ("zero", "random")


def fly_all(libraries: Path):
    from funnelkit.library.io import read_library
    from funnelkit.models import MODELS
    from funnelkit.plots.figures3d import Flight3DSpec, fly_figure3d

    library = read_library(libraries / "quad3d.h5")
    axis = MODELS[library.model].progress_axis
    for forest_seed in FORESTS:
        for wind in WINDS:
            for planner in ("funnel", "nominal"):
                spec = Flight3DSpec(forest_seed, wind, 77 + forest_seed, planner)
                _, log, _, _ = fly_figure3d(library, spec)
                yield {"key": f"quad3d.h5 seed{forest_seed} {wind} {planner}",
                       **_summary(log, axis)}


def main() -> int:
    parser = argparse.ArgumentParser()
    parser.add_argument("--libraries", type=Path, default=ROOT / "libraries")
    args = parser.parse_args()
    for record in fly_all(args.libraries):
        print(json.dumps(record), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
