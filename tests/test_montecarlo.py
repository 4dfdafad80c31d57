"""Monte Carlo funnel check on synthetic straight-flight funnels."""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.linalg

from funnelkit.library.types import Funnel, FunnelLibrary
from funnelkit.models import model_for_library
from funnelkit.models.plane2d import Plane2D, UncertaintyBounds
from funnelkit.offline.verify import (
    STRATEGIES,
    random_extreme_uncertainty,
    sample_boundary,
    verify_funnel,
    verify_library,
    worst_case_uncertainty,
)

SPEED = 10.0  # m/s
#: The inlet samples must satisfy V = rho(0) up to rounding.
BOUNDARY_TOL = 1e-10
#: Brute-force grid maximum vs closed-form worst case (relative, disc grid resolution).
GRID_TOL = 1e-3
#: Monte Carlo max ratio vs scipy solve_ivp on the same trajectory (relative).
SOLVER_TOL = 1e-6
SAMPLES = 150
DURATION = 0.5  # s
#: Input limit (rad/s^2) of the synthetic libraries: far above these funnels' demands.
INPUT_BOUND = 1e3


def straight_funnel(name: str, rho0: float, growth: float, duration: float = DURATION) -> Funnel:
    """Trim flight along +y at 10 m/s with an LQR on (x, psi, psidot) and
    ``rho(t) = rho0 exp(growth t)``; the along-track y is uncontrollable, so
    it gets a fixed weight and no feedback."""
    t = np.linspace(0.0, duration, 26)
    N = len(t)
    x0 = np.stack([0.0 * t, SPEED * t, np.full(N, math.pi / 2), 0.0 * t], axis=1)
    A = np.array([[0.0, SPEED, 0.0], [0.0, 0.0, 1.0], [0.0, 0.0, 0.0]])
    B = np.array([[0.0], [0.0], [1.0]])
    P = scipy.linalg.solve_continuous_are(A, B, np.diag([1.0, 1.0, 0.1]), np.eye(1))
    K = np.zeros((1, 4))
    K[0, [0, 2, 3]] = (B.T @ P)[0]
    S = np.zeros((4, 4))
    S[np.ix_([0, 2, 3], [0, 2, 3])] = P
    S[1, 1] = 1.0
    return Funnel(
        name,
        t,
        x0,
        np.zeros((N, 1)),
        np.repeat(K[None], N, 0),
        np.repeat(S[None], N, 0),
        np.zeros((N, 4, 4)),
        rho0 * np.exp(growth * t),
        verified=True,
    )


def library_of(
    funnels: list[Funnel], wind_set: str = "x-interval", input_bound: float = INPUT_BOUND
) -> FunnelLibrary:
    return FunnelLibrary(
        "plane2d",
        ("x", "y", "psi", "psidot"),
        {
            "v_nominal": SPEED,
            "v_min": 9.5,
            "v_max": 10.5,
            "wind_min": -0.3,
            "wind_max": 0.3,
            "wind_set": wind_set,
        },
        tuple(funnels),
        np.zeros((len(funnels), len(funnels))),
        "end",
        input_min=(-input_bound,),
        input_max=(input_bound,),
    )


@pytest.fixture(scope="module")
def tiny() -> Funnel:
    return straight_funnel("tiny", rho0=1e-4, growth=0.0)


@pytest.fixture(scope="module")
def huge() -> Funnel:
    return straight_funnel("huge", rho0=0.5, growth=3.0)


@pytest.mark.parametrize("wind_set", ["x-interval", "disc"])
def test_too_small_funnel_escapes(tiny, wind_set):
    model = model_for_library(library_of([tiny], wind_set))
    check = verify_funnel(tiny, model, samples=SAMPLES, seed=1)
    assert check.escapes > 0 and not check.passed
    assert check.max_ratio > 1.0
    # Far outside the funnel the greedy worst case need not give the largest
    # ratio (a constant extreme can drift further), but it must find escapes.
    assert check.strategy_escapes["worst_case"] > 0
    assert check.max_ratio == max(check.strategy_max_ratio.values())
    assert tiny.t[0] < check.first_escape_time <= tiny.t[-1]
    assert set(check.strategy_max_ratio) == set(STRATEGIES)


def test_worst_case_is_worst_on_a_marginal_funnel():
    marginal = straight_funnel("marginal", rho0=0.5, growth=0.0)
    check = verify_funnel(marginal, model_for_library(library_of([marginal])), samples=300, seed=2)
    assert check.escapes > 0
    assert check.worst_strategy == "worst_case"


@pytest.mark.parametrize("wind_set", ["x-interval", "disc"])
def test_huge_funnel_has_no_escapes(huge, wind_set):
    model = model_for_library(library_of([huge], wind_set))
    check = verify_funnel(huge, model, samples=SAMPLES, seed=1)
    assert check.passed and check.escapes == 0
    assert check.max_ratio < 1.0
    assert math.isnan(check.first_escape_time)


def test_same_seed_same_result(tiny, huge):
    library = library_of([tiny, huge])
    first = verify_library(library, samples=60, seed=7)
    second = verify_library(library, samples=60, seed=7)
    assert first == second
    other = verify_library(library, samples=60, seed=8)
    assert other[0].max_ratio != first[0].max_ratio


def test_library_funnel_result_does_not_depend_on_order(tiny, huge):
    forward = verify_library(library_of([tiny, huge]), samples=30, seed=3)
    alone = verify_library(library_of([tiny]), samples=30, seed=3)
    assert forward[0] == alone[0]


def test_progress_is_called_per_funnel(tiny, huge):
    calls = []
    verify_library(
        library_of([tiny, huge]),
        samples=6,
        seed=0,
        progress=lambda i, n, c: calls.append((i, n, c.name)),
    )
    assert calls == [(0, 2, "tiny"), (1, 2, "huge")]


def test_inlet_samples_lie_on_the_boundary(tiny, huge):
    rng = np.random.default_rng(0)
    for funnel in (tiny, huge):
        states = sample_boundary(funnel, 500, rng)
        values = np.array([funnel.value(x, funnel.t[0]) for x in states])
        np.testing.assert_allclose(values / funnel.rho[0], 1.0, atol=BOUNDARY_TOL)
        # Uniform directions: the deviations are not all in one half-space.
        assert np.all(np.abs(np.mean(states - funnel.x0[0], axis=0)) < 0.2 * np.std(states, axis=0))


def max_vdot_on_grid(model, x: np.ndarray, grad: np.ndarray) -> float:
    """max of grad . f(x, 0, theta) over a fine grid of the true set (speed x wind)."""
    bounds = model.bounds
    speeds = np.linspace(bounds.v_min, bounds.v_max, 11)
    if bounds.wind_set == "x-interval":
        winds = np.stack([np.linspace(bounds.wind_min, bounds.wind_max, 41), np.zeros(41)], 1)
    else:
        radii, angles = np.meshgrid(
            np.linspace(0.0, bounds.wind_radius, 9), np.linspace(0.0, 2.0 * np.pi, 721)
        )
        winds = np.stack([(radii * np.cos(angles)).ravel(), (radii * np.sin(angles)).ravel()], 1)
    thetas = np.array([[v, *w] for v in speeds for w in winds])
    states = np.broadcast_to(x, (len(thetas), 4))
    return float((model.dynamics_array(states, np.zeros((len(thetas), 1)), thetas) @ grad).max())


@pytest.mark.parametrize("wind_set", ["x-interval", "disc"])
def test_worst_case_rule_matches_brute_force(wind_set):
    model = model_for_library(library_of([], wind_set))
    rng = np.random.default_rng(4)
    for _ in range(25):
        x = rng.uniform([-5, -5, -np.pi, -2], [5, 5, np.pi, 2])
        grad = rng.standard_normal(4)
        theta = worst_case_uncertainty(model, x[None], grad[None])[0]
        rule = model.dynamics_array(x, np.zeros(1), theta) @ grad
        grid = max_vdot_on_grid(model, x, grad)
        assert rule >= grid - 1e-12
        assert rule <= grid + GRID_TOL * max(1.0, abs(grid))


@pytest.mark.parametrize("wind_set", ["x-interval", "disc"])
def test_random_extremes_lie_on_the_set_boundary(wind_set):
    model = model_for_library(library_of([], wind_set))
    bounds = model.bounds
    theta = random_extreme_uncertainty(model.uncertainty, 200, np.random.default_rng(5))
    assert set(np.unique(theta[:, 0])) == {bounds.v_min, bounds.v_max}
    if wind_set == "disc":
        np.testing.assert_allclose(np.hypot(theta[:, 1], theta[:, 2]), bounds.wind_radius)
    else:
        assert set(np.unique(theta[:, 1])) == {bounds.wind_min, bounds.wind_max}
        assert np.all(theta[:, 2] == 0.0)


def test_integration_matches_an_independent_solver():
    """With a one-point uncertainty set every strategy flies the same system,
    so the worst sample's ratio can be recomputed with scipy and the funnel's
    own scalar ``control`` / ``value``."""
    from scipy.integrate import solve_ivp

    funnel = straight_funnel("marginal", rho0=0.5, growth=0.0)
    library = library_of([funnel])
    # A one-point set (a steady wind, which a library's bounds may not hold: built directly).
    point = UncertaintyBounds(
        v_nominal=SPEED, v_min=10.3, v_max=10.3, wind_min=0.2, wind_max=0.2, wind_set="x-interval"
    )
    model = Plane2D(point, input_min=library.input_min, input_max=library.input_max)
    check = verify_funnel(funnel, model, samples=30, seed=6)
    theta = np.array([10.3, 0.2, 0.0])

    def rhs(t, x):
        return model.dynamics_array(x, funnel.control(x, t), theta)

    times = np.linspace(funnel.t[0], funnel.t[-1], 501)
    solution = solve_ivp(
        rhs,
        (times[0], times[-1]),
        check.worst_initial_state,
        t_eval=times,
        rtol=1e-10,
        atol=1e-12,
        max_step=1e-3,
    )
    ratios = [
        funnel.value(x, t) / funnel.interpolate("rho", t) for x, t in zip(solution.y.T, times)
    ]
    assert max(ratios[1:]) == pytest.approx(check.max_ratio, rel=SOLVER_TOL)
