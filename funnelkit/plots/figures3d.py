"""The 3-D figures of ``make figures``: the quadrotor library (top and side views),
one flight through a seeded 3-D forest (top, side and 3-D views) and its
animation (GIF).

The flight is the one ``funnelkit fly --library LIB --forest seedN`` flies
(:data:`FLIGHT3D`), with the library's stored flight settings, except where the
library cannot chain its funnels: a library none of whose pairs compose (the
shipped ``quad3d`` today) is flown with ``horizon: 1, look_ahead: nominal``, as
README "Known limits" says, each funnel certified from the state it is entered
at and nothing past it guaranteed; the figure's title says which.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path

#: What :func:`make_figures3d` writes into its folder.
FIGURES3D_FILES = ("quad3d_library.png", "quad3d_flight.png", "quad3d_flight.gif")
#: The flight settings for a library whose funnels do not compose.
ONE_AT_A_TIME = {"horizon": 1, "look_ahead": "nominal"}


@dataclass(frozen=True)
class Flight3DSpec:
    """The flight the figures show: the forest ``seed{forest_seed}`` of the
    library's ``forest:`` settings, the wind and its seed, the planner."""

    forest_seed: int = 12
    wind: str = "zero"
    seed: int = 0
    planner: str = "funnel"


FLIGHT3D = Flight3DSpec()


@dataclass(frozen=True)
class Flight3DFigures:
    """What :func:`make_figures3d` wrote and flew."""

    paths: tuple[Path, ...]
    log: object  # the FlightLog
    forest: object
    settings: object  # the FlightSettings flown
    one_at_a_time: bool


def flight_settings_for(library):
    """``(ForestSettings, FlightSettings, one_at_a_time)``: the library's stored
    settings, the flight's with :data:`ONE_AT_A_TIME` if none of its funnel pairs
    compose."""
    from funnelkit.config.flight import parse_flight_settings, settings_from_config_text

    forest_settings, stored = settings_from_config_text(library.config_yaml)
    if library.composable.any():
        return forest_settings, stored, False
    flight = parse_flight_settings({**dataclasses.asdict(stored), **ONE_AT_A_TIME})
    return forest_settings, flight, True


def fly_figure3d(library, spec: Flight3DSpec = FLIGHT3D):
    """Fly ``spec`` with ``library``; returns ``(forest, log, settings, one_at_a_time)``."""
    from funnelkit.models import MODELS
    from funnelkit.online.simulation.simulate import Flight
    from funnelkit.online.world.forest3d import generate_any_forest

    forest_settings, flight, one = flight_settings_for(library)
    forest = generate_any_forest(forest_settings, spec.forest_seed,
                                 MODELS[library.model].progress_axis)
    log = Flight(library, forest, flight, spec.planner, spec.wind, spec.seed).run()
    return forest, log, flight, one


def flight_title(spec: Flight3DSpec, log, one_at_a_time: bool) -> str:
    how = ("horizon 1, nominal look-ahead: each funnel certified from where it is entered"
           if one_at_a_time else "the library's flight settings")
    return (f"{spec.planner} planner through seed{spec.forest_seed}, wind {spec.wind}: "
            f"{log.outcome} at t = {log.time:.1f} s, {len(log.flown)} funnels flown\n({how})")


def make_figures3d(out_dir, library_path, spec: Flight3DSpec = FLIGHT3D,
                   frames: int | None = None) -> Flight3DFigures:
    """Write :data:`FIGURES3D_FILES` into ``out_dir`` (which must exist)."""
    from funnelkit.library.io import read_library
    from funnelkit.plots.animation import MAX_FRAMES, animate_flight
    from funnelkit.plots.flight3d import plot_flight3d
    from funnelkit.plots.library import plot_library

    library = read_library(library_path)
    forest, log, flight, one = fly_figure3d(library, spec)
    out_dir = Path(out_dir)
    title = flight_title(spec, log, one)
    names = [out_dir / name for name in FIGURES3D_FILES]
    plot_library(library, names[0])
    plot_flight3d(names[1], library, forest, log, title)
    sensing = (flight.sensor_range_m, math.radians(flight.sensor_half_angle_deg))
    animate_flight(names[2], library, forest, log, sensing=sensing, title=title,
                   frames=MAX_FRAMES if frames is None else frames)
    return Flight3DFigures(tuple(names), log, forest, flight, one)
