"""Online commands: ``forest`` (write a generated forest) and ``fly``."""

from __future__ import annotations

import re
import time
import traceback
from pathlib import Path
from typing import Optional

import numpy as np
import typer

from funnelkit.cli.common import app, ascii_int, guarded
from funnelkit.core.errors import (
    ConfigError,
    FunnelkitError,
    InternalError,
    LibraryFormatError,
    NumericalError,
    shown,
)
from funnelkit.core.limits import MAX_SEED
from funnelkit.library.shipped import DEFAULT_LIBRARY

LIBRARY_HELP = "The funnel library: a .h5 path, or a shipped name (funnelkit libraries)."
#: ``seedN``; \d, which matches any Unicode digit, so that ``seed١٢`` is refused by
#: :func:`~funnelkit.config.numtext.parse_int` rather than taken for a file name.
SEED_SPEC = re.compile(r"seed(\d+)")


def _settings(library_path: Optional[Path], config: Optional[Path], library=None):
    """Forest and flight settings: the config stored in the library, or ``config``."""
    from funnelkit.config.flight import settings_from_config_text

    if config is not None:
        from funnelkit.config.build import read_config_text

        return settings_from_config_text(read_config_text(config), str(config))
    if library is None and library_path is not None:  # a missing library is an error,
        from funnelkit.library.io import read_library  # not a silent fall-back to the defaults

        library = read_library(library_path)
    return settings_from_config_text(library.config_yaml if library is not None else "")


def _seed_of(option: str, spec: str):
    """N of ``seedN`` (0 <= N <= MAX_SEED), or None if ``spec`` is not of that form."""
    from funnelkit.config.numtext import parse_int

    match = SEED_SPEC.fullmatch(spec)
    if not match:
        return None
    try:
        seed = parse_int(match.group(1))
    except ValueError:
        raise ConfigError(option, f"expected seedN with N in ASCII digits (0-9), found "
                          f"{shown(spec)}") from None
    if seed > MAX_SEED:
        raise ConfigError(option, f"expected a seed of at most {MAX_SEED}, found {shown(spec)}")
    return seed


def _generate(settings, seed: int, progress_axis: int):
    """The seeded forest of ``settings``: 2-D, or 3-D for a 3-D model's settings."""
    from funnelkit.online.world.forest3d import generate_any_forest

    return generate_any_forest(settings, seed, progress_axis)


def _forest(spec: str, settings, progress_axis: int = 1, dimension: int = 2):
    from funnelkit.online.world.forestio import AXES, load_forest

    seed = _seed_of("--forest", spec)
    if seed is not None:
        return _generate(settings, seed, progress_axis), spec
    path = Path(spec)
    if path.suffix.lower() != ".json" and not path.exists():
        raise ConfigError("--forest", f"expected seedN or a forest .json file, found {shown(spec)}")
    forest = load_forest(path, dimension=dimension)
    if forest.progress_axis != progress_axis:
        raise ConfigError("--forest", f"{path.name} is a forest progressing along "
                          f"{AXES[forest.progress_axis]}, but this library's model flies along "
                          f"{AXES[progress_axis]}")
    return forest, path.name


def _progress_axis(library_path, config=None, library=None) -> int:
    """The progress axis of the model of a library (or of a build config's ``model:``)."""
    from funnelkit.models import MODELS

    if config is not None:
        from funnelkit.config.build import read_config_text
        from funnelkit.config.yamltext import load_yaml

        data = load_yaml(read_config_text(config), str(config))
        name = data.get("model", "plane2d") if isinstance(data, dict) else "plane2d"
        return MODELS[name].progress_axis if name in MODELS else 1
    if library is None:
        from funnelkit.library.io import read_library

        library = read_library(library_path)
    return MODELS[library.model].progress_axis


def _resolved(library, config):
    """``(library, config)`` as files: the config if given (a path or a shipped name),
    else the library (a path or a shipped name), which is read only then."""
    from funnelkit.library.shipped import resolve_config, resolve_library

    if config is not None:
        return library, resolve_config(config)
    return resolve_library(library), None


def _choice(option: str, value: str, options) -> str:
    if value not in options:
        raise ConfigError(option, f"expected one of {', '.join(options)}, found {shown(value)}")
    return value


@app.command("forest")
def forest_command(
    spec: str = typer.Argument(..., help="seedN: generate the forest from seed N."),
    out: Path = typer.Option(..., "-o", "--out", help="The forest JSON file to write."),
    library: Path = typer.Option(
        DEFAULT_LIBRARY, "--library", help="Read the forest: settings from this library's config "
        "(a .h5 path, or a shipped name)."
    ),
    config: Optional[Path] = typer.Option(
        None, "--config", help="Read the forest: settings from this YAML instead (a path, or a "
        "shipped name)."
    ),
    force: bool = typer.Option(False, "--force", help="Overwrite OUT even if not a forest."),
) -> None:
    """Write the forest that ``fly --forest seedN`` would fly through."""
    with guarded():
        from funnelkit.library.outputs import check_output_file
        from funnelkit.online.world.forestio import save_forest

        seed = _seed_of("SPEC", spec)
        if seed is None:
            raise ConfigError("SPEC", f"expected seedN (e.g. seed42), found {shown(spec)}")
        check_output_file(out, "forest", force)
        library, config = _resolved(library, config)
        forest_settings, _ = _settings(library, config)
        axis = _progress_axis(library, config)
        forest = _generate(forest_settings, seed, axis)
        save_forest(forest, out)
        what = "obstacles (3-D)" if getattr(forest, "dimension", 2) == 3 else "trees"
        typer.echo(f"{out}: {len(forest)} {what}, goal at {'xyz'[forest.progress_axis]} = "
                   f"{forest.goal:g} m")


def _new_run_folder(planner: str, wind: str, forest: str, seed: int) -> Path:
    stamp = time.strftime("%Y%m%d-%H%M%S")
    base = Path("runs") / f"{stamp}-{planner}-{wind}-{forest}-s{seed}"
    path, k = base, 1
    while path.exists():
        k += 1
        path = Path(f"{base}-{k}")
    return path


def _write_run(folder: Path, metrics: dict, log, picture) -> None:
    """metrics.json, flight.csv and (``picture = (library, forest)``) flight.png; on a
    failure, the files written here (and the folder, if made here) are removed."""
    from funnelkit.library.outputs import output_folder
    from funnelkit.online.simulation.report import write_flight_csv, write_metrics

    with output_folder(folder):
        write_metrics(folder / "metrics.json", metrics)
        write_flight_csv(folder / "flight.csv", log)
        if picture is not None:
            from funnelkit.plots.flight import plot_flight

            plot_flight(folder / "flight.png", *picture, log)


@app.command("fly")
def fly_command(
    library: Path = typer.Option(DEFAULT_LIBRARY, "--library", help=LIBRARY_HELP),
    forest: str = typer.Option("seed42", "--forest", help="seedN or a forest .json file."),
    wind: str = typer.Option("zero", "--wind", help="zero, random, right, left or adversarial."),
    planner: str = typer.Option("funnel", "--planner", help="funnel (Algorithm 1) or nominal."),
    seed: int = typer.Option(
        0, "--seed", parser=ascii_int(0, MAX_SEED), help="Seed of the random wind and speed (>= 0)."
    ),
    out: Optional[Path] = typer.Option(None, "--out", help="Output folder (default: runs/...)."),
    objective: Optional[str] = typer.Option(
        None, "--objective", help="progress or margin (default: from config)."
    ),
    allow_unverified: bool = typer.Option(
        False, "--allow-unverified", help="Fly a library with unverified funnels."
    ),
    config: Optional[Path] = typer.Option(
        None, "--config", help="Take forest:/flight: from this YAML (a path, or a shipped name)."
    ),
    plot: bool = typer.Option(True, "--plot/--no-plot", help="Draw flight.png."),
    force: bool = typer.Option(
        False, "--force", help="Write into --out even if it is not a run folder."
    ),
    animate: Optional[Path] = typer.Option(
        None, "--animate", help="Also write an animation of the flight to this .gif file "
        "(3-D libraries; about a minute for a 20 s flight)."
    ),
) -> None:
    """Plan and fly through a forest with Algorithm 1; write metrics, CSV and a picture.

    Exit code: 0 goal, 1 collision or left_forest, 4 no_safe_plan, 5 timeout; 2 bad input,
    3 numerical failure, 70 internal error.
    """
    code = 0
    with guarded():
        code = _fly(
            library, forest, wind, planner, seed, out, objective, allow_unverified, config, plot,
            force, animate,
        )
    raise typer.Exit(code)


def _unverified_funnels(library, library_path, allow_unverified: bool) -> list[str]:
    """The names of the library's unverified funnels; refused unless allowed."""
    unverified = [f.name for f in library.funnels if not f.verified]
    if unverified and not allow_unverified:
        raise LibraryFormatError(
            library_path,
            f"{len(unverified)} funnel(s) not verified ({', '.join(unverified[:4])}"
            f"{', ...' if len(unverified) > 4 else ''}); rebuild them or pass --allow-unverified",
        )
    return unverified


def _raise_crash(failure: Exception, t: float, error: str, metrics_path: Path) -> None:
    """A flight that crashed (its metrics written) as the error the CLI reports:
    funnelkit's own as it is, arithmetic as numerical, anything else internal."""
    if isinstance(failure, FunnelkitError):
        raise failure
    if isinstance(failure, (ArithmeticError, np.linalg.LinAlgError)):
        raise NumericalError(
            "flight",
            f"crashed at t = {t:.3f} s ({error})",
            f"metrics in {metrics_path}",
        )
    raise InternalError(  # a bug, not a numerical failure: exit code 70
        f"internal error: the flight crashed at t = {t:.3f} s ({error}); "
        f"metrics in {metrics_path}; rerun with `funnelkit --debug ...` for the "
        "traceback"
    ) from failure


def _check_animation(animate, three_d: bool, force: bool):
    """The ``--animate`` path, checked before the flight: a new (or our) .gif, 3-D only."""
    if animate is None:
        return None
    from funnelkit.library.outputs import check_output_file

    if not three_d:
        raise ConfigError("--animate", "animations are drawn for 3-D flights only; this "
                          "library's model flies in 2-D (flight.png shows the flight)")
    if Path(animate).suffix.lower() != ".gif":
        raise ConfigError("--animate", f"expected a .gif file, found {shown(str(animate))}")
    return check_output_file(animate, "gif", force)


def _write_animation(path, library, forest, log, flight_settings) -> None:
    import math

    from funnelkit.plots.animation import animate_flight

    sensing = (flight_settings.sensor_range_m, math.radians(flight_settings.sensor_half_angle_deg))
    animate_flight(path, library, forest, log, sensing=sensing)


def _fly(
    library_path, forest_spec, wind, planner, seed, out, objective, allow_unverified, config, plot,
    force=False, animate=None,
) -> int:
    from funnelkit.core.choices import OBJECTIVES
    from funnelkit.library.io import file_sha256, read_library
    from funnelkit.library.shipped import resolve_config, resolve_library
    from funnelkit.online.simulation.report import EXIT_CODES, flight_metrics
    from funnelkit.online.simulation.simulate import PLANNERS, Flight
    from funnelkit.online.simulation.wind import WIND_MODES

    _choice("--wind", wind, WIND_MODES)
    _choice("--planner", planner, PLANNERS)
    if objective is not None:
        _choice("--objective", objective, OBJECTIVES)
    library_path = resolve_library(library_path)
    if config is not None:
        config = resolve_config(config)
    library = read_library(library_path)
    unverified = _unverified_funnels(library, library_path, allow_unverified)
    from funnelkit.library.outputs import check_output_folder

    forest_settings, flight_settings = _settings(library_path, config, library)
    from funnelkit.models import MODELS

    forest, forest_label = _forest(
        forest_spec, forest_settings, _progress_axis(library_path, library=library),
        len(MODELS[library.model].position),
    )
    three_d = getattr(forest, "dimension", 2) == 3
    animate = _check_animation(animate, three_d, force)
    folder = Path(out) if out is not None else _new_run_folder(planner, wind, forest_label, seed)
    check_output_folder(folder, "run", force)
    flight = Flight(library, forest, flight_settings, planner, wind, seed, objective)
    extra = {
        "library": str(library_path),
        "control_rate_hz": flight_settings.control_rate_hz,
        "sim_step_s": flight_settings.sim_step_s,
        "horizon": flight_settings.horizon,
        "sensor_range_m": flight_settings.sensor_range_m,
        **({"goal": forest.goal} if three_d else {"goal_y": forest.goal_y}),
        "input_min": list(library.input_min),
        "input_max": list(library.input_max),
        "unverified_funnels": unverified,
    }
    sha = file_sha256(library_path)
    failure = None
    try:
        log = flight.run()
    except Exception as exc:  # a crash mid-flight still leaves its metrics
        log = flight.log
        log.outcome = "error"
        log.known = flight.sensor.indices
        extra["error"] = f"{type(exc).__name__}: {exc}".replace("\n", " ")
        extra["traceback"] = traceback.format_exc().splitlines()[-6:]
        failure = exc
    metrics = flight_metrics(
        log, forest=forest_label, library_sha256=sha, trees_total=len(forest), extra=extra
    )
    _write_run(folder, metrics, log, (library, forest) if plot else None)
    if animate is not None and log.rows:
        _write_animation(animate, library, forest, log, flight_settings)
    if failure is not None:
        _raise_crash(failure, log.time, extra["error"], folder / "metrics.json")
    for warning in log.warnings:
        typer.echo(f"warning: {warning}", err=True)
    plan = metrics["plan_time_ms"]
    timing = (
        f"replan median {plan['median']:.2f} ms, max {plan['max']:.2f} ms" if plan["median"] else ""
    )
    typer.echo(
        f"{log.outcome}: {planner} planner, wind {wind}, forest {forest_label}, "
        f"t = {log.time:.2f} s, funnel exits {log.funnel_exits}, {log.replans} replans, "
        f"{timing} -> {folder}"
    )
    if animate is not None and log.rows:
        typer.echo(f"wrote {animate}")
    return EXIT_CODES[log.outcome]
