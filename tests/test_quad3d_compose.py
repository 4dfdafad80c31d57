"""The mechanisms that make quad3d funnels compose, each checked by independent means:

- ``funnel.max_step`` (:func:`capped_step`) keeps every sweep step within the cap
  and lands on every knot, and so bounds the certificate's chord term
  ``f(x0) - chord velocity`` by ``h/2 max |x0''|`` plus the collocation's own
  mismatch, both measured on the dense nominal;
- ``funnel.trim_tail`` appends steady flight that the true dynamics follow;
- ``funnel.outlet_target``'s cylinder is the set of states whose non-placed part lies
  in the inlet's projection (sampled points, the placement's best shift by brute force).
"""

from __future__ import annotations

import numpy as np
import pytest

from funnelkit.config.build import make_model, parse_config
from funnelkit.core.errors import NumericalError
from funnelkit.library.types import Trajectory
from funnelkit.offline.outlet import capped_step, inlet_cylinder
from funnelkit.offline.remainder import interval_linear_model
from funnelkit.offline.riccati import solve_riccati
from funnelkit.offline.sweep import _Nominal
from funnelkit.offline.tail import append_trim_tail
from funnelkit.offline.trajectory import optimize_trajectory, trajectory_spline

#: Relative slack for maxima taken over dense samples rather than the supremum.
DENSE_SLACK = 0.05
DENSE_POINTS = 4000

CONFIG = """
model: quad3d
uncertainty: {disturbance_radius: 0.05}
trajectories:
  start: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 2.0, 0.0, 0.0, 0.0, 0.0, 0.0]
  samples: 11
  input_min: [0.0, 0.0, 0.0, 0.0]
  input_max: [3.8, 3.8, 3.8, 3.8]
  input_margin: 0.2
  input_rate_weight: 0.3
  state_bounds: {roll: 0.25, pitch: 0.25, rolldot: 1.0, pitchdot: 1.0}
  duration_bounds: [1.0, 2.0]
  library:
    - {name: left, end: [2.0, 0.25, 0.1, 0, 0, 0, 2.0, 0, 0, 0, 0, 0]}
controller:
  Q: [10.0, 10.0, 10.0, 3.0, 3.0, 3.0, 3.0, 3.0, 3.0, 0.3, 0.3, 0.3]
  R: [[1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0], [0.0, 0.0, 0.0, 1.0]]
  gamma: 5.0
  S_T: steady
funnel:
  inlet: invariant
  certificate: quadratic
  shape: free
  max_step: 0.02
composability: {placement: shift-xy, inlet_set: projection}
"""


@pytest.fixture(scope="module")
def manoeuvre():
    config = parse_config(CONFIG)
    model = make_model(config)
    spec = config.trajectories.library[0]
    trajectory = optimize_trajectory(model, spec, config.trajectories)
    return config, model, trajectory


@pytest.mark.parametrize("max_step", [None, 0.013, 0.05, 0.3])
def test_capped_steps_stay_within_the_cap_and_land_on_every_knot(max_step):
    rng = np.random.default_rng(7)
    knots = np.concatenate([[0.0], np.cumsum(rng.uniform(0.02, 0.2, 12))])
    t, steps = 0.0, []
    while t < knots[-1] - 1e-12:
        h = capped_step(t, rng.uniform(0.001, 0.4), knots, max_step)
        steps.append(h)
        t += h
    times = np.cumsum(steps)
    assert t == pytest.approx(knots[-1], abs=1e-12)
    for knot in knots[1:]:
        assert np.min(np.abs(times - knot)) < 1e-9
    if max_step is not None:
        assert max(steps) <= max_step * (1.0 + 1e-12)


def _chord_terms(model, trajectory, controller, h):
    """The certificate's ``c_a, c_b`` (:func:`interval_linear_model`) on a grid of step ``h``."""
    nominal = _Nominal(model, trajectory, controller)
    grid = [0.0]
    while grid[-1] < trajectory.t[-1] - 1e-12:
        grid.append(grid[-1] + capped_step(grid[-1], h, trajectory.t, h))
    worst = np.zeros(model.n_states)
    region = 1e-6 * np.eye(model.n_states)
    for t_a, t_b in zip(grid[:-1], grid[1:]):
        a, b = nominal.end(t_a), nominal.end(t_b)
        linear = interval_linear_model(model, a, b, t_b - t_a, region)
        worst = np.maximum(worst, np.maximum(np.abs(linear.c_a), np.abs(linear.c_b)))
    return worst


def test_step_cap_bounds_the_chord_term(manoeuvre):
    config, model, trajectory = manoeuvre
    controller = solve_riccati(model, trajectory, config.controller)
    spline = trajectory_spline(trajectory, model)
    t = np.linspace(trajectory.t[0], trajectory.t[-1], DENSE_POINTS)
    x, xdot, xddot = spline(t), spline(t, 1), spline(t, 2)
    u = np.stack([np.interp(t, trajectory.t, trajectory.u[:, j]) for j in range(4)], axis=1)
    theta = model.nominal_theta()
    mismatch = np.max(np.abs(np.array([model.dynamics(xi, ui, theta) for xi, ui in zip(x, u)])
                             - xdot), axis=0)
    curvature = np.max(np.abs(xddot), axis=0)
    coarse, fine = 0.1, 0.01
    c_coarse = _chord_terms(model, trajectory, controller, coarse)
    c_fine = _chord_terms(model, trajectory, controller, fine)
    bound = (mismatch + fine / 2.0 * curvature) * (1.0 + DENSE_SLACK) + 1e-12
    assert np.all(c_fine <= bound)
    roll_acc = model.state_names.index("rolldot")
    assert curvature[roll_acc] > 0.0  # a manoeuvre: the chord term is not trivially zero
    assert c_fine[roll_acc] < 0.5 * c_coarse[roll_acc]


def test_trim_tail_is_followed_by_the_true_dynamics(manoeuvre):
    _, model, trajectory = manoeuvre
    tailed = append_trim_tail(model, trajectory, 0.45)
    n_old = len(trajectory.t)
    assert tailed.t[-1] == pytest.approx(trajectory.t[-1] + 0.45, abs=1e-12)
    assert np.max(np.diff(tailed.t)) <= np.max(np.diff(trajectory.t)) * (1.0 + 1e-12)
    np.testing.assert_array_equal(tailed.x[:n_old], trajectory.x)
    theta = model.nominal_theta()
    from scipy.integrate import solve_ivp

    u_ref = model.input_reference()
    solution = solve_ivp(lambda _, x: model.dynamics(x, u_ref, theta),
                         (tailed.t[n_old - 1], tailed.t[-1]), tailed.x[n_old - 1],
                         t_eval=tailed.t[n_old - 1:], rtol=1e-11, atol=1e-12)
    assert np.max(np.abs(solution.y.T - tailed.x[n_old - 1:])) < 1e-8
    np.testing.assert_array_equal(tailed.u[n_old:], np.tile(u_ref, (len(tailed.t) - n_old, 1)))


def test_trim_tail_refuses_an_end_that_is_not_steady(manoeuvre):
    _, model, trajectory = manoeuvre
    x = trajectory.x.copy()
    x[-1, model.state_names.index("rolldot")] = 0.1
    rolling = Trajectory(trajectory.name, trajectory.t, x, trajectory.u)
    with pytest.raises(NumericalError, match="not a steady flight"):
        append_trim_tail(model, rolling, 0.3)


def test_inlet_cylinder_holds_exactly_the_states_a_shift_places_in_the_inlet():
    """``xbar' P xbar <= 1`` iff some translation puts the state in the inlet: the
    best shift found by least squares over the position block, independently."""
    rng = np.random.default_rng(11)
    n = 12
    B = rng.standard_normal((n, n))
    M_0 = B @ B.T + 0.5 * np.eye(n)
    keep = np.ones(n, bool)
    keep[:3] = False
    P = inlet_cylinder(M_0, keep)
    L = np.linalg.cholesky(M_0)
    for _ in range(300):
        xbar = rng.standard_normal(n) * rng.uniform(0.05, 1.5)
        # V(xbar - shift) = |L' (xbar - E s)|^2, minimised over s by least squares.
        s, *_ = np.linalg.lstsq(L.T[:, :3], L.T @ xbar, rcond=None)
        placed = xbar.copy()
        placed[:3] -= s
        best = float(placed @ M_0 @ placed)
        assert float(xbar @ P @ xbar) == pytest.approx(best, rel=1e-9, abs=1e-12)


@pytest.mark.parametrize("funnel_keys, key", [
    ("certificate: interval\n  max_step: 0.02", "funnel.max_step"),
    ("certificate: interval\n  outlet_target: 0.01", "funnel.outlet_target"),
    ("certificate: quadratic\n  max_step: -0.1", "funnel.max_step"),
    ("certificate: quadratic\n  trim_tail: -1", "funnel.trim_tail"),
    ("certificate: quadratic\n  outlet_target: 0.01", "funnel.outlet_target"),
])
def test_new_funnel_keys_are_validated_naming_the_key(funnel_keys, key):
    from funnelkit.core.errors import ConfigError

    text = CONFIG.replace("  certificate: quadratic\n  shape: free\n  max_step: 0.02",
                          f"  {funnel_keys}\n  shape: free")
    if key == "funnel.outlet_target":  # it needs the invariant inlet
        text = text.replace("inlet: invariant", "inlet: box")
    with pytest.raises(ConfigError) as info:
        parse_config(text)
    assert key in str(info.value) and "\n" not in str(info.value)


@pytest.mark.parametrize("value", ["-0.1", "fast"])
def test_input_rate_weight_is_validated(value):
    from funnelkit.core.errors import ConfigError

    with pytest.raises(ConfigError, match="trajectories.input_rate_weight"):
        parse_config(CONFIG.replace("input_rate_weight: 0.3", f"input_rate_weight: {value}"))


def test_input_rate_cost_is_the_integral_of_the_squared_input_rate():
    """Against a dense midpoint quadrature of the piecewise-linear input."""
    from funnelkit.offline.trajectory import collocation_cost

    rng = np.random.default_rng(5)
    u = list(rng.uniform(1.0, 3.0, (7, 4)))
    T, R, weight = 1.3, 0.7, 0.25
    t = np.linspace(0.0, T, len(u))
    dense = np.linspace(0.0, T, 6 * 30000 + 1)  # knots on the grid
    mid = 0.5 * (dense[1:] + dense[:-1])
    values = np.stack([np.interp(mid, t, np.array(u)[:, j]) for j in range(4)], axis=1)
    slopes = np.diff(np.stack([np.interp(dense, t, np.array(u)[:, j]) for j in range(4)],
                              axis=1), axis=0) / np.diff(dense)[:, None]
    energy = np.sum(np.sum(values**2, axis=1) * np.diff(dense))
    roughness = np.sum(np.sum(slopes**2, axis=1) * np.diff(dense))
    assert collocation_cost(u, T, R, rate_weight=weight) == pytest.approx(
        T + R * energy + weight * roughness, rel=1e-8)
    assert collocation_cost(u, T, R) == collocation_cost(u, T, R, rate_weight=0.0)


def test_trim_end_inputs_start_and_end_at_the_reference(manoeuvre):
    config, model, _ = manoeuvre
    text = CONFIG.replace("input_rate_weight: 0.3", "input_rate_weight: 0.3\n  "
                          "trim_end_inputs: true")
    config = parse_config(text)
    trajectory = optimize_trajectory(model, config.trajectories.library[0], config.trajectories)
    u_ref = model.input_reference()
    assert np.max(np.abs(trajectory.u[[0, -1]] - u_ref)) < 1e-6
