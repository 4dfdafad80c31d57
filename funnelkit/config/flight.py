"""The ``forest:`` and ``flight:`` sections of the YAML config, validated.

The build passes these sections through untouched; the library stores the
config text (root attribute ``config_yaml``), so the online side reads them
from the library and falls back to the defaults below for anything absent.
Every problem is a ConfigError naming the dotted key.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from funnelkit.config.section import Section
from funnelkit.core.choices import CHECK_MODES, LOOK_AHEAD, OBJECTIVES, PREVIEW_CHAINS
from funnelkit.core.errors import ConfigError, shown
from funnelkit.core.limits import (
    MAX_COORDINATE_M,
    MAX_FOREST_VERTICES,
    MAX_PLANT_STEPS,
    MAX_TREES,
    MAX_VERTICES,
)

#: Smallest tree radius (m) a generated forest may ask for (smaller polygons degenerate).
MIN_TREE_RADIUS_M = 1e-3


@dataclass(frozen=True)
class ForestSettings:
    """A corridor ``x in [-width/2, width/2]``, ``y in [0, length]`` (metres)."""

    corridor_width_m: float = 30.0
    length_m: float = 100.0
    goal_y_m: float | None = None  # None: the end of the corridor, y = length_m
    density_per_m2: float = 0.006
    tree_radius_m: tuple[float, float] = (0.5, 1.5)
    vertices: tuple[int, int] = (4, 8)
    clear_zone_m: float = 12.0


@dataclass(frozen=True)
class FlightSettings:
    """Planner, sensor and simulation settings (seconds, metres, hertz)."""

    control_rate_hz: float = 100.0
    sim_step_s: float = 0.001
    horizon: int = 2
    preview: int = 1
    improve_every_s: float = 0.1
    sensor_range_m: float = 30.0
    max_time_s: float = 30.0
    objective: str = "progress"
    look_ahead: str = "prefer-outlet"
    collision_check: str = "prune"
    margin_cap: float = 9.0
    nominal_clearance_cap_m: float = 5.0
    wind_correlation_s: float = 0.5
    wind_bias: float = 0.6
    preview_chain: str = "composable"
    #: The 3-D sensor's half field of view about the model's sensor direction (deg;
    #: 90: the half-ball, the 2-D sensor's half-disc one dimension up).
    sensor_half_angle_deg: float = 90.0
    #: Shift a colliding first funnel (position, and heading where the placement
    #: turns) until it clears, the state kept in its inlet (sec. 6.2; funnel
    #: planner, 2-D workspaces; :mod:`funnelkit.online.planning.shift`).
    shift: bool = False


def _range(section: Section, name: str, default, *, integer=False, positive=True):
    value = section.get(name, list(default))
    key = section.key(name)
    kind = int if integer else (int, float)
    if isinstance(value, kind) and not isinstance(value, bool):
        value = [value, value]
    if (
        not isinstance(value, (list, tuple))
        or len(value) != 2
        or any(isinstance(v, bool) or not isinstance(v, kind) for v in value)
    ):
        what = "integers" if integer else "numbers"
        raise ConfigError(
            key, f"expected a number or a list [min, max] of {what}, found {shown(value)}"
        )
    lo, hi = value
    if not (math.isfinite(lo) and math.isfinite(hi)) or lo > hi or (positive and lo <= 0):
        raise ConfigError(key, f"expected 0 < min <= max, found {shown(value)}")
    return (int(lo), int(hi)) if integer else (float(lo), float(hi))


def parse_forest_settings(data) -> ForestSettings:
    section = Section(data, "forest")
    length = section.number("length_m", ForestSettings.length_m, positive=True)
    settings = ForestSettings(
        corridor_width_m=section.number(
            "corridor_width_m", ForestSettings.corridor_width_m, positive=True
        ),
        length_m=length,
        goal_y_m=section.number("goal_y_m", length, positive=True)
        if "goal_y_m" in (data or {})
        else None,
        density_per_m2=section.number(
            "density_per_m2", ForestSettings.density_per_m2, nonnegative=True
        ),
        tree_radius_m=_range(section, "tree_radius_m", ForestSettings.tree_radius_m),
        vertices=_range(section, "vertices", ForestSettings.vertices, integer=True),
        clear_zone_m=section.number("clear_zone_m", ForestSettings.clear_zone_m, nonnegative=True),
    )
    section.finish()
    if settings.vertices[0] < 3:
        raise ConfigError("forest.vertices", "expected at least 3 vertices per tree")
    if settings.vertices[1] > MAX_VERTICES:
        raise ConfigError(
            "forest.vertices", f"expected at most {MAX_VERTICES} vertices per tree, found "
            f"{settings.vertices[1]}"
        )
    if settings.clear_zone_m >= settings.length_m:
        raise ConfigError("forest.clear_zone_m", "expected a clear zone shorter than length_m")
    # Every vertex of a generated tree lies within the limit a forest file is read with.
    radius = settings.tree_radius_m[1]
    for key, value in (
        ("corridor_width_m", 0.5 * settings.corridor_width_m + radius),
        ("length_m", settings.length_m + radius),
        ("goal_y_m", settings.goal_y_m or 0.0),
    ):
        if value > MAX_COORDINATE_M:
            raise ConfigError(
                f"forest.{key}", f"expected trees and goal within {MAX_COORDINATE_M:g} m of the "
                f"start, found {value:g} m"
            )
    if settings.tree_radius_m[0] < MIN_TREE_RADIUS_M:
        raise ConfigError("forest.tree_radius_m", f"expected radii of at least "
                          f"{MIN_TREE_RADIUS_M:g} m, found {settings.tree_radius_m[0]:g}")
    check_forest_size(settings, "forest.density_per_m2")
    return settings


def expected_trees(settings) -> float:
    """The mean tree (obstacle) count of a forest generated with ``settings`` (2-D
    :class:`ForestSettings` or 3-D ``Forest3DSettings``: density per m^2 of floor)."""
    width = getattr(settings, "corridor_width_m", None) or settings.width_m
    area = width * (settings.length_m - settings.clear_zone_m)
    return settings.density_per_m2 * area


def check_forest_size(settings: ForestSettings, key: str) -> None:
    """Refuse settings whose forests would exceed the tree or vertex limits
    (:mod:`funnelkit.core.limits`); ``key`` names the option or config key to blame."""
    # The Poisson count exceeds its mean by 6 standard deviations with odds below 1e-9,
    # so a forest these settings pass is (almost surely) one a forest file may hold.
    mean = expected_trees(settings)
    trees = mean + 6.0 * math.sqrt(mean)
    width = getattr(settings, "corridor_width_m", None) or settings.width_m
    if trees > MAX_TREES:
        raise ConfigError(
            key,
            f"a {width:g} m x {settings.length_m:g} m forest at "
            f"{settings.density_per_m2:g} trees/m^2 holds about {mean:.3g} trees; the limit "
            f"is {MAX_TREES:,}",
        )
    if trees * settings.vertices[1] > MAX_FOREST_VERTICES:
        raise ConfigError(
            key,
            f"about {trees:.3g} trees of up to {settings.vertices[1]} vertices exceed the "
            f"limit of {MAX_FOREST_VERTICES:,} vertices per forest",
        )


def parse_flight_settings(data) -> FlightSettings:
    section = Section(data, "flight")
    d = FlightSettings
    settings = FlightSettings(
        control_rate_hz=section.number("control_rate_hz", d.control_rate_hz, positive=True),
        sim_step_s=section.number("sim_step_s", d.sim_step_s, positive=True),
        horizon=section.integer("horizon", d.horizon, minimum=1),
        preview=section.integer("preview", d.preview, minimum=0),
        improve_every_s=section.number("improve_every_s", d.improve_every_s, nonnegative=True),
        sensor_range_m=section.number("sensor_range_m", d.sensor_range_m, positive=True),
        max_time_s=section.number("max_time_s", d.max_time_s, positive=True),
        objective=section.choice("objective", OBJECTIVES, d.objective),
        look_ahead=section.choice("look_ahead", LOOK_AHEAD, d.look_ahead),
        collision_check=section.choice("collision_check", CHECK_MODES, d.collision_check),
        margin_cap=section.number("margin_cap", d.margin_cap, positive=True),
        nominal_clearance_cap_m=section.number(
            "nominal_clearance_cap_m", d.nominal_clearance_cap_m, positive=True
        ),
        wind_correlation_s=section.number(
            "wind_correlation_s", d.wind_correlation_s, positive=True
        ),
        wind_bias=section.number("wind_bias", d.wind_bias, nonnegative=True),
        preview_chain=section.choice("preview_chain", PREVIEW_CHAINS, d.preview_chain),
        sensor_half_angle_deg=section.number(
            "sensor_half_angle_deg", d.sensor_half_angle_deg, positive=True
        ),
        shift=section.boolean("shift", d.shift),
    )
    section.finish()
    if settings.sensor_half_angle_deg > 90.0:
        raise ConfigError("flight.sensor_half_angle_deg",
                          f"expected at most 90 degrees, found {settings.sensor_half_angle_deg:g}")
    if settings.horizon > 4:
        raise ConfigError(
            "flight.horizon", f"expected at most 4 funnels ahead, found {settings.horizon}"
        )
    if settings.wind_bias > 1.0:
        raise ConfigError(
            "flight.wind_bias", f"expected a fraction in [0, 1], found {settings.wind_bias}"
        )
    if settings.sim_step_s > 1.0 / settings.control_rate_hz:
        raise ConfigError("flight.sim_step_s", "expected a step no longer than the control period")
    steps = settings.max_time_s / settings.sim_step_s
    if steps > MAX_PLANT_STEPS:
        raise ConfigError(
            "flight.max_time_s",
            f"max_time_s / sim_step_s = {steps:.3g} integration steps; the limit is "
            f"{MAX_PLANT_STEPS:,} per flight",
        )
    return settings


@dataclass(frozen=True)
class Forest3DSettings:
    """A generated 3-D forest (metres).  The flight starts at the origin,
    ``start_height_m`` above the floor; obstacles stand in ``x in [clear_zone_m,
    length_m]`` (progress along +x), ``|y| <= width_m / 2``.  ``density_per_m2``:
    obstacles per m^2 of that floor, a ``trunk_fraction`` of them trunks."""

    length_m: float = 40.0
    width_m: float = 12.0
    height_m: float = 6.0
    start_height_m: float = 3.0
    clear_zone_m: float = 4.0
    start_margin_m: float = 2.0
    density_per_m2: float = 0.08
    trunk_fraction: float = 0.5
    trunk_radius_m: tuple[float, float] = (0.2, 0.5)
    vertices: tuple[int, int] = (5, 8)
    branch_length_m: tuple[float, float] = (1.5, 4.0)
    branch_thickness_m: tuple[float, float] = (0.2, 0.6)
    goal_m: float | None = None

    def __post_init__(self):
        def need(ok, key, problem):
            if not ok:
                raise ConfigError(f"forest.{key}", problem)

        for key in ("length_m", "width_m", "height_m", "start_height_m", "start_margin_m"):
            value = getattr(self, key)
            need(math.isfinite(value) and value > 0, key, f"expected a positive number, "
                 f"found {value!r}")
        need(0 <= self.clear_zone_m < self.length_m, "clear_zone_m",
             "expected 0 <= clear_zone_m < length_m")
        need(self.start_height_m < self.height_m, "start_height_m",
             "expected the start below the ceiling (start_height_m < height_m)")
        need(0 <= self.density_per_m2 <= 100, "density_per_m2", "expected 0 to 100 per m^2")
        need(0 <= self.trunk_fraction <= 1, "trunk_fraction", "expected a fraction in [0, 1]")
        for key in ("trunk_radius_m", "branch_length_m", "branch_thickness_m"):
            lo, hi = getattr(self, key)
            need(0 < lo <= hi, key, f"expected 0 < low <= high, found [{lo!r}, {hi!r}]")
        need(3 <= self.vertices[0] <= self.vertices[1] <= 64, "vertices",
             "expected 3 <= low <= high <= 64")
        need(self.goal_m is None or 0 < self.goal_m, "goal_m", "expected a goal ahead (> 0)")


def forest_dimension_of(data) -> int:
    """How many position coordinates the config's ``model:`` flies in (2 without one)."""
    from funnelkit.models import MODELS

    name = data.get("model", "plane2d") if isinstance(data, dict) else "plane2d"
    return len(MODELS[name].position) if name in MODELS else 2


def parse_forest3d_settings(data):
    """The ``forest:`` section of a 3-D model's config: the fields of
    :class:`~funnelkit.online.world.forest3d.Forest3DSettings` (which validates them)."""
    import dataclasses

    section = Section(data, "forest")
    values = {}
    for f in dataclasses.fields(Forest3DSettings):
        default = f.default
        if isinstance(default, tuple):
            values[f.name] = _range(section, f.name, default, integer=isinstance(default[0], int))
        elif f.name == "goal_m":
            if "goal_m" in (data or {}):
                values[f.name] = section.number("goal_m", 1.0, positive=True)
        else:
            values[f.name] = section.number(f.name, default, nonnegative=True)
    section.finish()
    return Forest3DSettings(**values)


def parse_forest_section(data: dict):
    """The ``forest:`` section of a whole config, 2-D or 3-D by its ``model:``."""
    if forest_dimension_of(data) == 3:
        return parse_forest3d_settings(data.get("forest"))
    return parse_forest_settings(data.get("forest"))


def settings_from_config_text(
    text: str, where: str = "<the config stored in the library>"
) -> tuple[ForestSettings, FlightSettings]:
    """Read the ``forest:`` and ``flight:`` sections of a config's YAML text."""
    from funnelkit.config.yamltext import load_yaml

    data = load_yaml(text, where) if text else {}
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise ConfigError("<root>", "expected a mapping")
    return parse_forest_section(data), parse_flight_settings(data.get("flight"))
