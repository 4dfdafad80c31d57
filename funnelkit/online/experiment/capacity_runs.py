"""Capacity on seeded forests, beside both planners' online goal rates on the
same forests.

The forests are ``funnelkit evaluate``'s, drawn by the same code: forest ``k``
of a density is ``generate_any_forest`` of the library's forest settings (the
density replaced) from ``flight_seeds(seed, k)[0]`` (:mod:`evaluate`), so a
capacity verdict and the flights of an evaluation with the same ``--seed`` are
about the same trees.  The flights are flown by :func:`evaluate.run_evaluation`
(or read from a folder it wrote).  Capacity does not depend on the wind: every
funnel holds whatever the disturbance its library was certified for does; the
wind only changes the flights.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path

from funnelkit.core.errors import ConfigError
from funnelkit.online.experiment.capacity import (
    CapacityResult,
    ChainSearch,
    SearchBound,
    validate_chain,
)
from funnelkit.online.experiment.stats import Rate, rate_of

#: The planners whose goal rates stand beside capacity.
PLANNERS = ("funnel", "nominal")
#: Flight outcomes counted as crashes.
CRASHES = ("collision", "left_forest")


@dataclass(frozen=True)
class ForestVerdict:
    """Capacity on forest ``forest`` (of ``forests``) of a density."""

    density: float
    forest: int
    forest_seed: int
    trees: int
    result: CapacityResult
    #: The chain passed :func:`validate_chain` (True when there is none to check).
    valid: bool

    def as_record(self) -> dict:
        r = self.result
        return {"density": self.density, "forest": self.forest, "forest_seed": self.forest_seed,
                "trees": self.trees, "traversable": r.traversable, "exact": r.exact,
                "bound_hit": r.bound_hit,
                "chain_length": len(r.chain), "chain": " ".join(link.name for link in r.chain),
                "expanded": r.expanded, "checked": r.checked, "merged": r.merged,
                "depth_cut": r.depth_cut, "deepest": r.deepest,
                "best_progress_m": r.best_progress_m, "seconds": r.seconds, "valid": self.valid}


@dataclass(frozen=True)
class DensityCapacity:
    """One density: capacity with its Wilson interval, how often the bound was hit,
    and each planner's goal rate on the same forests (empty when not flown)."""

    density: float
    capacity: Rate
    bound_hits: int
    merged_forests: int  # forests whose verdict came after some pose pruning
    goal: dict  # planner -> Rate
    crash: dict = dataclasses.field(default_factory=dict)  # planner -> Rate: collision or wall

    def as_record(self) -> dict:
        record = {"density": self.density, "forests": self.capacity.n,
                  "traversable": self.capacity.count, "capacity": self.capacity.value,
                  "capacity_lo95": self.capacity.lo, "capacity_hi95": self.capacity.hi,
                  "bound_hits": self.bound_hits, "merged_forests": self.merged_forests}
        for what, rates in (("goal", self.goal), ("crash", self.crash)):
            for planner, rate in rates.items():
                record.update({f"{planner}_{what}": rate.count,
                               f"{planner}_{what}_rate": rate.value,
                               f"{planner}_{what}_lo95": rate.lo,
                               f"{planner}_{what}_hi95": rate.hi})
        return record


def seeded_forests(plan):
    """``(density, k, forest_seed, forest)`` of every forest an evaluation ``plan``
    flies, drawn as its flights draw them (:func:`runner.fly_once`)."""
    from funnelkit.models import MODELS
    from funnelkit.online.experiment.runner import flight_seeds, load_library
    from funnelkit.online.world.forest3d import generate_any_forest

    library = load_library(plan.libraries[0].path).library
    axis = MODELS[library.model].progress_axis
    for density in plan.densities:
        settings = dataclasses.replace(plan.forest_settings, density_per_m2=density)
        for k in range(plan.forests):
            forest_seed, _ = flight_seeds(plan.seed, k)
            yield density, k, forest_seed, generate_any_forest(settings, forest_seed, axis)


def run_capacity(plan, bound: SearchBound, on_forest=None) -> list[ForestVerdict]:
    """Capacity on every forest of ``plan`` (one library), each chain re-checked."""
    from funnelkit.online.experiment.runner import load_library
    from funnelkit.online.simulation.simulate import start_state

    loaded = load_library(plan.libraries[0].path)
    geometry = loaded.geometry
    search = ChainSearch(geometry)
    x = start_state(loaded.library)
    out = []
    for density, k, forest_seed, forest in seeded_forests(plan):
        result = search.search(forest, x, bound)
        valid = not result.chain or validate_chain(geometry, forest, result.chain, x,
                                                   search.checker).ok
        verdict = ForestVerdict(density, k, forest_seed, len(forest), result, valid)
        out.append(verdict)
        if on_forest is not None:
            on_forest(verdict)
    return out


def paired_rows(plan, folder) -> list[dict]:
    """The flights of ``plan`` read from the evaluation folder ``folder``; refused
    unless every one is there, flown on the same forests with the same library."""
    from funnelkit.online.experiment.results import RESULTS_NAME, read_results, row_key

    path = Path(folder) / RESULTS_NAME
    if not path.is_file():
        raise ConfigError("--evaluation", f"{path}: no such results file (run funnelkit "
                          "evaluate -o there first)")
    rows = {row_key(r): r for r in read_results(path)}
    spec = plan.libraries[0]
    out = []
    for job in plan.jobs():
        row = rows.get(job.key)
        if row is None:
            raise ConfigError("--evaluation", f"{path} has no flight {'/'.join(map(str, job.key))}"
                              f"; run funnelkit evaluate --library {spec.path} with the same "
                              "--density, --forests, --wind and --seed there")
        if int(row["forest_seed"]) != job.forest_seed or row["library_sha256"] != spec.sha256:
            raise ConfigError("--evaluation", f"{path}: flight {'/'.join(map(str, job.key))} "
                              "was flown on another forest or library file (seed or sha256 "
                              "differs)")
        out.append(row)
    return out


def summarize_capacity(verdicts, rows=()) -> list[DensityCapacity]:
    """Per density: capacity (Wilson) and the planners' goal rates from ``rows``."""
    out = []
    for density in sorted({v.density for v in verdicts}):
        mine = [v for v in verdicts if v.density == density]
        goal, crash = {}, {}
        for planner in PLANNERS:
            flown = [r["outcome"] for r in rows if float(r["density"]) == density
                     and r["planner"] == planner]
            if flown:
                goal[planner] = rate_of(flown.count("goal"), len(flown))
                crash[planner] = rate_of(sum(o in CRASHES for o in flown), len(flown))
        out.append(DensityCapacity(
            density, rate_of(sum(v.result.traversable for v in mine), len(mine)),
            sum(v.result.bound_hit for v in mine), sum(v.result.merged > 0 for v in mine), goal,
            crash))
    return out


def capacity_exceeded(verdicts, rows) -> list[tuple[float, int]]:
    """``(density, forest)`` where the funnel planner reached the goal but no chain
    was found: flights that switched funnels before their ends (capacity chains
    only switch at an end), or a chain the bound lost."""
    done = {(float(r["density"]), int(r["forest"])) for r in rows
            if r["planner"] == "funnel" and r["outcome"] == "goal"}
    return [(v.density, v.forest) for v in verdicts
            if not v.result.traversable and (v.density, v.forest) in done]
