"""Batch evaluation (the paper's section 6.4 question, asked by simulation):
every library x density x wind x planner on the same N seeded forests.

*Paired forests*: forest ``k`` of a density is drawn from ``forest_seed(seed,
k)`` with the forest settings of the first library (density replaced), and
its wind from ``wind_seed(seed, k)``; so every planner, library and wind mode
meets the same trees and the same gusts, and the forests of different
densities share their seeds too.  Flights are independent jobs for
:func:`funnelkit.core.executor.run_jobs` (inline, local processes or Dask).
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

from funnelkit.config.flight import ForestSettings, check_forest_size
from funnelkit.core.errors import ConfigError, LibraryFormatError, shown
from funnelkit.core.limits import MAX_FLIGHTS, MAX_SEED
from funnelkit.library.outputs import OutputFolder
from funnelkit.online.experiment.results import (
    LOCK_NAME,
    MANIFEST_NAME,
    RESULTS_NAME,
    SUMMARY_NAME,
    ResultsJournal,
    folder_lock,
    read_manifest,
    read_results,
    row_key,
    row_order,
    write_manifest,
    write_summary,
)
from funnelkit.online.experiment.runner import (
    FlightJob,
    density_text,
    flight_seeds,
    fly_once,
    load_library,
)
from funnelkit.online.experiment.stats import SummaryRow, summarize


@dataclass(frozen=True)
class LibrarySpec:
    label: str  # the file's stem: the ``library`` column of the results
    path: str
    sha256: str


@dataclass(frozen=True)
class EvaluationPlan:
    """What to fly; :meth:`jobs` lists the flights in key order."""

    libraries: tuple[LibrarySpec, ...]
    densities: tuple[float, ...]
    forests: int
    winds: tuple[str, ...]
    planners: tuple[str, ...]
    seed: int
    forest_settings: ForestSettings

    def jobs(self) -> list[FlightJob]:
        out = []
        for lib in self.libraries:
            for density in self.densities:
                settings = dataclasses.replace(self.forest_settings, density_per_m2=density)
                for wind in self.winds:
                    for planner in self.planners:
                        for k in range(self.forests):
                            forest_seed, wind_seed = flight_seeds(self.seed, k)
                            out.append(FlightJob(
                                library=lib.label, library_path=lib.path,
                                library_sha256=lib.sha256, density=density, forest=k,
                                forest_seed=forest_seed, wind=wind, wind_seed=wind_seed,
                                planner=planner, seed=self.seed, forest_settings=settings,
                            ))
        return out

    def forest_record(self) -> dict:
        """The forest settings every flight shares (the density varies)."""
        record = dataclasses.asdict(self.forest_settings)
        record.pop("density_per_m2")
        return {k: list(v) if isinstance(v, tuple) else v for k, v in record.items()}


@dataclass(frozen=True)
class EvaluationResult:
    rows: tuple[dict, ...]  # every flight of the folder, in key order
    summary: tuple[SummaryRow, ...]
    flown: int  # flights run now
    skipped: int  # flights found done (--resume)
    seconds: float


def _choices(option: str, values, allowed) -> tuple[str, ...]:
    values = tuple(values)
    if not values:
        raise ConfigError(option, f"expected at least one of {', '.join(allowed)}")
    for value in values:
        if value not in allowed:
            raise ConfigError(option, f"expected one of {', '.join(allowed)}, found {shown(value)}")
    if len(set(values)) != len(values):
        raise ConfigError(option, f"expected each value once, found {', '.join(values)}")
    return values


def make_plan(library_paths, densities, forests: int, winds, planners, seed: int,
              allow_unverified: bool = False) -> EvaluationPlan:
    """Validate the options and read the libraries (once, here, for their hashes)."""
    from funnelkit.config.flight import settings_from_config_text
    from funnelkit.online.simulation.simulate import PLANNERS
    from funnelkit.online.simulation.wind import WIND_MODES

    winds = _choices("--wind", winds, WIND_MODES)
    planners = _choices("--planner", planners, PLANNERS)
    if forests < 1:
        raise ConfigError("--forests", f"expected at least 1 forest, found {forests}")
    if forests > MAX_FLIGHTS:
        raise ConfigError("--forests", f"expected at most {MAX_FLIGHTS:,} forests, found {forests}")
    if not 0 <= seed <= MAX_SEED:
        raise ConfigError("--seed", f"expected 0 <= seed <= {MAX_SEED}, found {seed}")
    paths = [str(p) for p in library_paths]
    if not paths:
        raise ConfigError("--library", "expected at least one library")
    specs, forest_settings = [], None
    for path in paths:
        loaded = load_library(path)
        library = loaded.library
        unverified = [f.name for f in library.funnels if not f.verified]
        if unverified and not allow_unverified:
            raise LibraryFormatError(path, f"{len(unverified)} funnel(s) not verified; rebuild "
                                     "them or pass --allow-unverified")
        label = Path(path).stem
        if any(s.label == label for s in specs):
            raise ConfigError("--library", f"two libraries are named {label!r}; the results "
                              "tell libraries apart by file name, so rename one")
        specs.append(LibrarySpec(label, path, loaded.sha256))
        if forest_settings is None:
            forest_settings, _ = settings_from_config_text(library.config_yaml)
    if densities is None:
        densities = (forest_settings.density_per_m2,)
    densities = tuple(float(d) for d in densities)
    if not densities or any(not d >= 0.0 or d == float("inf") for d in densities):
        raise ConfigError("--density", f"expected finite densities >= 0 (per m^2 of floor), "
                          f"found {', '.join(map(str, densities))}")
    texts = [density_text(d) for d in densities]
    if len(set(texts)) != len(texts):
        raise ConfigError("--density", f"expected each density once, found {', '.join(texts)}")
    for density in densities:
        check_forest_size(dataclasses.replace(forest_settings, density_per_m2=density),
                          "--density")
    flights = len(specs) * len(densities) * len(winds) * len(planners) * forests
    if flights > MAX_FLIGHTS:
        raise ConfigError("--forests", f"{flights:,} flights asked for (libraries x densities x "
                          f"winds x planners x forests); the limit is {MAX_FLIGHTS:,}")
    return EvaluationPlan(tuple(specs), densities, int(forests), winds, planners, int(seed),
                          forest_settings)


def check_resumable(plan: EvaluationPlan, manifest: dict | None, rows, folder) -> None:
    """Refuse to mix flights of a different seed, forest or library file."""
    where = Path(folder) / RESULTS_NAME
    if manifest is not None:
        if manifest.get("seed") != plan.seed:
            raise ConfigError("--seed", f"{where} was made with --seed {manifest.get('seed')}; "
                              "pass that seed, or choose another -o folder")
        if manifest.get("forest_settings") != plan.forest_record():
            raise ConfigError("--library", f"{where} was flown in forests with other settings "
                              f"({manifest.get('forest_settings')}); choose another -o folder")
    shas = {s.label: s.sha256 for s in plan.libraries}
    for row in rows:
        if row["seed"] != plan.seed:
            raise ConfigError("--seed", f"{where} holds flights of --seed {row['seed']}; pass "
                              "that seed, or choose another -o folder")
        expected = shas.get(row["library"])
        if expected is not None and row["library_sha256"] != expected:
            raise ConfigError("--library", f"{row['library']}: the file changed since {where} "
                              "was written (sha256 differs); choose another -o folder")


def _manifest(plan: EvaluationPlan, previous: dict | None, jobs: int, scheduler) -> dict:
    libraries = dict((previous or {}).get("libraries", {}))
    libraries.update({s.label: {"path": s.path, "sha256": s.sha256} for s in plan.libraries})
    runs = list((previous or {}).get("runs", []))
    runs.append({
        "started": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
        "libraries": [s.label for s in plan.libraries],
        "densities": list(plan.densities), "forests": plan.forests, "winds": list(plan.winds),
        "planners": list(plan.planners), "jobs": jobs, "scheduler": scheduler,
    })
    return {"seed": plan.seed, "forest_settings": plan.forest_record(), "libraries": libraries,
            "runs": runs}


def pending_jobs(plan: EvaluationPlan, rows) -> list[FlightJob]:
    done = {row_key(r) for r in rows}
    return [job for job in plan.jobs() if job.key not in done]


class _Undo:
    """What an evaluation folder held before this run wrote to it, to put back if the
    run fails before its first flight (so a failed start leaves no partial output)."""

    def __init__(self, output: OutputFolder):
        self.output = output
        self.saved = {name: (output.path / name).read_bytes() for name in (MANIFEST_NAME,
                      RESULTS_NAME, SUMMARY_NAME) if (output.path / name).is_file()}

    def restore(self) -> None:
        self.output.remove_new_files(keep={LOCK_NAME})
        for name, data in self.saved.items():
            path = self.output.path / name
            if not path.is_file() or path.read_bytes() != data:
                path.write_bytes(data)


def run_evaluation(plan: EvaluationPlan, folder, *, jobs: int = 1, scheduler: str | None = None,
                   resume: bool = False, on_start: Callable[[int, int], None] | None = None,
                   on_row: Callable[[dict], None] | None = None) -> EvaluationResult:
    """Fly the plan into ``folder``; write ``results.csv``, ``summary.csv``, ``run.json``.

    ``on_start(pending, skipped)`` is called once the work is known and
    ``on_row(row)`` after each flight is journaled (for a progress bar).
    """
    from funnelkit.core.executor import run_jobs

    started = time.perf_counter()
    folder = Path(folder)
    results_path = folder / RESULTS_NAME
    if not resume and read_results(results_path):  # a header alone holds nothing to lose
        raise ConfigError("--resume", f"{results_path} exists: pass --resume to continue that "
                          "evaluation, or choose another -o folder")
    output = OutputFolder(folder)
    fresh = 0  # flights journaled by this run
    try:
        with folder_lock(folder):
            undo = _Undo(output)
            try:
                manifest = read_manifest(folder / MANIFEST_NAME) if resume else None
                rows = read_results(results_path) if resume else []
                check_resumable(plan, manifest, rows, folder)
                write_manifest(folder / MANIFEST_NAME, _manifest(plan, manifest, jobs, scheduler))
                todo = pending_jobs(plan, rows)
                if on_start is not None:
                    on_start(len(todo), len(plan.jobs()) - len(todo))
                with ResultsJournal(results_path, rows) as journal:
                    for _, row in run_jobs(fly_once, todo, jobs=jobs, scheduler=scheduler):
                        journal.append(row)
                        fresh += 1
                        if on_row is not None:
                            on_row(row)
                    all_rows = sorted(journal.rows, key=row_order)
                summary = tuple(summarize(all_rows))
                write_summary(folder / SUMMARY_NAME, [s.as_record() for s in summary])
            except BaseException:
                if not fresh:  # nothing flown that --resume could reuse: leave no trace
                    undo.restore()
                raise
    except BaseException:
        if not fresh:
            output.remove_if_created()
        raise
    return EvaluationResult(tuple(all_rows), summary, len(todo),
                            len(plan.jobs()) - len(todo), time.perf_counter() - started)
