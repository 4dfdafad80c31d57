"""Scenarios: a forest file with the flights to fly through it (the paper's
Figures 4 and 5), and the measurements their claims are about.

A scenario is a ``funnelkit.forest`` JSON file (so ``funnelkit fly --forest``
flies it too) with one extra key, ignored by the forest reader::

    "scenario": {"title": str, "marked": [tree indices],
                 "flight_settings": {FlightSettings field: value, ...},
                 "flights": [{"label": str, "planner": str, "wind": str, "seed": int}, ...]}

``flight_settings`` overrides the library's ``flight:`` section for every
flight of the scenario.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from funnelkit.core.errors import ConfigError, LibraryFormatError, shown
from funnelkit.core.limits import MAX_SEED
from funnelkit.online.world.forest import Forest
from funnelkit.online.world.forestio import forest_from_dict


@dataclass(frozen=True)
class ScenarioFlight:
    label: str
    planner: str
    wind: str
    seed: int = 0


@dataclass(frozen=True)
class Scenario:
    name: str
    title: str
    forest: Forest
    marked: tuple[int, ...]
    flights: tuple[ScenarioFlight, ...]
    flight_settings: dict  # overrides of FlightSettings fields


@dataclass(frozen=True)
class FlownScenario:
    scenario: Scenario
    logs: dict  # label -> FlightLog
    errors: dict  # label -> error text ("" when the flight did not crash)


def _flight(path, k: int, item) -> ScenarioFlight:
    from funnelkit.online.simulation.simulate import PLANNERS
    from funnelkit.online.simulation.wind import WIND_MODES

    where = f'"scenario.flights[{k}]"'
    if not isinstance(item, dict) or not {"label", "planner", "wind"} <= set(item) \
            or not set(item) <= {"label", "planner", "wind", "seed"}:
        raise LibraryFormatError(path, f"{where}: expected an object with label, planner, wind "
                                 "and (optionally) seed")
    label, planner, wind, seed = (item["label"], item["planner"], item["wind"],
                                  item.get("seed", 0))
    if not isinstance(label, str) or not label:
        raise LibraryFormatError(path, f"{where}.label: expected text, found {shown(label)}")
    if planner not in PLANNERS:
        raise LibraryFormatError(path, f"{where}.planner: expected one of {', '.join(PLANNERS)}, "
                                 f"found {shown(planner)}")
    if wind not in WIND_MODES:
        raise LibraryFormatError(path, f"{where}.wind: expected one of {', '.join(WIND_MODES)}, "
                                 f"found {shown(wind)}")
    if type(seed) is not int or not 0 <= seed <= MAX_SEED:
        raise LibraryFormatError(path, f"{where}.seed: expected an integer 0 <= seed <= "
                                 f"{MAX_SEED}, found {shown(seed)}")
    return ScenarioFlight(label, planner, wind, seed)


def load_scenario(path) -> Scenario:
    """Read a scenario file; problems are one-line LibraryFormatErrors naming the key."""
    from funnelkit.online.world.forestio import read_forest_json

    path = Path(path)
    data = read_forest_json(path, "scenario")
    forest = forest_from_dict(data, str(path), source=path.name)
    spec = data.get("scenario")
    if not isinstance(spec, dict):
        raise LibraryFormatError(path, "missing the \"scenario\" object")
    unknown = sorted(set(spec) - {"title", "description", "marked", "flight_settings", "flights"})
    if unknown:
        raise LibraryFormatError(path, f'"scenario": key {shown(unknown[0])} is not part of '
                                 "a scenario")
    if not isinstance(spec.get("flights"), list):
        raise LibraryFormatError(path, "\"scenario.flights\": expected a list of flights")
    flights = tuple(_flight(path, k, item) for k, item in enumerate(spec["flights"]))
    marked = spec.get("marked", [])
    if not isinstance(marked, list) or any(type(i) is not int for i in marked):
        raise LibraryFormatError(path, f"\"scenario.marked\": expected a list of tree indices, "
                                 f"found {shown(marked)}")
    marked = tuple(marked)
    overrides = spec.get("flight_settings", {})
    if not isinstance(overrides, dict):
        raise LibraryFormatError(path, "\"scenario.flight_settings\": expected an object")
    overrides = dict(overrides)
    if any(not 0 <= i < len(forest) for i in marked):
        raise LibraryFormatError(path, f"\"scenario.marked\": expected tree indices below "
                                 f"{len(forest)}, found {list(marked)}")
    if len({f.label for f in flights}) != len(flights) or not flights:
        raise LibraryFormatError(path, "\"scenario.flights\": expected flights with unique labels")
    return Scenario(path.stem, str(spec.get("title", path.stem)), forest, marked, flights,
                    overrides)


def scenario_settings(base, overrides: dict):
    """The library's FlightSettings with the scenario's overrides, validated like a
    config's ``flight:`` section."""
    from funnelkit.config.flight import parse_flight_settings

    names = {f.name for f in dataclasses.fields(base)}
    unknown = sorted(set(overrides) - names)
    if unknown:
        raise ConfigError("scenario.flight_settings", f"unknown keys {unknown}")
    return parse_flight_settings({**dataclasses.asdict(base), **overrides})


def fly_scenario(scenario: Scenario, library, base_settings) -> FlownScenario:
    """Fly every flight of ``scenario`` (crashes are kept, outcome ``error``)."""
    from funnelkit.online.experiment.runner import simulate_flight
    from funnelkit.online.planning.funnels import FunnelGeometry

    settings = scenario_settings(base_settings, scenario.flight_settings)
    geometry = FunnelGeometry(library)
    logs, errors = {}, {}
    for flight in scenario.flights:
        log, error = simulate_flight(library, scenario.forest, settings, flight.planner,
                                     flight.wind, flight.seed, geometry)
        logs[flight.label], errors[flight.label] = log, error or ""
    return FlownScenario(scenario, logs, errors)


def path_of(log) -> np.ndarray:
    """The true x-y path of a flight (N, 2), metres."""
    return np.array([row[1:3] for row in log.rows], dtype=float).reshape(-1, 2)


def lateral_offset(log, forest: Forest, tree: int) -> float | None:
    """``x_plane - x_tree`` where the path crosses the tree's centre line ``y = y_c``
    (positive: the plane passes on the tree's right, +x); None if it never gets there."""
    path = path_of(log)
    cx, cy = forest.centers[tree]
    k = int(np.searchsorted(path[:, 1], cy)) if len(path) else 0
    if k == 0 or k >= len(path) or not np.all(np.diff(path[: k + 1, 1]) > 0):
        return None
    (x0, y0), (x1, y1) = path[k - 1], path[k]
    return float(x0 + (cy - y0) / (y1 - y0) * (x1 - x0) - cx)


def passes_between(log, forest: Forest, left: int, right: int) -> bool:
    """Whether the path crosses the segment joining two trees' centres."""
    a, b = lateral_offset(log, forest, left), lateral_offset(log, forest, right)
    return a is not None and b is not None and a > 0.0 > b
