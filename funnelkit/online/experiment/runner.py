"""One flight of a batch: the single place where evaluation and the figures
touch the online stage's API (settings, forest, Flight, flight_metrics).

``fly_once(job)`` is what the executor runs, in this process, in a local worker
process or on a Dask worker; it is a module-level function of a picklable
frozen dataclass.  A worker reads each library once (cached by path, file
size and mtime), not once per flight.
"""

from __future__ import annotations

import functools
import math
import os
import time
import traceback
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from funnelkit.config.flight import ForestSettings
from funnelkit.core.errors import LibraryFormatError

#: Columns that identify a flight; a results file has one row per key.
KEY_COLUMNS = ("library", "density", "wind", "planner", "forest")
#: Columns measured with a wall clock: they vary between runs, the others do not.
MEASURED_COLUMNS = ("plan_ms_median", "plan_ms_p99", "plan_ms_max", "replan_ms", "wall_s")
#: Every column of ``results.csv``, in order.
RESULT_COLUMNS = KEY_COLUMNS + (
    "forest_seed", "wind_seed", "seed", "trees", "outcome", "sim_time_s", "distance_m",
    "min_clearance_m", "min_wall_clearance_m", "funnel_exits", "funnel_exits_fine",
    "max_V_over_rho", "replans", "fallbacks", "funnels_flown", "library_path", "library_sha256",
    "error",
) + MEASURED_COLUMNS


@dataclass(frozen=True)
class FlightJob:
    """Everything a worker needs for one flight.

    ``forest_settings`` (density included) and ``forest_seed`` fix the forest;
    ``wind_seed`` fixes the wind and speed.  ``library_sha256`` is the hash the
    main process read: a worker whose copy differs refuses to fly.
    """

    library: str  # label
    library_path: str
    library_sha256: str
    density: float
    forest: int  # index of the forest among the N of its density
    forest_seed: int
    wind: str
    wind_seed: int
    planner: str
    seed: int  # the evaluation's --seed, which the two seeds above derive from
    forest_settings: ForestSettings

    @property
    def key(self) -> tuple:
        return (self.library, density_text(self.density), self.wind, self.planner, self.forest)


def density_text(density: float) -> str:
    """The canonical text of a density in keys and files (trees per m^2)."""
    return f"{float(density):.6g}"


def flight_seeds(seed: int, forest: int) -> tuple[int, int]:
    """``(forest_seed, wind_seed)`` of forest number ``forest`` of an evaluation.

    Both depend on ``(seed, forest)`` only, so every planner, library, wind
    mode and density flies forest ``k`` with the same two seeds (paired runs).
    """
    state = np.random.SeedSequence([int(seed), int(forest)]).generate_state(2)
    return int(state[0]), int(state[1])


@dataclass(frozen=True)
class LoadedLibrary:
    library: object  # FunnelLibrary
    sha256: str
    flight_settings: object  # FlightSettings
    #: Its FunnelGeometry, derived once per process (the plane's takes about a
    #: second: 132 check rows), shared by every flight of the worker.
    geometry: object = None


@functools.lru_cache(maxsize=8)
def _load(path: str, size: int, mtime_ns: int) -> LoadedLibrary:
    from funnelkit.config.flight import settings_from_config_text
    from funnelkit.library.io import file_sha256, read_library
    from funnelkit.online.planning.funnels import FunnelGeometry

    library = read_library(path)
    _, flight_settings = settings_from_config_text(library.config_yaml)
    return LoadedLibrary(library, file_sha256(path), flight_settings, FunnelGeometry(library))


def load_library(path) -> LoadedLibrary:
    """The library at ``path``, its hash and flight settings, read once per process."""
    try:
        stat = os.stat(path)
    except OSError:
        raise LibraryFormatError(str(path), "no such library file (or unreadable)") from None
    return _load(str(path), stat.st_size, stat.st_mtime_ns)


def simulate_flight(library, forest, flight_settings, planner: str, wind: str, seed: int,
                    geometry=None):
    """Fly once; return ``(log, error)``: a crash keeps its log with outcome ``error``.
    ``geometry``: the library's FunnelGeometry, if the caller has one."""
    from funnelkit.online.simulation.simulate import Flight

    flight = Flight(library, forest, flight_settings, planner, wind, seed, geometry=geometry)
    try:
        return flight.run(), None
    except Exception as exc:  # one crashed flight must not end a batch of hundreds
        log = flight.log
        log.outcome = "error"
        log.known = flight.sensor.indices
        last = traceback.format_exc().strip().splitlines()[-1]
        return log, f"{type(exc).__name__}: {exc} [{last}]".replace("\n", " ")


def fly_once(job: FlightJob) -> dict:
    """Fly ``job`` and return its ``results.csv`` row (a dict of RESULT_COLUMNS)."""
    from funnelkit.online.simulation.report import flight_metrics
    from funnelkit.online.world.forest3d import generate_any_forest

    started = time.perf_counter()
    loaded = load_library(job.library_path)
    if loaded.sha256 != job.library_sha256:
        raise LibraryFormatError(job.library_path, "this worker's copy differs from the one the "
                                 "evaluation started with (sha256 mismatch)")
    from funnelkit.models import MODELS

    axis = MODELS[loaded.library.model].progress_axis
    forest = generate_any_forest(job.forest_settings, job.forest_seed, axis)
    log, error = simulate_flight(loaded.library, forest, loaded.flight_settings, job.planner,
                                 job.wind, job.wind_seed, loaded.geometry)
    metrics = flight_metrics(log, forest=f"seed{job.forest_seed}", library_sha256=loaded.sha256,
                             trees_total=len(forest))
    plan = metrics["plan_time_ms"]
    clearance = metrics["min_clearance_m"]
    wall_clearance = metrics["min_wall_clearance_m"]
    return {
        "library": job.library,
        "density": float(job.density),
        "wind": job.wind,
        "planner": job.planner,
        "forest": job.forest,
        "forest_seed": job.forest_seed,
        "wind_seed": job.wind_seed,
        "seed": job.seed,
        "trees": len(forest),
        "outcome": metrics["outcome"],
        "sim_time_s": metrics["sim_time_s"],
        "distance_m": metrics["distance_m"],
        "min_clearance_m": math.nan if clearance is None else clearance,
        "min_wall_clearance_m": math.nan if wall_clearance is None else wall_clearance,
        "funnel_exits": metrics["funnel_exits"],
        "funnel_exits_fine": metrics["funnel_exits_fine"],
        "max_V_over_rho": metrics["max_V_over_rho"],
        "replans": metrics["replans"],
        "fallbacks": metrics["fallbacks"],
        "funnels_flown": " ".join(metrics["funnels_flown"]),
        "library_path": str(Path(job.library_path)),
        "library_sha256": loaded.sha256,
        "error": error or "",
        "plan_ms_median": math.nan if plan["median"] is None else plan["median"],
        "plan_ms_p99": math.nan if plan["p99"] is None else plan["p99"],
        "plan_ms_max": math.nan if plan["max"] is None else plan["max"],
        "replan_ms": [float(v) for v in log.replan_ms],
        "wall_s": time.perf_counter() - started,
    }


def certify_flown(library, forest, flown) -> list[bool]:
    """For each funnel a flight entered (``log.flown``: index, placement, ...), whether
    the funnel checker certifies it, as placed, to miss every tree and wall of the
    forest."""
    from funnelkit.online.planning.collision import PlacedFunnel, TreeSet
    from funnelkit.online.planning.funnels import FunnelGeometry
    from funnelkit.online.planning.swept_checker import ObstacleSet

    if not flown:
        return []
    geometry = FunnelGeometry(library)
    checker = geometry.checker()
    known = TreeSet.of(forest) if geometry.dimension == 2 else ObstacleSet.of(forest)
    placed = [PlacedFunnel(int(entry[0]), entry[1]) for entry in flown]
    return [r.clear for r in checker.check(placed, known)]
