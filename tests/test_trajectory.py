"""Trajectory optimisation: checked by residuals, closed forms and independent
integration of the true dynamics, never against stored outputs."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import casadi
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from funnelkit.config.build import TrajectorySpec, load_config, make_model
from funnelkit.core.errors import NumericalError
from funnelkit.offline.trajectory import (
    BOUND_TOL,
    CollocationSolution,
    build_collocation,
    check_collocation,
    collocation_cost,
    hermite_simpson_defects,
    optimize_trajectory,
    trajectory_input,
    trajectory_state,
)

CONFIG = Path(__file__).resolve().parents[1] / "configs" / "plane2d.yaml"

#: Open-loop drift (m, rad) allowed when the true dynamics are integrated with
#: the interpolated input: far below the 0.05 m / 0.05 rad half-widths of the
#: funnels' desired initial set, and far above Hermite-Simpson's O(h^4) error
#: at h ~ 0.025 s.
OPEN_LOOP_TOL = 1e-5
#: Integration tolerances of the independent simulation.
SIM_RTOL, SIM_ATOL = 1e-11, 1e-12
#: Agreement of two solutions of the same (or a mirrored) problem.
SOLUTION_TOL = 1e-6
#: The config's end states are rounded to ~5 digits, so its left/right pairs
#: are mirror images only to this accuracy.
ROUNDED_MIRROR_TOL = 1e-4
#: Trapezoidal quadrature on 4000 panels is this accurate for the cost.
COST_RTOL = 1e-6
#: Agreement of the numpy and CasADi evaluations of the same expressions.
BACKEND_TOL = 1e-12


#: 10 m along the initial heading +y, ending with the exact heading pi/2.
EXACT_STRAIGHT = TrajectorySpec("exact_straight", (0.0, 10.0, math.pi / 2, 0.0))


@pytest.fixture(scope="module")
def config():
    return load_config(CONFIG)


@pytest.fixture(scope="module")
def model(config):
    return make_model(config)


@pytest.fixture(scope="module")
def library(model, config):
    tc = config.trajectories
    return {spec.name: optimize_trajectory(model, spec, tc) for spec in tc.library}


def quadrature_cost(traj, R, samples=4001):
    """J = T + R * integral of u^2 by a fine trapezoidal rule on the linear input."""
    t = np.linspace(0.0, traj.duration, samples)
    return traj.duration + R * np.trapezoid(trajectory_input(traj, t)[:, 0] ** 2, t)


def spec_named(config, name):
    return next(s for s in config.trajectories.library if s.name == name)


def mirror_states(x):
    """Reflection x -> -x about the start's heading line (psi -> pi - psi)."""
    x = np.array(x, dtype=float)
    return np.stack([-x[..., 0], x[..., 1], math.pi - x[..., 2], -x[..., 3]], axis=-1)


# -- assembly, without a solver -------------------------------------------------


def test_guess_interpolates_the_boundary_states(model, config):
    spec = spec_named(config, "left45")
    problem = build_collocation(model, spec, config.trajectories)
    assert problem.x_guess.shape == (config.trajectories.samples, 4)
    np.testing.assert_allclose(problem.x_guess[0], config.trajectories.start)
    np.testing.assert_allclose(problem.x_guess[-1], spec.end)
    chord = math.hypot(spec.end[0], spec.end[1])
    assert problem.T_guess == pytest.approx(chord / model.bounds.v_nominal)
    assert np.all(problem.u_guess == 0.0)


def test_straight_guess_is_already_the_solution(model, config):
    # 10 m north at 10 m/s: the straight-line guess with T = 1 s is exact.
    problem = build_collocation(model, EXACT_STRAIGHT, config.trajectories)
    defects = hermite_simpson_defects(
        model, list(problem.x_guess), list(problem.u_guess), problem.T_guess, problem.theta
    )
    assert np.max(np.abs(defects)) < BACKEND_TOL
    assert collocation_cost(list(problem.u_guess), problem.T_guess, problem.R) == 1.0


def exact_turn(t, rate, v):
    """Closed-form flight at constant yaw rate from the origin heading +y."""
    psi = math.pi / 2 + rate * t
    x = -v / rate * (np.sin(psi) - 1.0)
    y = -v / rate * (np.cos(psi) - 0.0)
    return np.stack([x, y, psi, np.full_like(t, rate)], axis=-1)


def test_defects_of_an_exact_turn_shrink_at_fourth_order(model):
    # Hermite-Simpson's defect on the exact solution is the local error, O(h^5)
    # per interval: halving h divides the largest defect by ~32.
    v = float(model.nominal_theta()[0])
    largest = []
    for N in (11, 21, 41):
        t = np.linspace(0.0, 1.0, N)
        x = exact_turn(t, 1.0, v)
        defects = hermite_simpson_defects(
            model, list(x), list(np.zeros((N, 1))), 1.0, model.nominal_theta()
        )
        largest.append(np.max(np.abs(defects)))
    assert largest[0] / largest[1] > 25 and largest[1] / largest[2] > 25


def test_numpy_and_casadi_evaluate_the_same_defects_and_cost(model):
    rng = np.random.default_rng(7)
    x, u = rng.normal(size=(6, 4)), rng.normal(size=(6, 1))
    theta = model.nominal_theta()
    ref = hermite_simpson_defects(model, list(x), list(u), 0.8, theta)
    xs, us = [casadi.DM(r) for r in x], [casadi.DM(r) for r in u]
    sym = hermite_simpson_defects(model, xs, us, 0.8, list(theta), ops=casadi)
    np.testing.assert_allclose(
        np.hstack([np.array(d).ravel() for d in sym]), np.hstack(ref), atol=BACKEND_TOL
    )
    cost = float(collocation_cost(us, 0.8, 0.1))
    assert cost == pytest.approx(float(collocation_cost(list(u), 0.8, 0.1)), abs=BACKEND_TOL)


def test_cost_integrates_a_linear_input_exactly():
    # u(t) = 2 + 3 t on [0, 1]: integral of u^2 = 4 + 6 + 3 = 13.
    t = np.linspace(0.0, 1.0, 5)
    u = list((2.0 + 3.0 * t)[:, None])
    assert collocation_cost(u, 1.0, 0.5) == pytest.approx(1.0 + 0.5 * 13.0, rel=1e-14)


# -- solutions ---------------------------------------------------------------------


def test_every_trajectory_satisfies_its_constraints(model, config, library):
    tc = config.trajectories
    for spec in tc.library:
        traj = library[spec.name]
        assert traj.x.shape == (tc.samples, 4) and traj.u.shape == (tc.samples, 1)
        np.testing.assert_allclose(np.diff(traj.t), traj.duration / (tc.samples - 1), rtol=1e-12)
        defects = hermite_simpson_defects(
            model, list(traj.x), list(traj.u), traj.duration, model.nominal_theta()
        )
        assert np.max(np.abs(defects)) <= tc.defect_tol
        assert traj.max_defect == pytest.approx(np.max(np.abs(defects)))
        np.testing.assert_allclose(traj.x[0], tc.start, atol=BOUND_TOL)
        np.testing.assert_allclose(traj.x[-1], spec.end, atol=BOUND_TOL)
        lo_u, hi_u = tc.planning_limits  # the plant's limits, less input_margin
        assert np.all(traj.u >= lo_u - BOUND_TOL) and np.all(traj.u <= hi_u + BOUND_TOL)
        assert np.max(np.abs(traj.x[:, 3])) <= tc.state_bounds["psidot"] + BOUND_TOL
        lo, hi = tc.duration_bounds
        assert lo - BOUND_TOL <= traj.duration <= hi + BOUND_TOL
        # At constant speed the path is at least the chord: T >= chord / v.
        chord = math.hypot(spec.end[0] - tc.start[0], spec.end[1] - tc.start[1])
        assert traj.duration >= chord / model.bounds.v_nominal - BOUND_TOL
        assert traj.cost == pytest.approx(quadrature_cost(traj, tc.R), rel=COST_RTOL)


def test_true_dynamics_with_the_nominal_input_reach_the_end(model, config, library):
    theta = model.nominal_theta()
    for spec in config.trajectories.library:
        traj = library[spec.name]

        def rhs(t, x, traj=traj):
            return np.array(model.dynamics(x, trajectory_input(traj, t), theta))

        sim = solve_ivp(
            rhs,
            (0.0, traj.duration),
            traj.x[0],
            method="DOP853",
            rtol=SIM_RTOL,
            atol=SIM_ATOL,
            dense_output=True,
        )
        assert sim.success
        np.testing.assert_allclose(sim.y[:, -1], spec.end, atol=OPEN_LOOP_TOL)
        # The cubic interpolant follows the simulation between the knots too.
        mid = 0.5 * (traj.t[:-1] + traj.t[1:])
        np.testing.assert_allclose(
            trajectory_state(traj, model, mid), sim.sol(mid).T, atol=OPEN_LOOP_TOL
        )


def test_straight_flight_takes_one_second_without_input(model, config, library):
    # Closed form: 10 m at 10 m/s along the initial heading, J = T = 1.
    traj = optimize_trajectory(model, EXACT_STRAIGHT, config.trajectories)
    assert traj.duration == pytest.approx(1.0, abs=SOLUTION_TOL)
    assert np.max(np.abs(traj.u)) < SOLUTION_TOL
    assert traj.cost == pytest.approx(1.0, abs=SOLUTION_TOL)
    # The config's end heading is rounded (off by 3e-7 rad), which costs a
    # tiny S-turn but no measurable time.
    assert library["straight"].duration == pytest.approx(1.0, abs=SOLUTION_TOL)
    assert np.max(np.abs(library["straight"].u)) < ROUNDED_MIRROR_TOL


def test_mirrored_end_gives_the_mirrored_trajectory(model, config, library):
    left = library["left20"]
    spec = TrajectorySpec("mirror20", tuple(mirror_states(spec_named(config, "left20").end)))
    right = optimize_trajectory(model, spec, config.trajectories)
    assert right.duration == pytest.approx(left.duration, abs=SOLUTION_TOL)
    np.testing.assert_allclose(right.x, mirror_states(left.x), atol=SOLUTION_TOL)
    np.testing.assert_allclose(right.u, -left.u, atol=SOLUTION_TOL)
    # The config's right20 is the same up to the rounding of its end state.
    np.testing.assert_allclose(library["right20"].x, right.x, atol=ROUNDED_MIRROR_TOL)


def test_interpolants_hit_the_knots(model, library):
    traj = library["left60"]
    np.testing.assert_allclose(trajectory_state(traj, model, traj.t), traj.x, atol=1e-12)
    np.testing.assert_allclose(trajectory_input(traj, traj.t), traj.u, atol=1e-12)
    mid = 0.5 * (traj.t[3] + traj.t[4])
    np.testing.assert_allclose(trajectory_input(traj, mid), 0.5 * (traj.u[3] + traj.u[4]))
    assert trajectory_state(traj, model, mid).shape == (4,)


# -- failures --------------------------------------------------------------------------


def test_unreachable_end_raises_naming_the_trajectory(model, config, capfd):
    # 100 m at 10 m/s needs 10 s, beyond duration_bounds[1] = 5 s.
    spec = TrajectorySpec("faraway", (0.0, 100.0, math.pi / 2, 0.0))
    with pytest.raises(NumericalError) as info:
        optimize_trajectory(model, spec, config.trajectories)
    assert info.value.where == "trajectory 'faraway'"
    assert "duration_bounds" in info.value.hint
    assert capfd.readouterr().out == ""


def test_too_tight_yaw_rate_raises(model, config):
    # A 60 degree turn within 5 s needs a mean yaw rate of 0.21 rad/s.
    tight = dataclasses.replace(
        config.trajectories, state_bounds={**config.trajectories.state_bounds, "psidot": 0.01}
    )
    with pytest.raises(NumericalError, match="trajectory 'left60'"):
        optimize_trajectory(model, spec_named(config, "left60"), tight)


def test_check_rejects_a_perturbed_solution(model, config, library):
    traj = library["left30"]
    problem = build_collocation(model, spec_named(config, "left30"), config.trajectories)
    x = np.array(traj.x)
    x[20, 0] += 1e-3
    bad = CollocationSolution(x, np.array(traj.u) * 10.0, traj.duration, "x", True, 0, 0.0)
    max_defect, problems = check_collocation(model, problem, bad, config.trajectories.defect_tol)
    assert max_defect > config.trajectories.defect_tol
    assert any("defect" in p for p in problems)
    assert any(p.startswith("input 0 ") and "outside the limits" in p for p in problems)


def test_solver_prints_nothing(model, config, capfd):
    optimize_trajectory(model, spec_named(config, "right10"), config.trajectories)
    captured = capfd.readouterr()
    assert captured.out == "" and captured.err == ""
