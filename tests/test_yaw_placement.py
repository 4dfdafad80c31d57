"""Placement by translation plus yaw (``shift-xyz-yaw``) on the 12-state quadrotor.

The library is the hand-written turn library of
``benchmarks/quad3d_turn_library.py`` (coordinated-turn, lane-change and climb
trims with LQR funnels; NOT certified), so these tests check the placement's
algebra, condition (4) and the online plumbing against independent
computations: the state map against the true dynamics, the placed control law
against the original, condition (4) against sampled outlet states (each state's
least ``V`` over translations by its own least-squares problem), the look-ahead
start errors against sampled placements, the turned swept check against the
check of the funnel's arrays turned into the world, and a flight.
"""

from __future__ import annotations

import dataclasses
import importlib.util
import math
from pathlib import Path

import h5py
import numpy as np
import pytest
from scipy.optimize import minimize

from funnelkit.config.build import parse_config
from funnelkit.config.flight import settings_from_config_text
from funnelkit.core.errors import ConfigError, LibraryFormatError
from funnelkit.core.integrate import rk4_step
from funnelkit.core.rigid import RigidMotion
from funnelkit.core.state_motion import StateMotion
from funnelkit.library.io import read_library, write_library
from funnelkit.models.quad3d import Quad3D
from funnelkit.offline.composability import composable_turned
from funnelkit.online.planning.funnels import FunnelGeometry
from funnelkit.online.planning.swept_shadow import SweptShadowChecker, SweptShadows
from funnelkit.online.planning.tracking import PlacedTrack
from funnelkit.online.simulation.simulate import Flight
from funnelkit.online.world.forest3d import generate_forest3d

ROOT = Path(__file__).resolve().parents[1]
#: Agreement of two float computations of the same quantity.
NUMERIC_TOL = 1e-9
#: Agreement of a placed RK4 run with the original one, mapped (state units).
RUN_TOL = 1e-9
#: How far beyond 1 the search must push V/rho to call a pair refused.
REFUSED_MARGIN = 1e-6


def _turn_module():
    spec = importlib.util.spec_from_file_location(
        "quad3d_turn_library", ROOT / "benchmarks" / "quad3d_turn_library.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def turns():
    return _turn_module().turn_library()


@pytest.fixture(scope="module")
def geometry(turns):
    return FunnelGeometry(turns)


@pytest.fixture(scope="module")
def model():
    return Quad3D()


def _motion(model, rng) -> StateMotion:
    offset = np.zeros(12)
    offset[:3] = rng.normal(size=3) * 5.0
    return StateMotion.turn(model, float(rng.uniform(-math.pi, math.pi)), offset)


def _yaw_turn(model, angle):
    return RigidMotion(np.zeros(3), model.heading_sense * angle, 2).rotation


def _least_v(funnel, z, k=0):
    """``min over translations t of V(z + t) / rho`` at sample ``k`` for states
    ``z (..., n)``, by its own least-squares problem (independent of the Schur
    complements)."""
    S, rho, x0 = funnel.S[k], funnel.rho[k], funnel.x0[k]
    dev = np.array(z, dtype=float) - x0
    dev[..., 5] = np.remainder(dev[..., 5] + math.pi, 2 * math.pi) - math.pi
    pos = [0, 1, 2]
    t = -np.linalg.solve(S[np.ix_(pos, pos)], (dev @ S)[..., pos].T).T
    dev[..., pos] += t
    out = np.einsum("...i,ij,...j->...", dev, S, dev) / rho
    return float(out) if out.ndim == 0 else out


def _outlet_boundary(funnel, rng, count):
    L = np.linalg.cholesky(funnel.S[-1] / funnel.rho[-1])
    u = rng.normal(size=(count, 12))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    return funnel.x0[-1] + np.linalg.solve(L.T, u.T).T


def _into_successor(model, f_i, f_j, y):
    """Outlet state ``y`` of ``i`` (own frame) in the frame of ``j`` placed at
    ``i``'s nominal end pose: the inverse of the turn by ``yaw_i(T) - yaw_j(0)``."""
    delta = math.remainder(f_i.x0[-1][5] - f_j.x0[0][5], 2 * math.pi)
    return StateMotion.turn(model, delta).inverse().apply(y)


# -- the state map -------------------------------------------------------------------


def test_turn_matrix_is_orthogonal_and_maps_runs_of_the_true_dynamics(model):
    """``f(M x, u, R d) = P f(x, u, d)`` for the model's turn ``M = (P, offset)``."""
    rng = np.random.default_rng(1)
    for _ in range(20):
        M = _motion(model, rng)
        np.testing.assert_allclose(M.P.T @ M.P, np.eye(12), atol=NUMERIC_TOL)
        angle = M.offset[5]
        x = rng.normal(size=12) * 0.3
        u, d = model.input_reference() + rng.normal(size=4) * 0.1, rng.normal(size=3) * 0.3
        placed = np.asarray(model.dynamics(M.apply(x), u, _yaw_turn(model, angle) @ d), float)
        np.testing.assert_allclose(placed, M.P @ np.asarray(model.dynamics(x, u, d), float),
                                   atol=1e-9)


def test_placed_funnel_control_law_and_v_equal_the_originals(turns, model):
    rng = np.random.default_rng(2)
    f = turns.funnels[1]
    for _ in range(10):
        M = _motion(model, rng)
        x0, S, K = M.place_funnel(f.x0, f.S, f.K)
        for k in range(len(f.t)):
            x = f.x0[k] + rng.normal(size=12) * 0.1
            y = M.apply(x)
            np.testing.assert_allclose(f.u0[k] - K[k] @ (y - x0[k]),
                                       f.u0[k] - f.K[k] @ (x - f.x0[k]), atol=NUMERIC_TOL)
            assert (y - x0[k]) @ S[k] @ (y - x0[k]) == pytest.approx(
                (x - f.x0[k]) @ f.S[k] @ (x - f.x0[k]), rel=1e-9)


def test_online_placement_is_the_state_map(turns, geometry, model):
    """``geometry.place`` turns to the state's yaw: the placement's ``to_world`` is
    the model's turn, and the track's control law is the original's."""
    rng = np.random.default_rng(3)
    f = turns.funnels[3]
    for _ in range(10):
        M = _motion(model, rng)
        x_own = f.x0[0] + rng.normal(size=12) * 0.02
        x = M.apply(x_own)
        placement = geometry.place(3, x)
        assert placement.turn == pytest.approx(math.remainder(x[5] - f.x0[0][5], 2 * math.pi))
        own = placement.to_own(x)
        np.testing.assert_allclose(placement.to_world(own), x, atol=NUMERIC_TOL)
        assert own[5] == pytest.approx(f.x0[0][5], abs=NUMERIC_TOL)  # exact turn: yaw dev 0
        ratio, u, _, track_own = PlacedTrack(f, placement).evaluate(x, 0.0)
        np.testing.assert_allclose(track_own, own, atol=NUMERIC_TOL)
        # The track's state map is the model's turn (with some translation).
        turned = StateMotion.turn(model, placement.turn).inverse().apply(x)
        np.testing.assert_allclose(turned[3:], own[3:], atol=NUMERIC_TOL)
        np.testing.assert_allclose(u, f.u0[0] - f.K[0] @ (own - f.x0[0]), atol=NUMERIC_TOL)
        # The first placement's inlet test is the least V over translations.
        assert geometry.inlet(x)[3] == pytest.approx(_least_v(f, turned), rel=1e-9)
        assert ratio == pytest.approx(geometry.inlet(x)[3], rel=1e-9)


def test_true_dynamics_from_a_placed_state_stay_in_the_placed_funnel(turns, geometry, model):
    """The true plant under the placed funnel's controller, from a placed inlet
    state, with the disturbance turned along, is the original run mapped; both
    stay in their funnels (invariance against the true dynamics, yaw and
    translation)."""
    rng = np.random.default_rng(4)
    index = 1  # a left turn
    f = turns.funnels[index]
    d = np.array([0.1, -0.05, 0.05])
    x_own = f.x0[0] + np.linalg.solve(np.linalg.cholesky(f.S[0] / f.rho[0]).T,
                                      0.5 * np.eye(12)[4])
    M = _motion(model, rng)
    x_world = M.apply(x_own)
    placement = geometry.place(index, x_world)
    track, h = PlacedTrack(f, placement), 0.002
    R = _yaw_turn(model, placement.turn)

    def run(x, disturbance, evaluate):
        ratios, states = [], [x]
        for k in range(int(round(f.duration / h))):
            ratio, u, _, _ = evaluate(x, k * h)
            ratios.append(ratio)
            x = np.array(rk4_step(lambda y, _s: np.asarray(
                model.dynamics(y, u, disturbance), float), x, h))
            states.append(x)
        return np.array(ratios), np.array(states)

    original = PlacedTrack(f, geometry.place(index, x_own))
    assert original.placement.turn == pytest.approx(0.0, abs=NUMERIC_TOL)
    r_own, s_own = run(x_own, d, original.evaluate)
    r_world, s_world = run(x_world, R @ d, track.evaluate)
    assert np.all(r_own <= 1.0) and r_own.max() > 0.05  # stays in, and is not trivial
    np.testing.assert_allclose(r_world, r_own, atol=1e-7)
    mapped = M.apply(s_own)
    mapped[:, 5] = s_world[:, 5] + np.remainder(mapped[:, 5] - s_world[:, 5] + math.pi,
                                                2 * math.pi) - math.pi
    np.testing.assert_allclose(s_world, mapped, atol=RUN_TOL * 1e3)


# -- condition (4) ---------------------------------------------------------------------


def test_condition_4_against_sampled_outlet_states(turns, model):
    """Allowed pairs: sampled outlet states of i, turned into j's frame, have a
    translation into j's inlet.  Refused pairs: a search finds one without."""
    rng = np.random.default_rng(5)
    funnels = turns.funnels
    refused = 0
    for i, f_i in enumerate(funnels):
        for j, f_j in enumerate(funnels):
            ok, _ = composable_turned(f_i, f_j, "shift-xyz-yaw", model)
            assert ok == bool(turns.composable[i, j])
            ys = _outlet_boundary(f_i, rng, 300)
            values = _least_v(f_j, _into_successor(model, f_i, f_j, ys))
            if ok:
                assert values.max() <= 1.0 + NUMERIC_TOL
                continue
            refused += 1
            starts = ys[np.argsort(values)[-2:]]
            assert _search_outside(model, f_i, f_j, starts) > 1.0 + REFUSED_MARGIN
    assert refused >= 2


def test_without_turns_the_rule_is_the_translation_projection(turns, model):
    """For funnels that start and end at yaw 0 the turned rule is condition (4) of
    translation placements (``composable_projection`` under ``shift-xy``)."""
    from funnelkit.offline.composability import composable_projection

    level = [f for f in turns.funnels if f.x0[-1][5] == 0.0 and f.x0[0][5] == 0.0]
    assert len(level) >= 4
    for f_i in level:
        for f_j in level:
            a = composable_turned(f_i, f_j, "shift-xyz-yaw", model)
            b = composable_projection(f_i, f_j, "shift-xy", model)
            assert a[0] == b[0] and a[1] == pytest.approx(b[1], abs=1e-9)


def _search_outside(model, f_i, f_j, starts) -> float:
    """The largest least-V of j over i's outlet boundary found by local searches."""
    L = np.linalg.cholesky(f_i.S[-1] / f_i.rho[-1])

    def value(w):
        y = f_i.x0[-1] + np.linalg.solve(L.T, w / np.linalg.norm(w))
        return -_least_v(f_j, _into_successor(model, f_i, f_j, y))

    best = -np.inf
    for y in starts:
        w = L.T @ (y - f_i.x0[-1])
        best = max(best, -minimize(value, w, method="BFGS").fun)
    return best


def test_successor_placement_and_its_start_errors(turns, geometry, model):
    """A successor placed after ``i`` (itself placed anywhere) for an outlet state
    passes its inlet test exactly when condition (4)'s least V says so; its start
    lies in the look-ahead's start-error ellipsoid about the nominal child pose,
    and it is turned by the nominal end yaw (no turn error)."""
    rng = np.random.default_rng(6)
    i, checked = 1, 0
    f_i = turns.funnels[i]
    for _ in range(3):
        M = _motion(model, rng)
        after = geometry.place(i, M.apply(f_i.x0[0]))
        _, _, _, end = geometry.place_batch(geometry.first_poses(M.apply(f_i.x0[0]),
                                                                 np.array([i])), np.array([i]))
        for j in np.flatnonzero(turns.composable[i]):
            f_j = turns.funnels[j]
            nominal = geometry.child_poses(end, np.array([i]), np.array([j]))[0]
            Sigma = geometry.position_start_error(i, j)
            for y in _outlet_boundary(f_i, rng, 10):
                x = after.to_world(y)
                value = geometry.inlet_after(after, i, j, x)
                assert value == pytest.approx(
                    _least_v(f_j, _into_successor(model, f_i, f_j, y)), rel=1e-7)
                assert value <= 1.0 + NUMERIC_TOL
                placed = geometry.place_after(after, i, j, x)
                assert placed.turn == pytest.approx(math.remainder(
                    nominal[3] - f_j.x0[0][5], 2 * math.pi), abs=NUMERIC_TOL)
                assert PlacedTrack(f_j, placed).evaluate(x, 0.0)[0] == pytest.approx(value,
                                                                                    rel=1e-7)
                e = np.array(placed.position) - nominal[:3]
                assert e @ np.linalg.solve(Sigma, e) <= 1.0 + 1e-7
                checked += 1
    assert checked > 50


# -- the swept check ----------------------------------------------------------------


def test_turned_swept_check_equals_the_check_of_the_turned_funnel(turns, geometry, model):
    """Obstacles moved into the funnel's frame (the checker) against the funnel's
    arrays turned into the world (StateMotion) and checked unmoved."""
    rng = np.random.default_rng(8)
    checker = SweptShadowChecker()
    f = turns.funnels[3]
    agree = 0
    for _ in range(30):
        M = _motion(model, rng)
        placement = geometry.place(3, M.apply(f.x0[0]))
        world = StateMotion.turn(model, placement.turn)
        x0, S, _ = world.place_funnel(f.x0, f.S, f.K)
        x0[:, :3] += np.array(placement.position) - x0[0, :3]
        mine = SweptShadows.from_funnel(f, (0, 1, 2), 0.25)
        theirs = SweptShadows.from_arrays(x0, S, f.rho, (0, 1, 2), 0.25)
        centre = x0[rng.integers(len(x0)), :3] + rng.normal(size=3) * 0.6
        from funnelkit.core.polytope import HPolytope

        box = HPolytope.from_vertices(centre + rng.uniform(-0.2, 0.2, size=(8, 3)))
        a = checker.check(mine, placement.motion(2), [box], margin_cap=50.0)
        b = checker.check(theirs, RigidMotion.identity(3, 2), [box], margin_cap=50.0)
        assert a.clear == b.clear
        if a.clear:
            assert a.margin == pytest.approx(b.margin, rel=1e-6, abs=1e-6)
        agree += 1
    assert agree == 30


# -- the library file and the config ----------------------------------------------------


def test_library_is_written_as_version_4_and_mismatches_are_refused(turns, tmp_path):
    path = tmp_path / "turns.h5"
    write_library(turns, path)
    with h5py.File(path) as h5:
        assert int(h5.attrs["format_version"]) == 4
        assert h5["composable"].attrs["successor_turn"] == "nominal-end"
    back = read_library(path)
    assert back.placement == "shift-xyz-yaw" and back.inlet_set == "projection"
    np.testing.assert_array_equal(back.composable, turns.composable)

    def broken(edit):
        other = tmp_path / "broken.h5"
        other.write_bytes(path.read_bytes())
        with h5py.File(other, "a") as h5:
            edit(h5)
        with pytest.raises(LibraryFormatError) as info:
            read_library(other)
        assert "\n" not in str(info.value)
        return str(info.value)

    assert "successor_turn" in broken(lambda h5: h5.attrs.modify("format_version", 3))

    def as_version_3(h5):
        h5.attrs.modify("format_version", 3)
        del h5["composable"].attrs["successor_turn"]

    assert "format_version 4" in broken(as_version_3)
    assert "successor_turn" in broken(lambda h5: h5["composable"].attrs.__delitem__(
        "successor_turn"))
    broken(lambda h5: h5["composable"].attrs.modify("successor_turn", "actual"))
    assert "format_version" in broken(
        lambda h5: h5["composable"].attrs.modify("placement", "shift-xy"))
    assert "projection" in broken(lambda h5: h5["composable"].attrs.modify("inlet_set", "slice"))


def test_config_refuses_yaw_placement_with_the_slice_inlet():
    text = """
model: quad3d
trajectories:
  start: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 2.0, 0.0, 0.0, 0.0, 0.0, 0.0]
  library:
    - {name: straight, end: [1.0, 0, 0, 0, 0, 0, 2.0, 0, 0, 0, 0, 0]}
composability: {placement: shift-xyz-yaw, inlet_set: slice}
"""
    with pytest.raises(ConfigError, match="projection"):
        parse_config(text, "t.yaml")
    config = parse_config(text.replace("slice", "projection"), "t.yaml")
    assert config.placement == "shift-xyz-yaw"


# -- flight ------------------------------------------------------------------------


def test_flight_with_turns_stays_in_its_funnels(turns, geometry):
    forest_settings, fl = settings_from_config_text(turns.config_yaml)
    fl = dataclasses.replace(fl, max_time_s=6.0)
    forest = generate_forest3d(dataclasses.replace(forest_settings, length_m=14.0), 2)
    log = Flight(turns, forest, fl, "funnel", "random", 0, geometry=geometry).run()
    assert log.outcome in ("goal", "no_safe_plan", "timeout")
    assert log.funnel_exits == 0
    turned = [p.turn for _, p, _, _ in log.flown]
    assert any(abs(t) > 0.05 for t in turned)  # the flight did fly turned placements


def test_placement_state_matrix_is_the_turn(turns, geometry, model):
    """``Placement.state_matrix`` (the plots' world funnel) is the model's turn."""
    rng = np.random.default_rng(9)
    f = turns.funnels[1]
    M = _motion(model, rng)
    placement = geometry.place(1, M.apply(f.x0[0]))
    np.testing.assert_allclose(placement.state_matrix(12), model.turn_matrix(placement.turn),
                               atol=NUMERIC_TOL)


def test_planner_reach_bounds_every_turned_placement(turns, geometry, model):
    """The planner's tree filter radius (sequence reach plus the largest start
    offset) holds every shadow box of every placed, turned sequence from the
    state (the farthest point of a box is one of its corners)."""
    import itertools

    from funnelkit.online.planning.planner import FunnelPlanner

    planner = FunnelPlanner(geometry, geometry.checker(), horizon=2, preview=1)
    rng = np.random.default_rng(10)
    f = turns.funnels[0]
    pick = np.array(list(itertools.product((0, 1), repeat=3)))  # (8, 3): lo or hi per axis
    for _ in range(3):
        x = _motion(model, rng).apply(f.x0[0] + rng.normal(size=12) * 0.01)
        levels = planner.sequence_tree(x, geometry.admits(x))
        assert len(levels) == 3 and len(levels[2]["funnel"])
        assert any(np.any(np.abs(lv["turn"]) > 0.3) for lv in levels)
        far = 0.0
        for lv in levels:
            for k in range(len(lv["funnel"])):
                funnel, grow = geometry.sections.row_funnel(int(lv["row"][k]))
                s = geometry.sections.shadows(funnel, grow + float(lv["shift"][k]))
                corners = np.where(pick[None] == 0, s.lo[:, None], s.hi[:, None]).reshape(-1, 3)
                turn = float(lv["turn"][k])
                R = _yaw_turn(model, turn)
                world = (corners - lv["start"][k]) @ R.T + lv["position"][k]
                far = max(far, float(np.linalg.norm(world - x[:3], axis=1).max()))
        assert far <= planner.reach
