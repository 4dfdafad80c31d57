"""Algorithm 1 in 3-D: a 12-state quadrotor library flown through 3-D forests.

The library is the hand-written trim library of
``benchmarks/quad3d_trim_library.py`` (constant-velocity trims with LQR
funnels): it is NOT certified (no SOS or quadratic certificate; see that
module), so these tests check the online stage's behaviour, not a funnel
guarantee: that the flight never lets the body ball touch what it knows, judged
from the logged states by an independent distance computation; that a wall
with one gap above makes the plan climb; that verdicts do not depend on where
the world is.
"""

from __future__ import annotations

import dataclasses
import importlib.util
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import nnls

from funnelkit.config.flight import settings_from_config_text
from funnelkit.library.io import write_library
from funnelkit.online.planning.collision import PlacedFunnel
from funnelkit.online.planning.funnels import FunnelGeometry
from funnelkit.online.planning.placement import Placement
from funnelkit.online.planning.swept_checker import ObstacleSet
from funnelkit.online.simulation.simulate import Flight, csv_columns
from funnelkit.online.world.forest3d import Forest3D, generate_forest3d

ROOT = Path(__file__).resolve().parents[1]
#: Weight of the convex-combination row in the NNLS distance (sum of weights = 1).
NNLS_WEIGHT = 1e4
#: Slack (m) on the independent distance (NNLS's own accuracy).
DISTANCE_TOL = 1e-6


def _trim_module():
    spec = importlib.util.spec_from_file_location(
        "quad3d_trim_library", ROOT / "benchmarks" / "quad3d_trim_library.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="session")
def trim3d(tmp_path_factory):
    library = _trim_module().trim_library()
    path = tmp_path_factory.mktemp("lib3d") / "trim3d.h5"
    write_library(library, path)
    return library, path


@pytest.fixture(scope="session")
def geometry3d(trim3d):
    return FunnelGeometry(trim3d[0])


def distance_to_hull(vertices: np.ndarray, p: np.ndarray) -> float:
    """Distance from ``p`` to the convex hull of ``vertices`` (NNLS on the
    convex weights): independent of the planner's and the flight's geometry."""
    M = np.vstack([vertices.T, NNLS_WEIGHT * np.ones(len(vertices))])
    lam, _ = nnls(M, np.concatenate([p, [NNLS_WEIGHT]]))
    return float(np.linalg.norm(vertices.T @ lam - p))


def _settings(library, **flight):
    forest, fl = settings_from_config_text(library.config_yaml)
    return forest, dataclasses.replace(fl, **flight)


def _positions(log):
    rows = np.array([r[1:4] for r in log.rows], dtype=float)
    return rows


@pytest.mark.parametrize("seed,wind", [(0, "random"), (1, "right"), (3, "adversarial")])
def test_flight_never_touches_an_obstacle_or_wall(trim3d, geometry3d, seed, wind):
    library, _ = trim3d
    forest_settings, fl = _settings(library, max_time_s=8.0)
    forest_settings = dataclasses.replace(forest_settings, length_m=16.0)
    forest = generate_forest3d(forest_settings, seed)
    log = Flight(library, forest, fl, "funnel", wind, seed, geometry=geometry3d).run()
    assert log.outcome in ("goal", "no_safe_plan", "timeout")
    _assert_ball_clear(forest, _positions(log), geometry3d.body_radius)


def _assert_ball_clear(forest, positions, radius):
    """Every logged position keeps the body ball off the floor, ceiling, sides and
    start edge (the far end beyond the goal is no wall) and off every obstacle,
    measured by an independent distance to the convex hull."""
    assert len(positions) > 50
    lo = np.array(forest.bounds[0::2])
    hi = np.array(forest.bounds[1::2])
    assert np.all(positions - lo > radius)
    assert np.all((hi - positions)[:, 1:] > radius)
    for p in positions:
        for obstacle in forest.obstacles:
            if np.linalg.norm(obstacle.center - p) - obstacle.radius > radius:
                continue
            assert distance_to_hull(obstacle.vertices, p) > radius + DISTANCE_TOL


def _box(lo, hi):
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    return np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1])
                     for z in (lo[2], hi[2])])


def test_wall_with_a_gap_above_makes_the_plan_climb(trim3d, geometry3d):
    library, _ = trim3d
    _, fl = _settings(library, max_time_s=12.0)
    top = 0.3  # the wall spans the corridor from the floor (z = -3) to here
    wall = _box([12.0, -5.0, -3.0], [12.6, 5.0, top])
    forest = Forest3D(goal=18.0, bounds=(-2.0, 18.0, -5.0, 5.0, -3.0, 3.0),
                      obstacles=(wall,), source="gap-above")
    log = Flight(library, forest, fl, "funnel", "zero", 0, geometry=geometry3d).run()
    assert log.outcome == "goal"
    positions = _positions(log)
    over = positions[(positions[:, 0] > 12.0 - 0.3) & (positions[:, 0] < 12.6 + 0.3)]
    assert len(over) and np.all(over[:, 2] > top + geometry3d.body_radius)
    up = geometry3d.model.position[geometry3d.vertical_axis]
    climbs = {f.name for f in library.funnels if f.x0[-1, up] > f.x0[0, up]}
    assert climbs & set(log.funnels_flown)


def _verdicts(geometry, obstacles, bounds, placements):
    forest = Forest3D(goal=bounds[1], bounds=bounds, obstacles=obstacles, source="t")
    checker = geometry.checker()
    placed = [PlacedFunnel(f, Placement(0.0, tuple(start), tuple(pos), geometry.heading))
              for f, start, pos in placements]
    return [r.clear for r in checker.check(placed, ObstacleSet.of(forest))]


def test_verdicts_do_not_depend_on_a_translation(geometry3d):
    rng = np.random.default_rng(7)
    bounds = (-2.0, 20.0, -5.0, 5.0, -3.0, 3.0)
    obstacles = []
    for _ in range(12):
        c = rng.uniform([2.0, -4.0, -2.5], [10.0, 4.0, 2.5])
        obstacles.append(c + rng.uniform(-0.6, 0.6, size=(8, 3)))
    placements = [(int(rng.integers(geometry3d.count)), np.zeros(3),
                   rng.uniform([0.0, -3.0, -2.0], [5.0, 3.0, 2.0])) for _ in range(40)]
    base = _verdicts(geometry3d, obstacles, bounds, placements)
    assert 0 < sum(base) < len(base)  # both verdicts occur
    for _ in range(3):
        shift = rng.uniform(-50.0, 50.0, size=3)
        moved = [v + shift for v in obstacles]
        moved_bounds = tuple(b + shift[k // 2] for k, b in enumerate(bounds))
        moved_placements = [(f, s, p + shift) for f, s, p in placements]
        assert _verdicts(geometry3d, moved, moved_bounds, moved_placements) == base


def test_nominal_planner_flies_3d(trim3d, geometry3d):
    library, _ = trim3d
    forest_settings, fl = _settings(library, max_time_s=6.0)
    forest = generate_forest3d(dataclasses.replace(forest_settings, length_m=12.0), 2)
    log = Flight(library, forest, fl, "nominal", "zero", 0, geometry=geometry3d).run()
    # Without wind the plant flies the nominal paths the baseline checked clear,
    # so it must not touch anything, whatever else the flight ends in.
    assert log.outcome in ("goal", "no_safe_plan", "timeout")
    assert log.replans >= 1
    _assert_ball_clear(forest, _positions(log), geometry3d.body_radius)


def test_flight_csv_columns_name_every_state_and_disturbance(geometry3d):
    columns = csv_columns(geometry3d.model)
    names = geometry3d.model.state_names
    assert columns[: 1 + len(names) + 7] == ("t", *names, "u1", "u2", "u3", "u4",
                                             "d_x", "d_y", "d_z")
    assert {"placement_x", "placement_y", "placement_z"} <= set(columns)


def _cli(*args, cwd):
    return subprocess.run([sys.executable, "-m", "funnelkit", *args], cwd=cwd,
                          capture_output=True, text=True, timeout=300)


def test_cli_forest_and_fly_in_3d(trim3d, tmp_path):
    _, path = trim3d
    out = _cli("forest", "seed42", "--library", str(path), "-o", "f3.json", cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    data = json.loads((tmp_path / "f3.json").read_text())
    assert data["dimension"] == 3
    out = _cli("forest", "seed1", "-o", "f2.json", cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    refused = _cli("fly", "--library", str(path), "--forest", "f2.json", "--allow-unverified",
                   "--no-plot", "--out", "r", cwd=tmp_path)
    assert refused.returncode == 2
    assert len(refused.stderr.strip().splitlines()) == 1 and "3-D" in refused.stderr
    refused = _cli("fly", "--forest", "f3.json", "--no-plot", "--out", "r2", cwd=tmp_path)
    assert refused.returncode == 2
    assert len(refused.stderr.strip().splitlines()) == 1 and "2-D" in refused.stderr


def test_plot_of_a_3d_flight(trim3d, geometry3d, tmp_path):
    from funnelkit.plots.flight import plot_flight

    library, _ = trim3d
    forest_settings, fl = _settings(library, max_time_s=3.0)
    forest = generate_forest3d(dataclasses.replace(forest_settings, length_m=10.0), 0)
    log = Flight(library, forest, fl, "funnel", "zero", 0, geometry=geometry3d).run()
    plot_flight(tmp_path / "flight.png", library, forest, log)
    assert (tmp_path / "flight.png").stat().st_size > 10_000


def test_right_of_progress_in_3d_is_horizontal_and_to_the_right(geometry3d):
    from funnelkit.online.simulation.wind import Wind, right_of

    assert np.allclose(right_of(0, 3, 2), [0.0, -1.0, 0.0])  # flying +x, z up: -y
    wind = Wind("right", geometry3d.model, seed=3)
    pushes = np.array([wind.theta(t, None) for t in np.linspace(0.0, 10.0, 200)])
    radius = geometry3d.model.uncertainty.disturbance_radius
    assert np.all(np.linalg.norm(pushes, axis=1) <= radius * (1 + 1e-12))
    assert np.all(pushes[:, 1] < 0.0)  # always a push to the right
