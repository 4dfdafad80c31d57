"""The paper's Figures 3-5, reproduced from the shipped library and scenarios.

* Figure 3: the trajectory library and its funnels (:func:`plot_library`).
* Figure 4 (``fig4.json``): one forest, one initial state, the cross-wind
  biased right then left; the plane passes the marked tree on different sides.
* Figure 5 (``fig5.json``): two closely spaced trees ahead; the funnel planner
  flies straight between them, the nominal baseline (largest nominal
  clearance) banks around them, and under the adversarial wind the baseline
  flies a funnel that is not certified clear of the trees.

The flights are measured here (:func:`describe`), so the panel titles state
what each flight did, and the tests check the same measurements.  The
scenario files' bounds are walls, like every forest's (:mod:`online.forest`).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from funnelkit.online.experiment.scenario import (
    FlownScenario,
    fly_scenario,
    lateral_offset,
    load_scenario,
    passes_between,
)

SCENARIOS = ("fig4", "fig5")
#: The files ``make_figures`` writes into its folder.
FIGURE_FILES = ("fig3.png",) + tuple(f"{name}.png" for name in SCENARIOS)
PANEL_LETTERS = "abcdefgh"


@dataclass(frozen=True)
class FlightFacts:
    """What a scenario flight did, in the terms of the paper's claims."""

    outcome: str
    marked_offsets: tuple  # x_plane - x_tree at each marked tree (None: not reached)
    between_marked: bool  # crossed the segment joining the first two marked trees
    funnels: tuple  # names of the funnels flown
    certified: tuple  # per funnel flown: certified clear of every tree as placed
    funnel_exits: int
    min_clearance_m: float
    min_wall_clearance_m: float  # to the forest's walls (its side bounds)


def describe(flown: FlownScenario, library) -> dict:
    """``label -> FlightFacts`` for every flight of a flown scenario."""
    from funnelkit.online.experiment.runner import certify_flown

    forest = flown.scenario.forest
    marked = flown.scenario.marked
    facts = {}
    for label, log in flown.logs.items():
        offsets = tuple(lateral_offset(log, forest, i) for i in marked)
        between = len(marked) >= 2 and passes_between(log, forest, marked[0], marked[1])
        facts[label] = FlightFacts(
            outcome=log.outcome, marked_offsets=offsets, between_marked=between,
            funnels=tuple(log.funnels_flown),
            certified=tuple(certify_flown(library, forest, log.flown)),
            funnel_exits=int(log.funnel_exits), min_clearance_m=float(log.min_clearance),
            min_wall_clearance_m=float(log.min_wall_clearance),
        )
    return facts


def _side(offset) -> str:
    if offset is None:
        return "does not reach the marked tree"
    return f"passes {'right' if offset > 0 else 'left'} of the marked tree"


def panel_title(name: str, k: int, label: str, facts: FlightFacts) -> str:
    head = f"({PANEL_LETTERS[k]}) {label}: {facts.outcome}"
    if name == "fig4":
        return f"{head}\n{_side(facts.marked_offsets[0] if facts.marked_offsets else None)}"
    route = "between the marked trees" if facts.between_marked else "around the marked trees"
    clear = f"{sum(facts.certified)}/{len(facts.certified)} funnels certified clear"
    return f"{head}\n{route}, {clear}"


@dataclass(frozen=True)
class FiguresReport:
    paths: tuple[Path, ...]
    flown: dict  # scenario name -> FlownScenario
    facts: dict  # scenario name -> {label: FlightFacts}


def fly_figures(library_path, scenarios_dir, names=SCENARIOS) -> tuple[object, dict, dict]:
    """Fly the scenarios; return ``(library, flown, facts)`` (no files written)."""
    from funnelkit.online.experiment.runner import load_library

    loaded = load_library(library_path)
    flown, facts = {}, {}
    for name in names:
        scenario = load_scenario(Path(scenarios_dir) / f"{name}.json")
        flown[name] = fly_scenario(scenario, loaded.library, loaded.flight_settings)
        facts[name] = describe(flown[name], loaded.library)
    return loaded.library, flown, facts


def make_figures(out_dir, library_path, scenarios_dir) -> FiguresReport:
    """Write ``fig3.png``, ``fig4.png`` and ``fig5.png`` into ``out_dir``."""
    from funnelkit.library.outputs import output_folder
    from funnelkit.plots.library import plot_library
    from funnelkit.plots.scenario import plot_scenario

    out_dir = Path(out_dir)
    library, flown, facts = fly_figures(library_path, scenarios_dir)
    with output_folder(out_dir):  # made only now, once every input has been read
        paths = [plot_library(library, out_dir / "fig3.png")]
        for name in SCENARIOS:
            scenario = flown[name].scenario
            titles = {f.label: panel_title(name, k, f.label, facts[name][f.label])
                      for k, f in enumerate(scenario.flights)}
            paths.append(plot_scenario(out_dir / f"{name}.png", library, flown[name], titles,
                                       suptitle=scenario.title))
    return FiguresReport(tuple(paths), flown, facts)
