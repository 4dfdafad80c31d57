"""Flights of the true plant: outcomes, funnel exits, wind modes."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest
from conftest_online import DEFAULT_TURNS, PLANE_HEADING, make_library

from funnelkit.config.flight import FlightSettings, ForestSettings
from funnelkit.library.io import read_library
from funnelkit.models import model_for_library
from funnelkit.online.simulation.simulate import Flight
from funnelkit.online.simulation.wind import WIND_MODES, Wind
from funnelkit.online.world.forest import Forest, generate_forest

SHIPPED = Path(__file__).resolve().parents[1] / "libraries" / "plane2d.h5"
SHORT_FOREST = ForestSettings(
    corridor_width_m=24.0, length_m=40.0, density_per_m2=0.01, clear_zone_m=10.0
)
SHORT_FLIGHT = FlightSettings(max_time_s=8.0)
#: Demands recomputed from the library agree with the flight's to this (input units).
CONTROL_TOL = 1e-9


@pytest.fixture(scope="module")
def library():
    """The shipped library when it exists, else a synthetic one like it."""
    if SHIPPED.exists():
        return read_library(SHIPPED)
    return make_library(DEFAULT_TURNS, samples=21)


@pytest.mark.parametrize("wind", WIND_MODES)
@pytest.mark.parametrize("seed", [1, 4])
def test_the_funnel_planner_never_collides_nor_leaves_its_funnels(library, wind, seed):
    forest = generate_forest(SHORT_FOREST, seed)
    log = Flight(library, forest, SHORT_FLIGHT, "funnel", wind, seed).run()
    assert log.outcome in ("goal", "no_safe_plan")
    assert log.funnel_exits == 0 and log.funnel_exits_fine == 0
    assert log.max_ratio <= 1.0
    if log.outcome == "goal":
        assert log.min_clearance > 0.0 and log.rows[-1][2] <= forest.goal_y + 1.0
        assert 0.9 * forest.goal_y <= log.distance <= 1.5 * forest.goal_y
    assert len(log.funnels_flown) == len(log.flown) >= 1
    assert all(np.isfinite(np.array([r[1:9] for r in log.rows], dtype=float)).ravel())


def _controller_demand(library, row, columns):
    """``u0 - K (x - x0)`` of the funnel a flight.csv row was flown in, recomputed
    from the library's arrays: the world state moved into the funnel's own frame
    (the module docstring of ``placement``), the arrays interpolated linearly."""
    col = {name: k for k, name in enumerate(columns)}
    funnel = next(f for f in library.funnels if f.name == row[col["funnel"]])
    n = funnel.x0.shape[1]
    x = np.array(row[1 : 1 + n], dtype=float)
    tau = row[col["funnel_time"]]
    start = funnel.x0[0]
    turn = math.remainder(row[col["placement_psi"]] - start[PLANE_HEADING], 2 * math.pi)
    c, s = math.cos(turn), math.sin(turn)
    d = x[:2] - (row[col["placement_x"]], row[col["placement_y"]])
    own = x.copy()
    own[:2] = (c * d[0] - s * d[1], s * d[0] + c * d[1]) + start[:2]
    own[PLANE_HEADING] -= turn

    def at(values):
        flat = values.reshape(len(funnel.t), -1)
        return np.array([np.interp(tau, funnel.t, v) for v in flat.T]).reshape(values.shape[1:])

    error = own - at(funnel.x0)
    error[PLANE_HEADING] = math.remainder(error[PLANE_HEADING], 2 * math.pi)
    return at(funnel.u0) - at(funnel.K) @ error


def _brute_clearance(forest, positions) -> float:
    """The smallest distance from any of ``positions`` to any tree's edges (m),
    negative when a position is inside a tree (convex polygons)."""
    best = math.inf
    for polygon in forest.obstacles:
        a, b = polygon, np.roll(polygon, -1, axis=0)
        edge = b - a
        for p in positions:
            w = p - a
            s = np.clip(np.sum(w * edge, axis=1) / np.sum(edge * edge, axis=1), 0.0, 1.0)
            d = float(np.min(np.hypot(*(w - s[:, None] * edge).T)))
            cross = edge[:, 0] * w[:, 1] - edge[:, 1] * w[:, 0]
            best = min(best, -d if np.all(cross >= 0) else d)
    return best


def test_the_nominal_baseline_flies_the_same_controllers(library):
    """The nominal planner chooses differently, but flies the library's own
    controllers: every logged demand is ``u0 - K (x - x0)`` of the funnel flown,
    recomputed here, and the plant gets it clipped to the input limits.  This
    sparse forest with a steady wind is flown to the goal without touching a tree
    (checked against the trees themselves, not the flight's own clearance)."""
    forest = generate_forest(SHORT_FOREST, 1)
    log = Flight(library, forest, SHORT_FLIGHT, "nominal", "right", 1).run()
    assert log.outcome == "goal" and log.replans >= 1 and log.uncertified == 0
    names = {f.name for f in library.funnels}
    assert len(log.funnels_flown) >= 2 and set(log.funnels_flown) <= names
    col = {name: k for k, name in enumerate(log.columns)}
    n_inputs = len(library.input_min)
    u_at = col[log.columns[1 + library.funnels[0].x0.shape[1]]]
    demand_at = col[log.columns[-n_inputs]]
    for row in log.rows:
        demand = np.array(row[demand_at : demand_at + n_inputs], dtype=float)
        applied = np.array(row[u_at : u_at + n_inputs], dtype=float)
        np.testing.assert_allclose(demand, _controller_demand(library, row, log.columns),
                                   rtol=0, atol=CONTROL_TOL)
        assert np.array_equal(applied, np.clip(demand, library.input_min, library.input_max))
    positions = np.array([row[1:3] for row in log.rows], dtype=float)
    clearance = _brute_clearance(forest, positions)
    assert clearance > 0.0 and clearance >= log.min_clearance - CONTROL_TOL
    # The last row is one control step before the goal line is crossed.
    step = float(np.max(np.hypot(*np.diff(positions, axis=0).T)))  # the longest step's travel
    assert positions[-1, 1] < forest.goal_y <= positions[-1, 1] + step


def test_an_empty_forest_is_flown_straight_and_a_short_clock_times_out(library):
    empty = Forest(30.0, (-10, 10, 0, 30), ())
    log = Flight(library, empty, SHORT_FLIGHT, "funnel", "zero", 0).run()
    assert log.outcome == "goal" and set(log.funnels_flown) == {"straight"}
    assert log.min_clearance == math.inf
    late = Flight(
        library, empty, dataclasses.replace(SHORT_FLIGHT, max_time_s=0.5), "funnel", "zero", 0
    ).run()
    assert late.outcome == "timeout" and abs(late.time - 0.5) < 1e-6


def test_a_tree_right_ahead_means_no_safe_plan(library):
    wall = Forest(
        30.0, (-10, 10, 0, 30), (np.array([[-60.0, 3.0], [60.0, 3.0], [60.0, 4.0], [-60.0, 4.0]]),)
    )
    log = Flight(library, wall, SHORT_FLIGHT, "funnel", "zero", 0).run()
    assert log.outcome == "no_safe_plan" and log.time == 0.0


def test_the_control_rate_is_the_hold_and_the_fine_step_is_the_plant(library):
    """Same flight with the controller at 100 Hz and at 1 kHz: both stay in their
    funnels (the measured effect of the hold is small)."""
    forest = generate_forest(SHORT_FOREST, 2)
    slow = Flight(library, forest, SHORT_FLIGHT, "funnel", "adversarial", 2).run()
    fast = Flight(
        library,
        forest,
        dataclasses.replace(SHORT_FLIGHT, control_rate_hz=1000.0),
        "funnel",
        "adversarial",
        2,
    ).run()
    assert slow.funnel_exits == fast.funnel_exits == 0
    steps = np.diff([r[0] for r in slow.rows])
    assert np.all(steps <= 0.01 + 1e-12) and np.median(steps) == pytest.approx(0.01)


def test_the_fast_track_agrees_with_the_library_funnel(library):
    from funnelkit.online.planning.placement import place
    from funnelkit.online.planning.tracking import PlacedTrack

    rng = np.random.default_rng(1)
    for funnel in library.funnels[::3]:
        placement = place(funnel.x0[0], (1.0, -2.0, 2.2), library.placement, PLANE_HEADING)
        track = PlacedTrack(funnel, placement)
        for tau in rng.uniform(-0.1, funnel.duration + 0.1, 10):
            own = funnel.interpolate("x0", tau) + rng.normal(size=4) * 0.1
            own[2] += 2 * math.pi * rng.integers(-1, 2)  # headings a turn apart are the same
            x = placement.to_world(own)
            ratio, u, grad, _ = track.evaluate(x, tau)
            value = funnel.value(placement.to_own(x), tau)
            assert math.isclose(ratio, value / float(funnel.interpolate("rho", tau)), rel_tol=1e-9)
            assert np.allclose(u, funnel.control(placement.to_own(x), tau))


def test_wind_modes_stay_in_the_bounds_and_are_reproducible(library):
    model = model_for_library(library)
    bounds = model.bounds
    x = np.array([0.0, 0.0, math.pi / 2, 0.0])
    times = np.linspace(0, 20, 801)
    for mode in ("zero", "random", "right", "left"):
        a = np.array([Wind(mode, model, 3).theta(t, x) for t in times])
        b = np.array([Wind(mode, model, 3).theta(t, x) for t in times])
        assert np.array_equal(a, b)
        assert all(bounds.contains(th) for th in a)
        # The same, written out for the library's wind disc.
        assert bounds.wind_set == "disc"
        assert np.all((a[:, 0] >= bounds.v_min - 1e-9) & (a[:, 0] <= bounds.v_max + 1e-9))
        assert np.all(np.hypot(a[:, 1], a[:, 2]) <= bounds.wind_radius + 1e-9)
        if mode == "right":
            assert np.all(a[:, 1] > 0.0)
        if mode == "left":
            assert np.all(a[:, 1] < 0.0)
        if mode == "random":
            assert np.max(np.abs(np.diff(a[:, 1:], axis=0))) < 0.1  # smooth: small steps at 25 ms
    assert not np.array_equal(
        [Wind("random", model, 3).theta(1.0, x)], [Wind("random", model, 4).theta(1.0, x)]
    )


def test_the_adversary_pushes_hardest(library):
    """The adversarial choice makes V grow at least as fast as any vertex of the set."""
    from funnelkit.models import model_for_library
    from funnelkit.online.planning.placement import place
    from funnelkit.online.planning.tracking import PlacedTrack

    model = model_for_library(library)
    funnel = library.funnels[3]
    placement = place(funnel.x0[0], (2.0, 5.0, 1.9), library.placement, PLANE_HEADING)
    wind = Wind("adversarial", model, 0)
    rng = np.random.default_rng(0)
    for _ in range(20):
        tau = rng.uniform(0, funnel.duration)
        own = funnel.interpolate("x0", tau) + rng.normal(size=4) * [0.05, 0.05, 0.02, 0.05]
        x = placement.to_world(own)
        u = funnel.control(own, tau)

        def vdot(theta):
            th = np.array(theta)
            th_own = np.array([th[0], *placement.vector_to_own(th[1:])])
            xdot = model.dynamics_array(own, u, th_own)
            return 2.0 * funnel.deviation(own, tau) @ funnel.interpolate("S", tau) @ xdot

        worst = vdot(wind.theta(0.0, x, (PlacedTrack(funnel, placement), tau)))
        for theta in model.theta_vertices():
            if math.hypot(theta[1], theta[2]) <= model.bounds.wind_radius + 1e-9:
                assert worst >= vdot(theta) - 1e-9


def test_the_adversary_does_not_push_where_v_is_flat(library):
    """Exactly on the funnel's centre (dV/dx = 0 in floating point, as at a
    flight's start) no push makes V grow: the adversarial wind is zero there, as
    before the model refactor (a regression pushed at full radius along x, and
    changed every adversarial flight).  Anywhere else the gradient, however
    small, picks the maximiser at full radius."""
    from funnelkit.models import model_for_library
    from funnelkit.online.planning.placement import place
    from funnelkit.online.planning.tracking import PlacedTrack

    model = model_for_library(library)
    funnel = library.funnels[0]
    placement = place(funnel.x0[0], (0.0, 0.0, funnel.x0[0][2]), library.placement, PLANE_HEADING)
    theta = Wind("adversarial", model, 0).theta(
        0.0, placement.to_world(funnel.x0[0]), (PlacedTrack(funnel, placement), 0.0)
    )
    assert theta[1:] == (0.0, 0.0)


def test_a_translation_only_library_with_an_x_interval_wind():
    """Placement shift-xy: funnels are translated only, the wind is the paper's
    x-interval; the inlet test is then what keeps turns from being chained."""
    lib = make_library(placement="shift-xy", wind_set="x-interval", samples=11)
    forest = generate_forest(SHORT_FOREST, 2)
    for wind in ("right", "adversarial"):
        log = Flight(lib, forest, SHORT_FLIGHT, "funnel", wind, 2).run()
        assert log.outcome in ("goal", "no_safe_plan")
        assert log.funnel_exits == 0
        assert all(step[1].turn == 0.0 for step in log.flown)
