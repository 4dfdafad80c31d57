"""The forest's walls: forest bounds become walls, the funnel check against a
wall is sound between samples (dense sampling) and agrees with QP (7), the
baseline counts the walls in its clearance, and flights stay inside the
forest or end ``left_forest``."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from conftest_online import DEFAULT_TURNS, PLANE_HEADING, PLANE_POSITION, make_library
from hypothesis import given, settings
from hypothesis import strategies as st

from funnelkit.library.io import read_library
from funnelkit.online.planning.clearance import PATH_TOL
from funnelkit.online.planning.collision import CollisionChecker, PlacedFunnel, TreeSet
from funnelkit.online.planning.nominal import NominalPlanner
from funnelkit.online.planning.placement import place
from funnelkit.online.planning.sections import outlet_pose_shape
from funnelkit.online.simulation.report import EXIT_CODES, flight_metrics
from funnelkit.online.simulation.simulate import Flight
from funnelkit.online.world.forest import Forest
from funnelkit.online.world.forestio import forest_from_dict, load_forest, save_forest

SHIPPED = Path(__file__).resolve().parents[1] / "libraries" / "plane2d.h5"
#: Time samples per interval of the dense-in-time oracle.
DENSE = 20
#: Relative agreement of OSQP's certified bound with the closed form.
QP_REL = 2e-3
QP_ABS = 1e-6
#: Walls this far away never matter.
FAR = 1e4

seeds = st.integers(0, 2**31 - 1)


@pytest.fixture(scope="module")
def shipped():
    """The shipped library when it exists, else a synthetic one like it."""
    if SHIPPED.exists():
        return read_library(SHIPPED)
    return make_library(DEFAULT_TURNS, samples=21)


# -- the oracle ----------------------------------------------------------------------


def funnel_min_wall_ratio(funnel, placement, bounds, t_from=0.0) -> float:
    """Least ``V/rho`` over the outside of the forest's side walls of the
    (interpolated) funnel at dense times, in the world frame: at each time the
    least value over ``x <= x_min`` of the ellipse ``{c + e : e' W^-1 e <= r}`` is
    ``((c_x - x_min)_+)^2 / W_xx`` (and likewise beyond ``x_max``)."""
    times = np.union1d(
        np.linspace(funnel.t[0], funnel.t[-1], (len(funnel.t) - 1) * DENSE + 1), funnel.t
    )
    times = times[times >= t_from]
    i = np.clip(np.searchsorted(funnel.t, times, side="right") - 1, 0, len(funnel.t) - 2)
    a = (times - funnel.t[i]) / (funnel.t[i + 1] - funnel.t[i])
    S = (1 - a)[:, None, None] * funnel.S[i] + a[:, None, None] * funnel.S[i + 1]
    rho = (1 - a) * funnel.rho[i] + a * funnel.rho[i + 1]
    own = (1 - a)[:, None] * funnel.x0[i, :2] + a[:, None] * funnel.x0[i + 1, :2]
    R = placement.to_world_rotation
    W = R @ (rho[:, None, None] * np.linalg.inv(S)[:, :2, :2]) @ R.T
    c = placement.to_world(own)
    left = np.maximum(c[:, 0] - bounds[0], 0.0) ** 2 / W[:, 0, 0]
    right = np.maximum(bounds[1] - c[:, 0], 0.0) ** 2 / W[:, 0, 0]
    return float(min(left.min(), right.min()))


def wall_scene(rng, lib, near=1.2):
    """A funnel placed at random and walls near the side of its centre path, each
    from 0.3 m inside to ``near`` m beyond it (sometimes one wall only)."""
    f = int(rng.integers(len(lib.funnels)))
    funnel = lib.funnels[f]
    pose = (rng.uniform(-20, 20), rng.uniform(-20, 20), rng.uniform(-math.pi, math.pi))
    placement = place(funnel.x0[0], pose, lib.placement, PLANE_HEADING)
    x = placement.to_world(funnel.x0[:, :2])[:, 0]
    lo, hi = x.min() - rng.uniform(-0.3, near), x.max() + rng.uniform(-0.3, near)
    if rng.random() < 0.3:
        lo, hi = (lo, FAR) if rng.random() < 0.5 else (-FAR, hi)
    hi = max(hi, lo + 0.05)
    return f, funnel, placement, (lo, hi, -FAR, FAR)


def walls_only(bounds) -> TreeSet:
    return TreeSet.of(Forest(0.0, bounds, ()))


# -- the check -----------------------------------------------------------------------


@given(seeds)
@settings(max_examples=80, deadline=None)
def test_clear_of_the_walls_means_clear_at_every_instant_and_hits_are_found(lib, sections, seed):
    rng = np.random.default_rng(seed)
    f, funnel, placement, bounds = wall_scene(rng, lib)
    first = int(rng.integers(len(funnel.t) - 1)) if rng.random() < 0.3 else 0
    result = CollisionChecker(sections).check(
        [PlacedFunnel(f, placement, first_interval=first)], walls_only(bounds)
    )[0]
    dense = funnel_min_wall_ratio(funnel, placement, bounds, funnel.t[first])
    if result.clear:
        assert dense >= 1.0  # sound between samples, not just at them
    if dense < 1.0 - 1e-6:
        assert not result.clear and result.wall in (0, 1) and result.tree == -1


@given(seeds)
@settings(max_examples=40, deadline=None)
def test_wall_margins_are_certified_lower_bounds(lib, sections, seed):
    rng = np.random.default_rng(seed)
    f, funnel, placement, bounds = wall_scene(rng, lib, near=4.0)
    result = CollisionChecker(sections).check(
        [PlacedFunnel(f, placement)], walls_only(bounds), margin_cap=9.0
    )[0]
    if result.clear:
        dense = funnel_min_wall_ratio(funnel, placement, bounds)
        assert 1.0 <= result.margin <= min(dense, 9.0) + 1e-9


@given(seeds)
@settings(max_examples=30, deadline=None)
def test_the_closed_form_agrees_with_qp7_solved_for_every_section(lib, sections, seed):
    """Mode ``qp`` solves QP (7) with OSQP (one row) for every section near a wall;
    the closed form must give the same verdict and, for margins, the same value."""
    rng = np.random.default_rng(seed)
    f, funnel, placement, bounds = wall_scene(rng, lib, near=3.0)
    F = len(lib.funnels)
    row = int(rng.integers(F * F)) + F if rng.random() < 0.5 else f
    placed = [PlacedFunnel(row, placement)]
    exact = CollisionChecker(sections).check(placed, walls_only(bounds), margin_cap=9.0)[0]
    solved = CollisionChecker(sections, mode="qp").check(
        placed, walls_only(bounds), margin_cap=9.0
    )[0]
    assert exact.clear == solved.clear
    if exact.clear:
        assert exact.margin == pytest.approx(solved.margin, rel=QP_REL, abs=QP_ABS)


@given(seeds)
@settings(max_examples=25, deadline=None)
def test_look_ahead_rows_keep_every_outlet_placement_off_the_walls(lib, sections, seed):
    """Funnel j checked after i with the grown row at i's nominal end: wherever in
    i's outlet the plane arrives, j placed there misses the walls."""
    rng = np.random.default_rng(seed)
    F = len(lib.funnels)
    i, j = int(rng.integers(F)), int(rng.integers(F))
    fi, fj = lib.funnels[i], lib.funnels[j]
    first = place(fi.x0[0], (0.0, 0.0, math.pi / 2), lib.placement, PLANE_HEADING)
    end = first.to_world(fi.x0[-1])
    nominal = place(fj.x0[0], end[:3], lib.placement, PLANE_HEADING)
    p = nominal.to_world(fj.interpolate("x0", rng.uniform(fj.t[0], fj.t[-1]))[:2])
    lo, hi = rng.uniform(0.0, 4.0, size=2)
    bounds = (p[0] - lo, p[0] + hi, -FAR, FAR)
    row = int(sections.look_ahead(i, j))
    if not CollisionChecker(sections).check([PlacedFunnel(row, nominal)], walls_only(bounds))[
        0
    ].clear:
        return
    L = np.linalg.cholesky(outlet_pose_shape(fi, PLANE_HEADING, PLANE_POSITION))
    for _ in range(6):
        u = rng.normal(size=3)
        actual_own = fi.x0[-1].copy()
        actual_own[:3] += L @ (u / np.linalg.norm(u)) * rng.uniform(0.5, 1.0) ** (1 / 3)
        placed = place(fj.x0[0], first.to_world(actual_own)[:3], lib.placement, PLANE_HEADING)
        assert funnel_min_wall_ratio(fj, placed, bounds) >= 1.0


def test_walls_and_trees_are_checked_together(lib, sections):
    funnel = lib.funnels[0]
    placement = place(funnel.x0[0], (0.0, 0.0, math.pi / 2), lib.placement, PLANE_HEADING)
    checker = CollisionChecker(sections)
    tree = np.array([[-0.2, 4.0], [0.2, 4.0], [0.2, 4.4], [-0.2, 4.4]])
    narrow = Forest(10.0, (-0.05, 5.0, 0.0, 10.0), (tree,))
    no_trees_known = checker.check([PlacedFunnel(0, placement)], TreeSet.of(narrow, []))[0]
    assert not no_trees_known.clear and no_trees_known.wall == 0  # the walls are always known
    both = checker.check([PlacedFunnel(0, placement)], TreeSet.of(narrow))[0]
    assert not both.clear and both.tree == 0  # the tree comes first
    wide = Forest(10.0, (-50.0, 50.0, 0.0, 10.0), ())
    assert checker.check([PlacedFunnel(0, placement)], TreeSet.of(wide))[0].clear


# -- forests ---------------------------------------------------------------------------


def test_json_bounds_become_walls(tmp_path):
    data = {"format": "funnelkit.forest", "format_version": 1, "goal_y": 40.0,
            "bounds": [-6.0, 9.0, 0.0, 40.0], "obstacles": []}
    forest = forest_from_dict(data)
    np.testing.assert_array_equal(forest.walls, [[1.0, 0.0, -6.0], [-1.0, 0.0, -9.0]])
    assert forest.wall_distance(np.array([0.0, 5.0])) == pytest.approx(6.0)
    assert forest.wall_distance(np.array([8.5, 5.0])) == pytest.approx(0.5)
    assert forest.wall_distance(np.array([-7.0, 5.0])) == pytest.approx(-1.0)
    assert forest.wall_distance(np.array([0.0, -100.0])) > 0  # side walls only
    save_forest(forest, tmp_path / "forest.json")
    again = load_forest(tmp_path / "forest.json")
    np.testing.assert_array_equal(again.walls, forest.walls)
    np.testing.assert_array_equal(TreeSet.of(again, []).walls, forest.walls)


def test_the_baseline_counts_the_walls_in_its_clearance(lib, geometry):
    baseline = NominalPlanner(geometry, clearance_cap=5.0)
    x = np.array([0.0, 0.0, math.pi / 2, 0.0])
    straight = 0  # the nominal straight path runs along x = 0

    def clearance(bounds, funnel=straight, trees=()):
        return baseline.clearance(funnel, 0.0, (0.0, 0.0), (0.0, 0.0),
                                  TreeSet.of(Forest(100.0, bounds, trees)))

    # Clearances are conservative by the simplified path's tolerance.
    assert clearance((-50, 50, 0, 100)) == 5.0  # the cap
    assert clearance((-2.0, 3.0, 0, 100)) == pytest.approx(2.0 - PATH_TOL)
    assert clearance((-4.0, 1.5, 0, 100)) == pytest.approx(1.5 - PATH_TOL)
    tree = np.array([[0.35, 8.0], [1.2, 8.0], [1.2, 9.0], [0.35, 9.0]])
    assert clearance((-2.0, 3.0, 0, 100), trees=(tree,)) == pytest.approx(0.35 - PATH_TOL)
    # A path that reaches a wall has no clearance: the turn to +x crosses x = 1.
    right = int(np.argmax([f.x0[-1, 0] for f in lib.funnels]))
    assert lib.funnels[right].x0[-1, 0] > 1.0
    assert clearance((-50.0, 1.0, 0, 100), funnel=right) == 0.0
    near = TreeSet.of(Forest(100.0, (-1.0, 50.0, 0, 100), ()))
    plan = baseline.replan(x, near).plan
    assert plan.margin == pytest.approx(1.0 - PATH_TOL)  # the wall 1 m away, not the cap


# -- flights ---------------------------------------------------------------------------


def rect(x0, x1, y0, y1):
    return np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]])


def x_range(log):
    xs = [row[1] for row in log.rows]
    return min(xs), max(xs)


def test_walls_keep_inside_a_flight_that_would_fly_round_the_forest(shipped):
    """A tree line across the corridor, open through a gap inside it and beyond
    its right side: without walls the baseline (largest clearance) flies round
    the line's end outside; with the walls at x = +-8 it takes the gap."""
    from funnelkit.config.flight import FlightSettings

    trees = (rect(-2.0, 9.0, 30.0, 31.0), rect(-40.0, -6.0, 30.0, 31.0))
    settings = FlightSettings(max_time_s=12.0)
    open_ = Forest(50.0, (-60.0, 60.0, 0.0, 50.0), trees)
    walled = Forest(50.0, (-8.0, 8.0, 0.0, 50.0), trees)
    outside = Flight(shipped, open_, settings, "nominal", "random", 1).run()
    assert outside.outcome == "goal" and x_range(outside)[1] > 8.0
    for planner in ("nominal", "funnel"):
        log = Flight(shipped, walled, settings, planner, "random", 1).run()
        lo, hi = x_range(log)
        assert log.outcome == "goal", planner
        assert -8.0 < lo and hi < 8.0 and log.min_wall_clearance > 0.0
        assert log.min_clearance > 0.0


def test_a_tree_line_open_only_beyond_a_wall_is_no_safe_plan(shipped):
    from funnelkit.config.flight import FlightSettings

    trees = (rect(-40.0, 9.0, 25.0, 26.0),)
    settings = FlightSettings(max_time_s=12.0)
    around = Flight(shipped, Forest(50.0, (-60.0, 60.0, 0.0, 50.0), trees), settings, "funnel",
                    "random", 1).run()
    assert around.outcome == "goal" and x_range(around)[1] > 8.0
    walled = Forest(50.0, (-8.0, 8.0, 0.0, 50.0), trees)
    for planner in ("funnel", "nominal"):
        log = Flight(shipped, walled, settings, planner, "random", 1).run()
        assert log.outcome == "no_safe_plan", planner
        lo, hi = x_range(log)
        assert -8.0 < lo and hi < 8.0


def test_crossing_a_wall_is_left_forest(shipped):
    """A corridor 0.2 m wide: the baseline's straight nominal path clears the walls,
    the plane drifts with the wind across one (left_forest, exit code 1); the
    funnel planner finds no funnel that fits."""
    from funnelkit.config.flight import FlightSettings

    narrow = Forest(30.0, (-0.1, 0.1, 0.0, 30.0), ())
    settings = FlightSettings(max_time_s=6.0)
    log = Flight(shipped, narrow, settings, "nominal", "right", 1).run()
    assert log.outcome == "left_forest"
    assert log.min_wall_clearance <= 0.0 and log.rows[-1][1] < 0.1 + 1e-2
    assert log.uncertified >= 1  # the funnel it entered was not certified clear
    metrics = flight_metrics(log, forest="narrow", library_sha256="0" * 64, trees_total=0)
    assert metrics["outcome"] == "left_forest" and metrics["min_wall_clearance_m"] <= 0.0
    assert EXIT_CODES["left_forest"] == EXIT_CODES["collision"] == 1
    json.dumps(metrics, allow_nan=False)
    funnel = Flight(shipped, narrow, settings, "funnel", "right", 1).run()
    assert funnel.outcome == "no_safe_plan" and funnel.time == 0.0
