"""The H-infinity Riccati stage: residuals, limits, closed forms and an
independent implementation's answers (/work/shared/reference)."""

from __future__ import annotations

import dataclasses
import math
import re
from pathlib import Path

import numpy as np
import pytest
from scipy.linalg import expm
from scipy.optimize import brentq

from funnelkit.config.build import ControllerConfig, load_config, make_model
from funnelkit.core.errors import NumericalError
from funnelkit.library.types import Trajectory
from funnelkit.models.plane2d import Plane2D, UncertaintyBounds
from funnelkit.offline.riccati import solve_lqr_riccati, solve_riccati
from funnelkit.offline.trajectory import (
    optimize_trajectory,
    trajectory_input,
    trajectory_state,
)

ROOT = Path(__file__).resolve().parents[1]
REFERENCE = Path("/work/shared/reference")

#: Agreement with the independent reference implementation (relative to the
#: largest entry); both integrate with tolerances near 1e-10.
REFERENCE_RTOL = 1e-6
#: Agreement with closed forms (expm of the Hamiltonian, scalar tan solution).
CLOSED_FORM_RTOL = 1e-7
#: Five-point differences on ~0.6 ms steps: their error h^4 |S^(5)| / 30
#: stays ~1e-5 relative even in the last 0.01 s, where S relaxes to S_T at
#: a rate of ~100/s (K ~ R^-1 S_T[3, 3]).
FD_SAMPLES = 1601
FD_RTOL = 1e-4
#: Exact identities (K = R^-1 B' S, Sdot = rhs(S), S(T) = S_T) up to rounding.
IDENTITY_RTOL = 1e-12
#: Loewner-order checks: eigenvalues above -this times |S| count as >= 0.
ORDER_TOL = 1e-9
#: The reported escape time is where |S| passes a large threshold, a hair
#: before the true blow-up.
ESCAPE_TIME_TOL = 1e-3

#: The paper-like weights used throughout (independent of the tunable config).
WEIGHTS = ControllerConfig(
    Q=np.diag([10.0, 0.5, 10.0, 1.0]),
    R=np.array([[0.1]]),
    gamma=5.0,
    S_T=np.diag([100.0, 5.0, 100.0, 10.0]),
)


def reference_model() -> Plane2D:
    return Plane2D(UncertaintyBounds(10.0, 9.5, 10.5, -0.3, 0.3, wind_set="x-interval"))


def explicit_rhs(S, A, B, D, Q, R, gamma):
    """-(Q + S A + A' S - S (B R^-1 B' - gamma^-2 D D') S), written out afresh."""
    Rinv = np.linalg.inv(R)
    W = 0.0 if math.isinf(gamma) else 1.0 / gamma**2
    return -(Q + S @ A + A.T @ S - S @ (B @ Rinv @ B.T - W * D @ D.T) @ S)


def relative_error(a, b):
    return float(np.max(np.abs(np.asarray(a) - np.asarray(b))) / np.max(np.abs(b)))


def relmax(a):
    return float(np.max(np.abs(a)))


@pytest.fixture(scope="module")
def model():
    return make_model(load_config(ROOT / "configs" / "plane2d.yaml"))


@pytest.fixture(scope="module")
def left20(model):
    config = load_config(ROOT / "configs" / "plane2d.yaml")
    spec = next(s for s in config.trajectories.library if s.name == "left20")
    return optimize_trajectory(model, spec, config.trajectories)


@pytest.fixture(scope="module")
def controller(model, left20):
    return solve_riccati(model, left20, WEIGHTS)


def load_case(name):
    data = np.load(REFERENCE / f"{name}.npz")
    traj = Trajectory(str(data["name"]), data["t"], data["x0"], data["u0"])
    S_T = data["Q"] if name == "trim_case" else 10.0 * data["Q"]
    config = ControllerConfig(Q=data["Q"], R=data["R"], gamma=float(data["gamma"]), S_T=S_T)
    return data, traj, config


# -- against the independent implementation and closed forms ---------------------


@pytest.mark.parametrize("name", ["trim_case", "trim_tuned_case"])
def test_matches_the_reference_implementation(name):
    data, traj, config = load_case(name)
    ctrl = solve_riccati(reference_model(), traj, config)
    assert relative_error(ctrl.S, data["S"]) < REFERENCE_RTOL
    assert relative_error(ctrl.K, data["K"]) < REFERENCE_RTOL
    assert relative_error(ctrl.Sdot, data["Sdot"]) < REFERENCE_RTOL


@pytest.mark.parametrize("gamma", [5.0, math.inf])
def test_trim_matches_the_hamiltonian_closed_form(gamma):
    # On the trim A, B, D are constant, so S(t) = Y X^-1 with
    # [X; Y](t) = expm(H (t - T)) [I; S_T], H = [[A, -M], [-Q, -A']].
    data, traj, config = load_case("trim_tuned_case")
    model = reference_model()
    ctrl = solve_riccati(model, traj, dataclasses.replace(config, gamma=gamma))
    A, B, D = model.linearize(traj.x[0], traj.u[0])
    M = B @ np.linalg.solve(config.R, B.T)
    if math.isfinite(gamma):
        M = M - D @ D.T / gamma**2
    H = np.block([[A, -M], [-config.Q, -A.T]])
    for t, S in zip(traj.t, ctrl.S):
        XY = expm(H * (t - traj.t[-1])) @ np.vstack([np.eye(4), config.S_T])
        assert relative_error(S, np.linalg.solve(XY[:4].T, XY[4:].T).T) < CLOSED_FORM_RTOL


def scalar_escape_time(q, s_T, gamma):
    """Backward time for s' = -(q + s^2 / gamma^2) to blow up from s_T."""
    return gamma / math.sqrt(q) * (math.pi / 2 - math.atan(s_T / (gamma * math.sqrt(q))))


def test_uncontrollable_coordinate_follows_the_scalar_solution():
    # Flying +y, the y error is neither controllable nor coupled: with diagonal
    # weights S_yy solves -s' = q + s^2 / gamma^2, s(T) = s_T, i.e. a tangent.
    data, traj, config = load_case("trim_case")
    ctrl = solve_riccati(reference_model(), traj, config)
    q, s_T, g = config.Q[1, 1], config.S_T[1, 1], config.gamma
    phase = math.sqrt(q) / g * (traj.t[-1] - traj.t) + math.atan(s_T / (g * math.sqrt(q)))
    assert relative_error(ctrl.S[:, 1, 1], g * math.sqrt(q) * np.tan(phase)) < CLOSED_FORM_RTOL


@pytest.mark.parametrize("horizon", [0.3, 0.7])
def test_escape_is_reported_at_the_closed_form_time(horizon):
    # Tiny weights on the other coordinates keep them from escaping first; the
    # y coordinate then escapes after exactly `horizon` seconds, backwards.
    _, traj, config = load_case("trim_case")
    Q = np.diag([0.01, 0.5, 0.01, 0.01])
    gamma = brentq(lambda g: scalar_escape_time(0.5, 0.5, g) - horizon, 1e-3, 10.0)
    with pytest.raises(NumericalError) as info:
        solve_riccati(reference_model(), traj, dataclasses.replace(config, Q=Q, S_T=Q, gamma=gamma))
    t = float(re.search(r"escapes at t=([-0-9.e]+)", info.value.problem).group(1))
    assert t == pytest.approx(traj.t[-1] - horizon, abs=ESCAPE_TIME_TOL)


# -- residuals and identities on a turning trajectory ---------------------------------


def test_end_value_gain_and_rate_identities(model, left20, controller):
    assert controller.S.shape == (len(left20.t), 4, 4)
    assert controller.K.shape == (len(left20.t), 1, 4)
    np.testing.assert_array_equal(controller.t, left20.t)
    assert controller.gamma == WEIGHTS.gamma
    # Weights are given in the path frame (cross-track, along-track, ...).
    E_T = model.path_frame(left20.x[-1])
    np.testing.assert_allclose(controller.S[-1], E_T @ WEIGHTS.S_T @ E_T.T, rtol=IDENTITY_RTOL)
    for i in range(len(left20.t)):
        A, B, D = model.linearize(left20.x[i], left20.u[i])
        S = controller.S[i]
        np.testing.assert_allclose(S, S.T, rtol=0, atol=IDENTITY_RTOL * relmax(S))
        K = np.linalg.inv(WEIGHTS.R) @ B.T @ S
        np.testing.assert_allclose(controller.K[i], K, rtol=0, atol=IDENTITY_RTOL * relmax(K))
        E = model.path_frame(left20.x[i])
        rate = explicit_rhs(S, A, B, D, E @ WEIGHTS.Q @ E.T, WEIGHTS.R, WEIGHTS.gamma)
        np.testing.assert_allclose(
            controller.Sdot[i], rate, rtol=0, atol=IDENTITY_RTOL * relmax(rate) * 10
        )


def test_finite_differences_of_S_satisfy_the_riccati_equation(model, left20):
    # Resample the trajectory finely (its own interpolants), solve, and
    # compare five-point differences of S with the equation's right-hand side.
    t = np.linspace(0.0, left20.duration, FD_SAMPLES)
    x, u = trajectory_state(left20, model, t), trajectory_input(left20, t)
    ctrl = solve_riccati(model, Trajectory("left20_fine", t, x, u), WEIGHTS)
    h, S = t[1] - t[0], ctrl.S
    derivative = (S[:-4] - 8.0 * S[1:-3] + 8.0 * S[3:-1] - S[4:]) / (12.0 * h)
    rates = []
    for i in range(2, len(t) - 2):
        A, B, D = model.linearize(x[i], u[i])
        E = model.path_frame(x[i])
        rates.append(explicit_rhs(S[i], A, B, D, E @ WEIGHTS.Q @ E.T, WEIGHTS.R, WEIGHTS.gamma))
    assert relative_error(derivative, np.array(rates)) < FD_RTOL
    # Sdot is dS/dt itself (S rises steeply to S_T here, so the sign matters).
    assert relative_error(derivative, ctrl.Sdot[2:-2]) < FD_RTOL


def test_large_gamma_approaches_lqr_from_above(model, left20):
    # S_gamma decreases in the Loewner order as gamma grows, towards the LQR
    # solution, with an error of order gamma^-2 (a factor ~100 per decade).
    lqr = solve_lqr_riccati(model, left20, WEIGHTS)
    assert math.isinf(lqr.gamma)
    previous, errors = None, []
    for gamma in (1e2, 1e3, 1e4):
        S = solve_riccati(model, left20, dataclasses.replace(WEIGHTS, gamma=gamma)).S
        scale = relmax(S)
        assert np.linalg.eigvalsh(S - lqr.S).min() >= -ORDER_TOL * scale
        if previous is not None:
            assert np.linalg.eigvalsh(previous - S).min() >= -ORDER_TOL * scale
        errors.append(relative_error(S, lqr.S))
        previous = S
    assert errors[0] / errors[1] > 50 and errors[1] / errors[2] > 50


def test_hinf_gain_differs_from_lqr_by_the_disturbance_term(model, left20, controller):
    lqr = solve_lqr_riccati(model, left20, WEIGHTS)
    assert np.linalg.eigvalsh(controller.S - lqr.S).min() >= -ORDER_TOL * relmax(controller.S)
    assert relative_error(controller.S, lqr.S) > 1e-3


def test_too_small_gamma_raises_naming_gamma(model, left20):
    with pytest.raises(NumericalError) as info:
        solve_riccati(model, left20, dataclasses.replace(WEIGHTS, gamma=0.05))
    assert info.value.where == "controller for 'left20'"
    assert "escapes at t=" in info.value.problem
    assert "gamma = 0.05" in info.value.hint and "larger gamma" in info.value.hint
