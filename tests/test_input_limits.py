"""Input limits: stored in the library (format v2), known to the model, applied
by the Monte Carlo check and the flight, and reported by ``funnelkit inspect``."""

from __future__ import annotations

import dataclasses
import json
import math

import h5py
import numpy as np
import pytest
from cli_helpers import assert_one_line_error, funnelkit
from conftest_online import SMALL_TURNS, make_library, write_synthetic
from test_montecarlo import library_of, straight_funnel

from funnelkit.config.build import make_model, parse_config
from funnelkit.config.flight import FlightSettings
from funnelkit.core.arrays import ArrayValidationError
from funnelkit.core.errors import LibraryFormatError
from funnelkit.library.io import FORMAT_VERSION, read_library, write_library
from funnelkit.models import model_for_library
from funnelkit.models.plane2d import Plane2D, UncertaintyBounds
from funnelkit.offline.verify import verify_funnel
from funnelkit.online.simulation.simulate import Flight
from funnelkit.online.world.forest import Forest

BOUNDS = UncertaintyBounds(10.0, 9.5, 10.5, -0.3, 0.3, "disc")
#: The conic solver's extremes of u over a section vs the closed form (relative).
SOLVER_REL_TOL = 1e-6
#: Monte Carlo with clipped input vs scipy's solve_ivp of the clipped closed loop (relative).
SOLVER_TOL = 1e-5
#: A value printed to 3 significant figures is within this of the true one (relative).
PRINTED_REL = 5e-3
#: The printed input bound is at most this times the sampled largest demand.
LOOSE_FACTOR = 1.05
CONFIG = """
trajectories:
  input_bound: 7.5
  library:
    - {name: straight, end: [0.0, 10.0, 1.5707963, 0.0]}
"""


# -- the file ------------------------------------------------------------------


def test_library_round_trip_keeps_the_input_limits(tmp_path):
    library = make_library(SMALL_TURNS, input_bound=12.5)
    path = tmp_path / "lib.h5"
    write_library(library, path)
    with h5py.File(path) as h5:
        assert int(h5.attrs["format_version"]) == FORMAT_VERSION == 3
        np.testing.assert_array_equal(h5["model"].attrs["input_min"], [-12.5])
        np.testing.assert_array_equal(h5["model"].attrs["input_max"], [12.5])
    again = read_library(path)
    assert again.input_min == (-12.5,) and again.input_max == (12.5,)
    assert again.names == library.names
    for a, b in zip(library.funnels, again.funnels):
        for key in ("t", "x0", "u0", "K", "S", "rho"):
            np.testing.assert_array_equal(getattr(a, key), getattr(b, key))
    model = model_for_library(again)
    np.testing.assert_array_equal(model.input_min, [-12.5])
    np.testing.assert_array_equal(model.input_max, [12.5])


def test_a_version_1_file_is_refused_in_one_line(tmp_path):
    path = tmp_path / "old.h5"
    write_synthetic(path)
    with h5py.File(path, "a") as h5:
        h5.attrs["format_version"] = 1
        del h5["model"].attrs["input_min"]
        del h5["model"].attrs["input_max"]
    with pytest.raises(LibraryFormatError, match="format_version 1 is not supported") as error:
        read_library(path)
    assert "\n" not in str(error.value) and "funnelkit build" in str(error.value)
    assert_one_line_error(
        funnelkit("inspect", path), 2, "format_version 1", "not supported", "funnelkit build"
    )


@pytest.mark.parametrize("key", ["input_min", "input_max"])
def test_a_version_2_file_without_limits_names_the_attribute(tmp_path, key):
    path = tmp_path / "lib.h5"
    write_synthetic(path)
    with h5py.File(path, "a") as h5:
        del h5["model"].attrs[key]
    with pytest.raises(LibraryFormatError, match=f"'/model' attribute '{key}'"):
        read_library(path)


@pytest.mark.parametrize(
    "lower, upper, words",
    [
        ((-1.0, -1.0), (1.0, 1.0), "entries"),  # two limits for one input
        ((1.0,), (-1.0,), "input_min < input_max"),
        ((-math.inf,), (1.0,), "finite"),
        ((-1.0,), (1.0, 2.0), "shape"),
    ],
)
def test_library_limits_are_validated(lower, upper, words):
    library = library_of([straight_funnel("s", rho0=0.1, growth=0.0)])
    with pytest.raises(ArrayValidationError, match=words):
        dataclasses.replace(library, input_min=lower, input_max=upper)


# -- the model -----------------------------------------------------------------


def test_the_model_knows_its_limits_and_clips_to_them():
    unlimited = Plane2D(BOUNDS)
    assert np.all(np.isinf(unlimited.input_max)) and np.all(unlimited.input_min < 0)
    np.testing.assert_array_equal(unlimited.saturate(np.array([1e9])), [1e9])
    limited = Plane2D(BOUNDS, input_min=(-2.0,), input_max=(3.0,))
    demands = np.array([[-5.0], [-2.0], [0.5], [3.0], [7.0]])
    np.testing.assert_array_equal(limited.saturate(demands), [[-2.0], [-2.0], [0.5], [3.0], [3.0]])
    with pytest.raises(ArrayValidationError, match="input_min < input_max"):
        Plane2D(BOUNDS, input_min=(1.0,), input_max=(1.0,))
    with pytest.raises(ArrayValidationError, match="one per input"):
        Plane2D(BOUNDS, input_min=(-1.0, -1.0), input_max=(1.0, 1.0))


def test_make_model_takes_the_limits_from_the_config():
    model = make_model(parse_config(CONFIG))
    np.testing.assert_array_equal(model.input_min, [-7.5])
    np.testing.assert_array_equal(model.input_max, [7.5])
    default = make_model(parse_config(CONFIG.replace("  input_bound: 7.5\n", "")))
    np.testing.assert_array_equal(default.input_max, [20.0])


# -- the demand inside a funnel ---------------------------------------------------


def test_max_input_demand_matches_a_conic_solver():
    """The extremes over each section of ``u0 - K xbar``, found by cvxpy (Clarabel),
    against the closed form."""
    import cvxpy as cp

    funnel = make_library({"right20": 20.0}).funnels[0]
    lower, upper = funnel.input_demand()
    for i in (0, len(funnel.t) // 2, len(funnel.t) - 1):
        S, K, u0, rho = funnel.S[i], funnel.K[i][0], funnel.u0[i][0], funnel.rho[i]
        z = cp.Variable(4)
        inside = [cp.quad_form(z, cp.psd_wrap(S)) <= rho]
        high = cp.Problem(cp.Maximize(u0 - K @ z), inside)
        low = cp.Problem(cp.Minimize(u0 - K @ z), inside)
        high.solve(solver=cp.CLARABEL)
        low.solve(solver=cp.CLARABEL)
        assert upper[i, 0] == pytest.approx(high.value, rel=SOLVER_REL_TOL)
        assert lower[i, 0] == pytest.approx(low.value, rel=SOLVER_REL_TOL)
    at_samples = np.max(np.maximum(-lower, upper), axis=0)
    demand = funnel.max_input_demand()
    assert np.all(demand >= at_samples)
    # Between samples too: the bound covers a dense sweep of the interpolated funnel.
    dense = 0.0
    for t in np.linspace(funnel.t[0], funnel.t[-1], 2001):
        S, K = funnel.interpolate("S", t), funnel.interpolate("K", t)
        radius = np.sqrt(funnel.interpolate("rho", t) * K[0] @ np.linalg.solve(S, K[0]))
        dense = max(dense, abs(funnel.interpolate("u0", t)[0]) + radius)
    assert demand[0] >= dense
    assert demand[0] <= 1.05 * dense  # and is not loose on a smooth funnel


# -- saturation in the Monte Carlo check and in flight ---------------------------


def test_verify_clips_the_input_of_a_demanding_funnel():
    funnel = straight_funnel("wide", rho0=0.5, growth=3.0)
    demand = float(funnel.max_input_demand()[0])
    free = verify_funnel(funnel, model_for_library(library_of([funnel])), samples=60, seed=3)
    assert free.saturated_steps == 0 and free.saturated_samples == 0
    # Every trajectory stays in the funnel, so its demands stay below the bound.
    assert 0.0 < free.max_abs_input[0] <= demand
    limit = 0.3 * demand
    clipped_model = model_for_library(library_of([funnel], input_bound=limit))
    clipped = verify_funnel(funnel, clipped_model, samples=60, seed=3)
    assert clipped.max_abs_input[0] > limit
    assert 0 < clipped.saturated_steps <= clipped.samples * clipped.steps
    assert 0 < clipped.saturated_samples <= clipped.samples


def test_verify_flies_the_clipped_plant():
    """One-point uncertainty: the worst sample, re-flown by scipy with the input
    clipped, reaches the same ratio."""
    from scipy.integrate import solve_ivp

    funnel = straight_funnel("wide", rho0=0.5, growth=0.0)
    limit = 0.3 * float(funnel.max_input_demand()[0])
    library = library_of([funnel], input_bound=limit)
    # A one-point set (a steady wind, which a library's bounds may not hold: built directly).
    point = UncertaintyBounds(library.parameters["v_nominal"], 10.3, 10.3, 0.2, 0.2, "x-interval")
    model = Plane2D(point, input_min=library.input_min, input_max=library.input_max)
    check = verify_funnel(funnel, model, samples=30, seed=6)
    assert check.saturated_steps > 0
    theta = np.array([10.3, 0.2, 0.0])

    def rhs(t, x):
        u = np.clip(funnel.control(x, t), -limit, limit)
        return model.dynamics_array(x, u, theta)

    times = np.linspace(funnel.t[0], funnel.t[-1], 501)
    solution = solve_ivp(rhs, (times[0], times[-1]), check.worst_initial_state, t_eval=times,
                         rtol=1e-10, atol=1e-12, max_step=1e-3)
    ratios = [
        funnel.value(x, t) / funnel.interpolate("rho", t) for x, t in zip(solution.y.T, times)
    ]
    assert max(ratios[1:]) == pytest.approx(check.max_ratio, rel=SOLVER_TOL)


def test_a_flight_clips_the_plant_input_and_counts_it():
    library = make_library(SMALL_TURNS, input_bound=20.0)
    empty = Forest(30.0, (-10, 10, 0, 30), ())
    settings = FlightSettings(max_time_s=3.0)
    free = Flight(library, empty, settings, "funnel", "adversarial", 0).run()
    assert free.saturated_steps == 0
    limit = 0.5 * free.max_abs_input[0]
    tight = make_library(SMALL_TURNS, input_bound=limit)
    log = Flight(tight, empty, settings, "funnel", "adversarial", 0).run()
    u = np.array([row[5] for row in log.rows])
    demand = np.array([row[-1] for row in log.rows])
    assert np.all(np.abs(u) <= limit)
    clipped = np.abs(demand) > limit
    assert log.saturated_steps == int(clipped.sum()) > 0
    np.testing.assert_array_equal(u[clipped], np.sign(demand[clipped]) * limit)
    np.testing.assert_array_equal(u[~clipped], demand[~clipped])
    assert log.max_abs_input[0] == pytest.approx(np.abs(demand).max())


def test_fly_writes_the_saturation_metrics(tmp_path):
    path = tmp_path / "lib.h5"
    write_synthetic(path, input_bound=1e-3)
    out = tmp_path / "run"
    result = funnelkit("fly", "--library", path, "--forest", "seed1", "--wind", "adversarial",
                       "--out", out, "--no-plot")
    metrics = json.loads((out / "metrics.json").read_text())
    # The exit code is the one ``fly --help`` documents for the outcome flown.
    documented = {"goal": 0, "collision": 1, "left_forest": 1, "no_safe_plan": 4, "timeout": 5}
    assert result.returncode == documented[metrics["outcome"]], result.stderr
    assert metrics["saturated_steps"] > 0
    assert metrics["max_abs_input"][0] > 1e-3
    assert metrics["input_min"] == [-1e-3] and metrics["input_max"] == [1e-3]


# -- inspect ---------------------------------------------------------------------


def _sampled_max_input(funnel, rng, times=400, directions=4000) -> np.ndarray:
    """``(m,)``: the largest ``|u0 - K xbar|`` over points ``xbar`` on the boundary
    ``xbar' S xbar = rho`` of the funnel at ``times`` instants (its samples and
    between them, the arrays interpolated linearly), ``directions`` each."""
    t = np.union1d(funnel.t, np.linspace(funnel.t[0], funnel.t[-1], times))
    n = funnel.S.shape[1]
    z = rng.standard_normal((directions, n))
    z /= np.linalg.norm(z, axis=1, keepdims=True)
    best = np.zeros(funnel.u0.shape[1])
    for tau in t:
        i = min(max(np.searchsorted(funnel.t, tau, side="right") - 1, 0), len(funnel.t) - 2)
        a = (tau - funnel.t[i]) / (funnel.t[i + 1] - funnel.t[i])

        def at(values, i=i, a=a):
            return (1 - a) * values[i] + a * values[i + 1]

        # xbar = sqrt(rho) L^-T z with S = L L' puts every z on the boundary.
        L = np.linalg.cholesky(at(funnel.S))
        xbar = np.sqrt(at(funnel.rho)) * np.linalg.solve(L.T, z.T).T
        u = at(funnel.u0) - xbar @ at(funnel.K).T
        best = np.maximum(best, np.abs(u).max(axis=0))
    return best


def test_inspect_shows_the_demand_and_the_limit(tmp_path):
    """The printed ``max |u|`` bounds every input the controller demands on the
    funnel's boundary at its samples and between them (sampled here, not asked of
    the library), and is not loose by more than a small factor."""
    path = tmp_path / "lib.h5"
    library = write_synthetic(path, input_bound=12.5)
    result = funnelkit("inspect", path)
    assert result.returncode == 0, result.stderr
    assert "max |u|" in result.stdout and "u limit" in result.stdout
    lines = result.stdout.splitlines()
    (header,) = [line for line in lines if "max |u|" in line]
    column = [c.strip() for c in header.split("┃")].index("max |u|")
    rng = np.random.default_rng(3)
    for funnel in library.funnels:
        (line,) = [line for line in lines if f" {funnel.name} " in line]
        printed = float(line.split("│")[column])
        sampled = float(_sampled_max_input(funnel, rng)[0])
        # Printed to 3 significant figures: at most half a unit of the third off.
        assert printed >= sampled * (1 - PRINTED_REL) and printed <= LOOSE_FACTOR * sampled
        assert "±12.5" in line
