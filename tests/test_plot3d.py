"""Pictures of 3-D libraries and flights: the files are written, each view shows
the coordinates it names (the side view's y-data is z), the shadows hold the
funnel's sampled states, and the GIF has several frames whose path is flight.csv's.

The 3-D flights use the hand-written trim library of
``benchmarks/quad3d_trim_library.py`` (a chain of funnels; not certified), the
library pictures the shipped ``quad3d`` (it will be rebuilt: nothing here names
or counts its funnels).
"""

from __future__ import annotations

import csv
import dataclasses
import importlib.util
import math
from pathlib import Path

import numpy as np
import pytest
from cli_helpers import assert_one_line_error, funnelkit
from matplotlib.path import Path as MplPath
from PIL import Image

from funnelkit.config.flight import settings_from_config_text
from funnelkit.library.io import read_library, write_library
from funnelkit.online.simulation.report import write_flight_csv
from funnelkit.online.simulation.simulate import Flight
from funnelkit.online.world.forest3d import generate_forest3d
from funnelkit.plots.animation import animate_flight, build_animation, replay_sensing
from funnelkit.plots.figures3d import ONE_AT_A_TIME, flight_settings_for
from funnelkit.plots.flight3d import draw_flight3d, flown_shadows, plot_flight3d
from funnelkit.plots.library import draw_library

ROOT = Path(__file__).resolve().parents[1]
QUAD3D = ROOT / "libraries" / "quad3d.h5"
#: flight.csv holds 9 significant digits.
CSV_TOL = 1e-8
#: Sampled states project inside a shadow's outline up to the polygon's chord
#: error (36 points: 1 - cos(pi / 36) of the radius) and rounding.
OUTLINE_TOL = 1 - math.cos(math.pi / 36) + 1e-9
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def _trim_library():
    spec = importlib.util.spec_from_file_location(
        "quad3d_trim_library", ROOT / "benchmarks" / "quad3d_trim_library.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.trim_library()


@pytest.fixture(scope="module")
def flight3d():
    """A short trim-library flight: ``(library, forest, log, settings)``."""
    library = _trim_library()
    forest_settings, flight = settings_from_config_text(library.config_yaml)
    flight = dataclasses.replace(flight, max_time_s=3.0)
    forest = generate_forest3d(dataclasses.replace(forest_settings, length_m=10.0), 0)
    log = Flight(library, forest, flight, "funnel", "zero", 0).run()
    assert len(log.flown) >= 2 and len(log.rows) > 10
    return library, forest, log, flight


def _path_lines(ax):
    """The lines of an axes that are paths (more than one point)."""
    return [line for line in ax.get_lines() if len(line.get_xdata()) > 1]


# -- the library ----------------------------------------------------------------------

def test_the_3d_library_shows_top_and_side_views_of_every_funnel():
    library = read_library(QUAD3D)
    fig = draw_library(library)
    axes = fig.axes
    assert len(axes) == 4  # (trajectories, shadows) x (top, side)
    expect = {0: (0, 1, "y (m)"), 1: (0, 1, "y (m)"), 2: (0, 2, "z (m)"), 3: (0, 2, "z (m)")}
    for k, (i, j, label) in expect.items():
        ax = axes[k]
        assert ax.get_xlabel() == "x (m)" and ax.get_ylabel() == label
        assert ("top view" if j == 1 else "side view") in ax.get_title()
        drawn = [line for line in _path_lines(ax) if line.get_linestyle() == "-"]
        assert len(drawn) == len(library.funnels)
        for line, funnel in zip(drawn, library.funnels):
            np.testing.assert_array_equal(line.get_xdata(), funnel.x0[:, i])
            np.testing.assert_array_equal(line.get_ydata(), funnel.x0[:, j])


def test_funnelkit_plot_writes_a_3d_library(tmp_path):
    result = funnelkit("plot", QUAD3D, "-o", tmp_path / "lib.png", cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    data = (tmp_path / "lib.png").read_bytes()
    assert data[:8] == PNG_MAGIC and len(data) > 20_000


# -- a flight -------------------------------------------------------------------------

def test_each_view_of_a_flight_shows_its_coordinates(flight3d, tmp_path):
    library, forest, log, _ = flight3d
    rows = np.array([r[1:4] for r in log.rows], dtype=float)
    fig = draw_flight3d(library, forest, log)
    top, side, view3d = fig.axes[:3]
    for ax, j, label in ((top, 1, "y (m)"), (side, 2, "z (m)")):
        assert ax.get_ylabel() == label and ax.get_xlabel() == "x (m)"
        paths = [line for line in _path_lines(ax) if len(line.get_xdata()) == len(rows)]
        assert len(paths) == 1
        np.testing.assert_array_equal(paths[0].get_xdata(), rows[:, 0])
        np.testing.assert_array_equal(paths[0].get_ydata(), rows[:, j])
    (line,) = [line for line in view3d.get_lines() if len(line.get_data_3d()[0]) == len(rows)]
    np.testing.assert_array_equal(np.array(line.get_data_3d()).T, rows)
    assert top.get_xlim()[1] >= forest.goal  # the goal region is in view
    plot_flight3d(tmp_path / "flight.png", library, forest, log)
    assert (tmp_path / "flight.png").read_bytes()[:8] == PNG_MAGIC


def test_shadows_hold_the_funnels_states_as_placed(flight3d):
    """States sampled in each flown funnel (the full 12-D ellipsoid), moved to the
    world by the placement and pushed by up to the body radius, project inside
    the drawn outlines; the outlines reach the closed-form support function."""
    library, _, log, _ = flight3d
    position = [0, 1, 2]
    shadows = flown_shadows(library, log.flown, position)
    rng = np.random.default_rng(7)
    grow = 0.25
    checked = 0
    for shadow in shadows[:: max(1, len(shadows) // 12)]:
        index, placement = log.flown[shadow.flown][:2]
        funnel = library.funnels[index]
        k = int(np.argmin(np.abs(funnel.t - funnel.t[0] - (shadow.time - log.flown[
            shadow.flown][2]))))
        w, Q = np.linalg.eigh(funnel.S[k])
        u = rng.standard_normal((400, 12))
        u *= rng.uniform(0, 1, (400, 1)) ** (1 / 12) / np.linalg.norm(u, axis=1, keepdims=True)
        states = funnel.x0[k] + np.sqrt(funnel.rho[k]) * u @ ((Q / np.sqrt(w)) @ Q.T)
        ball = rng.standard_normal((400, 3))
        ball *= grow * rng.uniform(0, 1, (400, 1)) / np.linalg.norm(ball, axis=1, keepdims=True)
        world = placement.to_world(states[:, position]) + ball
        for axes in ((0, 1), (0, 2)):
            outline = shadow.outline(axes, grow=grow)
            center = outline.mean(axis=0)
            scale = 1 + OUTLINE_TOL
            inside = MplPath(center + (outline - center) * scale).contains_points(
                world[:, list(axes)])
            assert inside.all()
            d = np.array([1.0, 1.0]) / math.sqrt(2)
            M = funnel.rho[k] * np.linalg.inv(funnel.S[k])[np.ix_(list(axes), list(axes))]
            support = math.sqrt(d @ M @ d) + grow + float(
                placement.to_world(funnel.x0[k][position])[list(axes)] @ d)
            assert abs(np.max(outline @ d) - support) <= OUTLINE_TOL * (support - float(
                placement.to_world(funnel.x0[k][position])[list(axes)] @ d))
            checked += 1
    assert checked >= 4


# -- the animation --------------------------------------------------------------------

def test_the_gif_has_frames_and_its_path_is_flight_csv(flight3d, tmp_path):
    library, forest, log, flight = flight3d
    sensing = (flight.sensor_range_m, math.radians(flight.sensor_half_angle_deg))
    path = animate_flight(tmp_path / "flight.gif", library, forest, log, frames=4,
                          sensing=sensing)
    with Image.open(path) as gif:
        assert gif.format == "GIF" and gif.n_frames == 4
    write_flight_csv(tmp_path / "flight.csv", log)
    with open(tmp_path / "flight.csv", newline="") as handle:
        table = list(csv.DictReader(handle))
    csv_path = np.array([[float(r[c]) for c in ("x", "y", "z")] for r in table])
    animation = build_animation(library, forest, log, frames=4)
    last = len(animation.rows_shown) - 1
    assert animation.rows_shown[last] == len(table)
    animation.show(last)
    top, side, view3d = animation.paths
    np.testing.assert_allclose(np.array(view3d.get_data_3d()).T, csv_path, rtol=CSV_TOL,
                               atol=CSV_TOL)
    np.testing.assert_allclose(np.column_stack(top.get_data()), csv_path[:, :2], rtol=CSV_TOL,
                               atol=CSV_TOL)
    np.testing.assert_allclose(np.column_stack(side.get_data()), csv_path[:, [0, 2]],
                               rtol=CSV_TOL, atol=CSV_TOL)
    animation.show(0)
    assert len(animation.paths[-1].get_data_3d()[0]) < len(table)


def test_the_replayed_sensor_ends_with_the_flights_known_obstacles(flight3d):
    library, forest, log, flight = flight3d
    known = replay_sensing(library, forest, log, (flight.sensor_range_m,
                                                  math.radians(flight.sensor_half_angle_deg)))
    assert np.array_equal(np.flatnonzero(known[-1]), np.sort(np.asarray(log.known)))
    assert np.all(known[1:] >= known[:-1])  # once sensed, known


def test_fly_animate_refuses_a_2d_library_and_a_non_gif_path(tmp_path):
    result = funnelkit("fly", "--forest", "seed1", "--out", tmp_path / "r", "--animate",
                       tmp_path / "a.gif", cwd=tmp_path)
    assert_one_line_error(result, 2, "--animate", "3-D")
    result = funnelkit("fly", "--library", QUAD3D, "--forest", "seed1", "--out", tmp_path / "r",
                       "--animate", tmp_path / "a.png", cwd=tmp_path)
    assert_one_line_error(result, 2, "--animate", ".gif")
    assert not (tmp_path / "r").exists()


def test_figures_refuses_a_2d_library3d_before_writing(tmp_path):
    result = funnelkit("figures", "--library3d", ROOT / "libraries" / "plane2d.h5", "-o",
                       tmp_path / "figs", cwd=tmp_path)
    assert_one_line_error(result, 2, "--library3d")
    assert not (tmp_path / "figs").exists()


def test_a_library_that_does_not_compose_is_flown_one_funnel_at_a_time(tmp_path):
    for library in (read_library(QUAD3D), _trim_library()):
        _, flight, one = flight_settings_for(library)
        assert one == (not library.composable.any())
        if one:
            assert (flight.horizon, flight.look_ahead) == tuple(ONE_AT_A_TIME.values())
        else:
            assert flight == settings_from_config_text(library.config_yaml)[1]
    write_library(_trim_library(), tmp_path / "trim.h5")  # the trim library composes
    assert read_library(tmp_path / "trim.h5").composable.any()
