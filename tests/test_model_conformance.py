"""Conformance suite: every registered model (``funnelkit.models.MODELS``) against
independent oracles, never against numbers the code printed.

* ``linearize`` against central differences of the numpy dynamics (at the
  nominal uncertainty, as its contract says; ``D`` against the derivative in
  the disturbance directions);
* the Taylor parts against the dynamics: equal at the expansion point, the
  error shrinking like ``|xbar|^(order+1)``;
* the remainder bounds (``remainder_bound``, ``interval_disturbance``) against
  sampled true errors: the true dynamics must stay inside the Taylor model
  driven by the enlarged uncertainty polytope (a hull test per sample), and
  at 80% of the bound it must not, on some case (so the samples reach it);
* placement against RK4 runs of the true plant, placed and mapped back;
* the uncertainty vertices against the set written out independently;
* the mirror, where declared, against RK4 runs of the true plant.

The models and their independent descriptions are the rows of
``tests/model_cases.py``.
"""

from __future__ import annotations

import math

import casadi
import numpy as np
import pytest
from model_cases import CASES
from scipy.optimize import nnls

from funnelkit.core.arrays import wrap_angle
from funnelkit.models import MODELS
from funnelkit.models.base import Model
from funnelkit.offline.interval import EndPoint

ALL_CASES = [case for name in MODELS for case in CASES.get(name, [])]
MIRRORED = [case for case in ALL_CASES if case.model.mirror() is not None]
PLACED = [(case, mode) for case in ALL_CASES for mode in case.placement_modes]
TAYLOR_ORDERS = (1, 2, 3)

#: Relative step of the central differences; their error is ~step^2 |f'''|.
FD_STEP = 1e-5
FD_TOL = 1e-7
#: Two evaluations of the same formula (numpy, math, CasADi, vectorised, or an
#: affine identity) agree to rounding (absolute, units of xdot ~ 10).
SAME_FORMULA_TOL = 1e-11
#: The Taylor model equals the dynamics at the expansion point to rounding.
EXPANSION_POINT_TOL = 1e-11
#: Taylor errors below this are rounding, not truncation (units of xdot).
TAYLOR_NOISE = 1e-11
#: The fitted log-log slope of the Taylor error may fall this far below order + 1.
SLOPE_TOL = 0.15
#: A point is in a convex hull when a convex combination reaches it to this (sup norm).
HULL_TOL = 1e-9
#: Weight of the sum-to-one row in the hull test (relative to the points' size).
HULL_WEIGHT = 1e4
#: At this fraction of a remainder bound the enlarged polytope must miss some
#: sampled error (on some case of each model) by MISSED_BY: the bound is tight
#: to 20%, so the samples reach it and the soundness check can fail.
TIGHT_FRACTION = 0.8
MISSED_BY = 1e-6
#: Random funnels (or intervals) per remainder check.
REMAINDER_TRIALS = 6
#: RK4 runs that are images of each other take the same steps and agree to rounding.
STEP = 0.01
STEPS = 150
TRAJECTORY_TOL = 1e-8
#: A wrongly mapped disturbance must move the trajectory by more than this.
SENSITIVE = 1e-4
#: Mirror images of vertices match to this (as in funnelkit.offline.mirror).
VERTEX_MATCH_TOL = 1e-9


def case_ids(case):
    return case.label


def placed_ids(item):
    case, mode = item
    return f"{case.label}-{mode}"


# -- helpers ---------------------------------------------------------------------


def f(model, x, u, theta) -> np.ndarray:
    return np.asarray(model.dynamics(x, u, theta), dtype=float)


def random_state(case, rng) -> np.ndarray:
    x = rng.normal(size=case.model.n_states) * case.state_scale
    angular = np.asarray(case.model.angular)
    if case.angle_range is None:
        x[angular] = rng.uniform(-math.pi, math.pi, angular.sum())
    else:
        half = np.asarray(case.angle_range, float)[angular]
        x[angular] = rng.uniform(-half, half)
    return x


def random_input(case, rng) -> np.ndarray:
    return case.input_centre + rng.normal(size=case.model.n_inputs) * case.input_scale


def state_difference(model, a, b) -> np.ndarray:
    d = np.asarray(a, float) - np.asarray(b, float)
    return np.where(model.angular, wrap_angle(d), d)


def evaluate_taylor(parts, xbar):
    """``F(xbar)`` (n,), ``B(xbar)`` (n, m) and ``G(xbar)`` (n, n_theta) from the
    model's polynomials (:class:`funnelkit.models.base.TaylorParts`)."""
    return (
        np.array([p(xbar) for p in parts.F]),
        np.array([[p(xbar) for p in row] for row in parts.B]),
        np.array([[p(xbar) for p in row] for row in parts.G]),
    )


def taylor_polynomials(parts) -> list:
    return list(parts.F) + [p for row in parts.B for p in row] + [p for row in parts.G for p in row]


def random_gain(case, rng) -> np.ndarray:
    """A random feedback gain ``K`` (m, n) of the case's typical size."""
    return rng.normal(size=(case.model.n_inputs, case.model.n_states)) * case.gain_scale


def random_shape(case, rng) -> np.ndarray:
    """An ``S`` whose sublevel set ``xbar' S xbar <= 1`` has the case's half-widths
    along the coordinates and random correlations between them."""
    n = case.model.n_states
    C = rng.normal(size=(n, n + 2))
    C = C @ C.T
    d = 1.0 / np.sqrt(np.diag(C))
    correlation = d[:, None] * C * d[None, :]
    D = np.diag(case.deviation_scale)
    return np.linalg.inv(D @ correlation @ D)


def ellipsoid_points(S, rho, rng, count) -> np.ndarray:
    """Points of ``xbar' S xbar <= rho``: random boundary points, the extreme
    points along every coordinate, and some interior points."""
    n = len(S)
    w, V = np.linalg.eigh(S)
    root_inv = (V / np.sqrt(w)) @ V.T
    z = rng.normal(size=(count, n))
    z /= np.linalg.norm(z, axis=1, keepdims=True)
    boundary = math.sqrt(rho) * z @ root_inv
    S_inv = np.linalg.inv(S)
    axes = np.sqrt(rho / np.diag(S_inv))[:, None] * S_inv.T
    inside = boundary[: count // 4] * rng.uniform(0.0, 1.0, (count // 4, 1))
    return np.concatenate([boundary, axes, -axes, inside])


def hull_gap(points, target) -> tuple[float, float]:
    """Bounds ``(lower, upper)`` on how far ``target`` lies from the convex hull of ``points``.

    Non-negative least squares on ``[points'; W 1'] l = [target; W]``: its residual
    is at most the Euclidean distance to the hull (every convex combination is
    feasible with zero penalty), so it is a ``lower`` bound; the weights,
    normalised to sum to one, reach a point of the hull whose sup-norm distance
    is an ``upper`` bound.  A point is inside when ``upper`` is at rounding level.
    """
    points = np.asarray(points, float)
    target = np.asarray(target, float)
    scale = max(1.0, float(np.abs(points).max()))
    A = np.vstack([points.T, HULL_WEIGHT * scale * np.ones((1, len(points)))])
    weights, lower = nnls(A, np.r_[target, HULL_WEIGHT * scale])
    upper = float(np.max(np.abs(weights @ points / weights.sum() - target)))
    return float(lower), upper


def minkowski_sum(parts) -> np.ndarray:
    """Every sum of one vertex of each part: their hull is the parts' Minkowski sum."""
    total = np.zeros((1, parts[0].shape[1]))
    for part in parts:
        sums = total[:, None, :] + np.asarray(part, float)[None, :, :]
        total = sums.reshape(-1, total.shape[1])
    return total


def smooth_input(case, rng):
    scale = case.input_scale if case.run_input_scale is None else case.run_input_scale
    a = rng.normal(size=case.model.n_inputs) * scale
    omega, phase = rng.uniform(1.0, 4.0), rng.uniform(0.0, 2.0 * math.pi)
    return lambda t: a * math.sin(omega * t + phase)


def smooth_theta(case, rng):
    """A disturbance path in the (convex) true set: a moving blend of two members."""
    first, second = case.members(rng, 1)[0], case.extremes(rng, 1)[0]
    omega, phase = rng.uniform(1.0, 4.0), rng.uniform(0.0, 2.0 * math.pi)

    def theta(t):
        w = 0.5 * (1.0 + math.sin(omega * t + phase))
        return (1.0 - w) * first + w * second

    return theta


def run_steps(case) -> int:
    return STEPS if case.run_steps is None else case.run_steps


def rk4(model, x, u_of, theta_of, steps: int = STEPS) -> np.ndarray:
    """The true plant by fixed-step RK4 (written here, not taken from simulate.py)."""
    x = np.asarray(x, dtype=float)
    out = [x]
    for k in range(steps):
        t = k * STEP
        u_a, u_m, u_b = u_of(t), u_of(t + 0.5 * STEP), u_of(t + STEP)
        th_a, th_m, th_b = theta_of(t), theta_of(t + 0.5 * STEP), theta_of(t + STEP)
        k1 = f(model, x, u_a, th_a)
        k2 = f(model, x + 0.5 * STEP * k1, u_m, th_m)
        k3 = f(model, x + 0.5 * STEP * k2, u_m, th_m)
        k4 = f(model, x + STEP * k3, u_b, th_b)
        x = x + STEP / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        out.append(x)
    return np.array(out)


# -- registry and declarations ------------------------------------------------------


def test_every_registered_model_has_conformance_cases():
    for name, cls in MODELS.items():
        assert CASES.get(name), (
            f"model {name!r} is registered in funnelkit.models.MODELS but has no rows in "
            "tests/model_cases.py CASES: add them so the conformance suite checks it"
        )
        for case in CASES[name]:
            assert type(case.model) is cls and case.model.name == name


@pytest.mark.parametrize("case", ALL_CASES, ids=case_ids)
def test_declarations_have_consistent_sizes(case):
    model = case.model
    n, m = model.n_states, model.n_inputs
    assert len(model.cyclic) == len(model.angular) == n
    assert model.input_min.shape == model.input_max.shape == (m,)
    p = len(model.nominal_theta())
    x = random_state(case, np.random.default_rng(0))
    parts = model.taylor_parts(x, 1)
    assert len(parts.F) == n
    assert len(parts.B) == n and all(len(row) == m for row in parts.B)
    assert len(parts.G) == n and all(len(row) == p for row in parts.G)
    assert model.uncertainty_gain(x).shape == (n, p)
    assert model.uncertainty_gain(np.stack([x, x, x])).shape == (3, n, p)
    assert model.input_reference().shape == (m,)
    assert model.theta_vertices().shape[1] == p
    assert all(part.shape[1] == p for part in model.uncertainty_parts())
    assert case.members(np.random.default_rng(0), 3).shape == (3, p)


@pytest.mark.parametrize("case", ALL_CASES, ids=case_ids)
def test_geometry_declarations_are_what_the_online_stage_reads(case):
    """Positions are the first two (or, in 3-D, three) states (cyclic, not
    angular), with a vertical axis in 3-D only; a heading, if declared, is a
    cyclic angle; the placements are known ones; progress is along a position
    axis; the disturbance has a component per position axis; the sensor faces
    a unit direction of the position space; the stored parameters rebuild the
    same model."""
    from funnelkit.core.choices import PLACEMENTS

    model = case.model
    dim = len(model.position)
    assert tuple(model.position) in ((0, 1), (0, 1, 2))
    assert all(model.cyclic[k] and not model.angular[k] for k in model.position)
    if dim == 3:
        assert model.vertical_axis in range(dim)
    else:
        assert model.vertical_axis is None
    if model.heading_index is not None:
        assert model.cyclic[model.heading_index] and model.angular[model.heading_index]
    else:
        assert "shift-xy-heading" not in model.placements
    if model.position_vectors:  # the 2-D placements do not turn them
        assert "shift-xy-heading" not in model.placements
        assert all(len(v) == dim for v in model.position_vectors)
    assert set(model.placements) <= set(PLACEMENTS)
    assert model.progress_axis in range(dim)
    assert len(model.position_labels) == dim
    assert len(model.disturbance_names) == model.uncertainty.disturbance_dim == dim
    x = random_state(case, np.random.default_rng(1))
    assert model.sensor_direction(x).shape == (dim,)
    assert np.linalg.norm(model.sensor_direction(x)) == pytest.approx(1.0)
    assert model.speed_bound(x) > 0.0
    again = type(model).from_parameters(model.parameters(), model.input_min, model.input_max)
    assert again.parameters() == model.parameters()
    np.testing.assert_array_equal(again.theta_vertices(), model.theta_vertices())


@pytest.mark.parametrize("case", ALL_CASES, ids=case_ids)
def test_path_frame_is_orthogonal(case):
    rng = np.random.default_rng(1)
    for _ in range(5):
        x0 = random_state(case, rng)
        E = case.model.path_frame(x0)
        np.testing.assert_allclose(E @ E.T, np.eye(case.model.n_states), atol=SAME_FORMULA_TOL)


# -- dynamics and linearisation ----------------------------------------------------


@pytest.mark.parametrize("case", ALL_CASES, ids=case_ids)
def test_numpy_math_casadi_and_vectorised_dynamics_agree(case):
    model = case.model
    n, m, p = model.n_states, model.n_inputs, len(model.nominal_theta())
    rng = np.random.default_rng(2)
    xs = np.array([random_state(case, rng) for _ in range(6)])
    us = np.array([random_input(case, rng) for _ in range(6)])
    thetas = case.members(rng, 6)
    X, U, Th = casadi.SX.sym("x", n), casadi.SX.sym("u", m), casadi.SX.sym("theta", p)
    symbolic = casadi.Function("f", [X, U, Th], [casadi.vertcat(*model.dynamics(X, U, Th, casadi))])
    for x, u, theta in zip(xs, us, thetas):
        reference = f(model, x, u, theta)
        with_math = model.dynamics([float(v) for v in x], [float(v) for v in u], theta, ops=math)
        np.testing.assert_allclose(with_math, reference, rtol=0, atol=SAME_FORMULA_TOL)
        np.testing.assert_allclose(
            np.asarray(symbolic(x, u, theta)).ravel(), reference, rtol=0, atol=SAME_FORMULA_TOL
        )
    if hasattr(model, "dynamics_array"):
        batch = model.dynamics_array(xs, us, thetas)
        expected = np.array([f(model, x, u, th) for x, u, th in zip(xs, us, thetas)])
        np.testing.assert_allclose(batch, expected, rtol=0, atol=SAME_FORMULA_TOL)


@pytest.mark.parametrize("case", ALL_CASES, ids=case_ids)
def test_input_enters_through_the_input_matrix_and_theta_affinely(case):
    """``f(x, u, theta) = F(x) + B(x) u + G(x) theta``: what the SOS stage assumes,
    with ``B(x)`` the Taylor parts' input matrix at zero deviation and ``G(x)`` the
    model's ``uncertainty_gain``."""
    model = case.model
    rng = np.random.default_rng(3)
    for _ in range(10):
        x, u = random_state(case, rng), random_input(case, rng)
        _, B, G_taylor = evaluate_taylor(model.taylor_parts(x, 1), np.zeros(model.n_states))
        G = model.uncertainty_gain(x)
        np.testing.assert_allclose(G_taylor, G, rtol=0, atol=SAME_FORMULA_TOL)
        a, b = case.members(rng, 2)
        base = f(model, x, np.zeros(model.n_inputs), a)
        np.testing.assert_allclose(f(model, x, u, a) - base, B @ u, atol=SAME_FORMULA_TOL)
        np.testing.assert_allclose(
            f(model, x, u, a) - f(model, x, u, b), G @ (a - b), atol=SAME_FORMULA_TOL
        )
        for w in (-1.5, 0.3, 2.0):  # affine, not only convex, combinations
            mixed = f(model, x, u, (1 - w) * a + w * b)
            expect = (1 - w) * f(model, x, u, a) + w * f(model, x, u, b)
            np.testing.assert_allclose(mixed, expect, atol=SAME_FORMULA_TOL)


def central_jacobian(fun, z):
    z = np.asarray(z, dtype=float)
    columns = []
    for k in range(len(z)):
        h = FD_STEP * max(1.0, abs(z[k]))
        e = np.zeros_like(z)
        e[k] = h
        columns.append((fun(z + e) - fun(z - e)) / (2.0 * h))
    return np.stack(columns, axis=1)


@pytest.mark.parametrize("case", ALL_CASES, ids=case_ids)
def test_linearize_matches_central_differences(case):
    model = case.model
    theta0 = model.nominal_theta()
    rng = np.random.default_rng(4)
    for _ in range(10):
        x0, u0 = random_state(case, rng), random_input(case, rng)
        A, B, D = model.linearize(x0, u0)
        A_fd = central_jacobian(lambda x: f(model, x, u0, theta0), x0)
        B_fd = central_jacobian(lambda u: f(model, x0, u, theta0), u0)
        T_fd = central_jacobian(lambda th: f(model, x0, u0, th), theta0)
        np.testing.assert_allclose(A, A_fd, rtol=0, atol=FD_TOL * max(1.0, np.abs(A_fd).max()))
        np.testing.assert_allclose(B, B_fd, rtol=0, atol=FD_TOL)
        D_fd = T_fd[:, list(case.disturbance_columns)]
        np.testing.assert_allclose(D, D_fd, rtol=0, atol=FD_TOL)


# -- Taylor parts ---------------------------------------------------------------------


@pytest.mark.parametrize("order", TAYLOR_ORDERS)
@pytest.mark.parametrize("case", ALL_CASES, ids=case_ids)
def test_taylor_parts_equal_the_dynamics_at_the_expansion_point(case, order):
    model = case.model
    rng = np.random.default_rng(5)
    for _ in range(10):
        x0, u = random_state(case, rng), random_input(case, rng)
        theta = case.members(rng, 1)[0]
        parts = model.taylor_parts(x0, order)
        assert all(poly.degree <= order for poly in taylor_polynomials(parts))
        Fv, Bv, Gv = evaluate_taylor(parts, np.zeros(model.n_states))
        np.testing.assert_allclose(
            Fv + Bv @ u + Gv @ theta, f(model, x0, u, theta), rtol=0, atol=EXPANSION_POINT_TOL
        )


@pytest.mark.parametrize("order", TAYLOR_ORDERS)
@pytest.mark.parametrize("case", ALL_CASES, ids=case_ids)
def test_taylor_error_shrinks_at_order_plus_one(case, order):
    model = case.model
    rng = np.random.default_rng(6)
    scales = 0.5 ** np.arange(2, 9)
    for _ in range(8):
        x0, u = random_state(case, rng), random_input(case, rng)
        theta = case.extremes(rng, 1)[0]
        direction = rng.normal(size=model.n_states) * case.deviation_scale
        parts = model.taylor_parts(x0, order)
        errors = []
        for s in scales:
            Fv, Bv, Gv = evaluate_taylor(parts, s * direction)
            true = f(model, x0 + s * direction, u, theta)
            errors.append(np.linalg.norm(true - (Fv + Bv @ u + Gv @ theta)))
        errors = np.array(errors)
        above = errors > TAYLOR_NOISE
        if above.sum() < 3:
            assert np.all(errors[-3:] <= TAYLOR_NOISE), errors  # exact: a polynomial model
            continue
        slope = np.polyfit(np.log(scales[above]), np.log(errors[above]), 1)[0]
        assert slope >= order + 1 - SLOPE_TOL, (order, slope, errors)


# -- remainder bounds ------------------------------------------------------------------


_EXCESS: dict = {}


def remainder_excess(case, order) -> np.ndarray:
    """How far the true ``xdot`` lies from the Taylor model driven by
    ``theta_vertices(fraction * remainder_bound)``, at most, over sampled funnels,
    states and disturbances: ``(upper bound at fraction 1, lower bound at
    TIGHT_FRACTION)`` (see :func:`hull_gap`)."""
    key = ("remainder", case.label, order)
    if key in _EXCESS:
        return _EXCESS[key]
    model = case.model
    rng = np.random.default_rng(7)
    worst = np.zeros(2)
    for _ in range(REMAINDER_TRIALS):
        x0, S = random_state(case, rng), random_shape(case, rng)
        u0, K = random_input(case, rng), random_gain(case, rng)
        rho = rng.uniform(0.5, 1.5)
        try:
            eps = model.remainder_bound(S, rho, order, K, u0)
        except NotImplementedError:
            assert per_row_bound(model), f"{model.name} bounds its remainder in no way"
            pytest.skip(f"{model.name}'s remainder is no radius of d (per-row bound instead)")
        assert eps >= 0.0
        polytopes = [model.theta_vertices(eps), model.theta_vertices(TIGHT_FRACTION * eps)]
        parts = model.taylor_parts(x0, order)
        for xbar in ellipsoid_points(S, rho, rng, 8):
            u = u0 - K @ xbar  # the controller the bound is for
            Fv, Bv, Gv = evaluate_taylor(parts, xbar)
            for theta in np.concatenate([case.extremes(rng, 3), case.members(rng, 1)]):
                target = f(model, x0 + xbar, u, theta) - Fv - Bv @ u
                gaps = [hull_gap(V @ Gv.T, target) for V in polytopes]
                worst = np.maximum(worst, [gaps[0][1], gaps[1][0]])
    _EXCESS[key] = worst
    return worst


@pytest.mark.parametrize("order", TAYLOR_ORDERS)
@pytest.mark.parametrize("case", ALL_CASES, ids=case_ids)
def test_remainder_bound_covers_sampled_true_errors(case, order):
    assert remainder_excess(case, order)[0] <= HULL_TOL


@pytest.mark.parametrize("order", TAYLOR_ORDERS)
@pytest.mark.parametrize("name", list(MODELS))
def test_a_smaller_remainder_bound_misses_some_sampled_error(name, order):
    """The samples reach the bound on some case of every model, so the check
    above can fail."""
    assert max(remainder_excess(case, order)[1] for case in CASES[name]) > MISSED_BY


def per_row_bound(model) -> bool:
    """Does the model offer :meth:`Model.taylor_error_bound`?"""
    return type(model).taylor_error_bound is not Model.taylor_error_bound


PER_ROW = [case for case in ALL_CASES if per_row_bound(case.model)]


def box_points(half_widths, rng, count) -> np.ndarray:
    """Points of the box ``|xbar_i| <= h_i``: corners, faces and the interior."""
    h = np.asarray(half_widths, float)
    corners = rng.choice([-1.0, 1.0], size=(count, len(h)))
    faces = rng.uniform(-1.0, 1.0, (count, len(h)))
    faces[np.arange(count), rng.integers(len(h), size=count)] = rng.choice([-1.0, 1.0], count)
    inside = rng.uniform(-1.0, 1.0, (count, len(h)))
    return np.concatenate([corners, faces, inside]) * h


def per_row_excess(case, order) -> tuple[float, float]:
    """``(largest sampled error minus the bound, largest sampled error over the
    bound)`` across rows, boxes (bounding boxes of random funnels), states and
    disturbances, for :meth:`Model.taylor_error_bound`."""
    key = ("per-row", case.label, order)
    if key in _EXCESS:
        return _EXCESS[key]
    model = case.model
    rng = np.random.default_rng(18)
    excess, ratio = -np.inf, 0.0
    for _ in range(REMAINDER_TRIALS):
        x0, S = random_state(case, rng), random_shape(case, rng)
        u0, K = random_input(case, rng), random_gain(case, rng)
        h = np.sqrt(rng.uniform(0.5, 1.5) * np.diag(np.linalg.inv(S)))
        bound = model.taylor_error_bound(x0, u0, K, h, order)
        assert bound.shape == (model.n_states,) and np.all(bound >= 0.0)
        parts = model.taylor_parts(x0, order)
        for xbar in box_points(h, rng, 40):
            u = u0 - K @ xbar
            Fv, Bv, Gv = evaluate_taylor(parts, xbar)
            for theta in case.extremes(rng, 2):
                error = np.abs(f(model, x0 + xbar, u, theta) - (Fv + Bv @ u + Gv @ theta))
                excess = max(excess, float(np.max(error - bound)))
                live = bound > 0.0
                ratio = max(ratio, float(np.max(error[live] / bound[live], initial=0.0)))
    _EXCESS[key] = (excess, ratio)
    return _EXCESS[key]


@pytest.mark.parametrize("order", TAYLOR_ORDERS)
@pytest.mark.parametrize("case", PER_ROW, ids=case_ids)
def test_per_row_taylor_error_bound_covers_sampled_true_errors(case, order):
    assert per_row_excess(case, order)[0] <= HULL_TOL


@pytest.mark.parametrize("order", TAYLOR_ORDERS)
@pytest.mark.parametrize("name", sorted({c.model.name for c in PER_ROW}))
def test_a_smaller_per_row_bound_misses_some_sampled_error(name, order):
    """Some row of some case reaches TIGHT_FRACTION of its bound."""
    assert max(per_row_excess(case, order)[1] for case in CASES[name]) > TIGHT_FRACTION


def interval_excess(case, order) -> np.ndarray:
    """As :func:`remainder_excess` for ``interval_disturbance`` on an interval: the
    true deviation dynamics at ``tau`` (centre, input and gain interpolated
    linearly) against the blend of the two ends' Taylor models, driven by the
    Minkowski sum of ``uncertainty_parts(fraction * eps)``; the chord velocity
    of the centre enters both sides and cancels."""
    key = ("interval", case.label, order)
    if key in _EXCESS:
        return _EXCESS[key]
    model = case.model
    n = model.n_states
    rng = np.random.default_rng(8)
    worst = np.zeros(2)
    for _ in range(REMAINDER_TRIALS):
        x0_a = random_state(case, rng)
        x0_b = x0_a + rng.normal(size=n) * case.deviation_scale
        u0_a, u0_b = random_input(case, rng), random_input(case, rng)
        K_a, K_b = random_gain(case, rng), random_gain(case, rng)
        M_a = random_shape(case, rng)
        r_out = rng.uniform(1.0, 1.3)
        a, b = EndPoint(x0_a, u0_a, K_a), EndPoint(x0_b, u0_b, K_b)
        try:
            eps = model.interval_disturbance(M_a, r_out, a, b, order)
        except NotImplementedError:
            pytest.skip(f"{model.name} has no interval disturbance bound")
        polytopes = [
            minkowski_sum(model.uncertainty_parts(fraction * eps))
            for fraction in (1.0, TIGHT_FRACTION)
        ]
        parts_a = model.taylor_parts(x0_a, order)
        parts_b = model.taylor_parts(x0_b, order)
        for tau in np.r_[0.0, 0.5, 1.0, rng.uniform(0.0, 1.0, 2)]:
            x0 = (1 - tau) * x0_a + tau * x0_b
            u0, K = (1 - tau) * u0_a + tau * u0_b, (1 - tau) * K_a + tau * K_b
            for xbar in ellipsoid_points(M_a, r_out, rng, 4):
                Fa, Ba, Ga = evaluate_taylor(parts_a, xbar)
                Fb, Bb, Gb = evaluate_taylor(parts_b, xbar)
                drift = (1 - tau) * (Fa + Ba @ (u0_a - K_a @ xbar)) + tau * (
                    Fb + Bb @ (u0_b - K_b @ xbar)
                )
                G_blend = (1 - tau) * Ga + tau * Gb
                for theta in case.extremes(rng, 3):
                    target = f(model, x0 + xbar, u0 - K @ xbar, theta) - drift
                    gaps = [hull_gap(V @ G_blend.T, target) for V in polytopes]
                    worst = np.maximum(worst, [gaps[0][1], gaps[1][0]])
    _EXCESS[key] = worst
    return worst


@pytest.mark.parametrize("order", TAYLOR_ORDERS)
@pytest.mark.parametrize("case", ALL_CASES, ids=case_ids)
def test_interval_disturbance_covers_sampled_true_errors(case, order):
    assert interval_excess(case, order)[0] <= HULL_TOL


@pytest.mark.parametrize("order", TAYLOR_ORDERS)
@pytest.mark.parametrize("name", list(MODELS))
def test_a_smaller_interval_disturbance_misses_some_sampled_error(name, order):
    assert max(interval_excess(case, order)[1] for case in CASES[name]) > MISSED_BY


# -- placement --------------------------------------------------------------------------


@pytest.mark.parametrize("item", PLACED, ids=placed_ids)
def test_placement_maps_true_trajectories_to_true_trajectories(item):
    """Fly the true plant from an own-frame state and from its placed image (the
    disturbance placed along); mapped back, the world run is the own run."""
    case, mode = item
    model = case.model
    rng = np.random.default_rng(9)
    for _ in range(3):
        start, x = random_state(case, rng), random_state(case, rng)
        frame = case.frame_at(mode, start, x)
        own_start = start + rng.normal(size=model.n_states) * case.deviation_scale
        u_of, theta_of = smooth_input(case, rng), smooth_theta(case, rng)
        steps = run_steps(case)
        own = rk4(model, own_start, u_of, theta_of, steps)
        assert np.all(np.isfinite(own)), "the run left the model's domain: shorten run_steps"
        world = rk4(
            model, frame.to_world(own_start), u_of, lambda t: frame.theta_to_world(theta_of(t)),
            steps,
        )
        back = np.array([frame.to_own(w) for w in world])
        assert np.max(np.abs(state_difference(model, back, own))) < TRAJECTORY_TOL
        # The placed disturbance is still one the funnels were certified for.
        for t in np.linspace(0.0, steps * STEP, 7):
            assert case.contains(frame.theta_to_world(theta_of(t)))
        # The check sees the disturbance: left unplaced, it leads elsewhere.
        moved = max(
            np.max(np.abs(frame.theta_to_world(theta_of(t)) - theta_of(t))) for t in (0.0, 0.5)
        )
        if moved > SENSITIVE:
            unplaced = rk4(model, frame.to_world(own_start), u_of, theta_of, steps)
            back = np.array([frame.to_own(w) for w in unplaced])
            assert np.max(np.abs(state_difference(model, back, own))) > SENSITIVE


@pytest.mark.parametrize("item", PLACED, ids=placed_ids)
def test_placement_at_a_state_zeroes_its_cyclic_deviation(item):
    """Composability's premise: placed at a state's pose, the state's deviation
    from the funnel's start is zero along the shifted coordinates, and the others
    are untouched."""
    case, mode = item
    model = case.model
    cyclic = np.asarray(model.shifted_coordinates(mode))
    assert not np.any(cyclic & ~np.asarray(model.cyclic)), (
        "a placement shifts a non-cyclic coordinate"
    )
    rng = np.random.default_rng(10)
    for _ in range(10):
        start, x = random_state(case, rng), random_state(case, rng)
        frame = case.frame_at(mode, start, x)
        own = frame.to_own(x)
        np.testing.assert_allclose(state_difference(model, own, start)[cyclic], 0.0, atol=1e-9)
        np.testing.assert_array_equal(own[~cyclic], x[~cyclic])
        y = random_state(case, rng)
        np.testing.assert_allclose(
            state_difference(model, frame.to_own(frame.to_world(y)), y), 0.0, atol=1e-9
        )


# -- the uncertainty set -------------------------------------------------------------


@pytest.mark.parametrize("case", ALL_CASES, ids=case_ids)
def test_membership_agrees_with_the_set(case):
    rng = np.random.default_rng(11)
    assert case.contains(case.model.nominal_theta())
    for theta in np.concatenate([case.members(rng, 50), case.extremes(rng, 50)]):
        assert case.contains(theta), theta
    for theta in case.outsiders(rng, 50):
        assert not case.contains(theta), theta


@pytest.mark.parametrize("case", ALL_CASES, ids=case_ids)
def test_vertices_lie_on_the_set_and_their_hull_covers_it(case):
    model = case.model
    V = model.theta_vertices()
    for vertex in V:
        assert case.contains(vertex, tol=case.vertex_excess + 1e-12), vertex
    rng = np.random.default_rng(12)
    for theta in np.concatenate([case.extremes(rng, 40), case.members(rng, 10)]):
        assert hull_gap(V, theta)[1] <= HULL_TOL, theta


@pytest.mark.parametrize("eps", [0.0, 0.05])
@pytest.mark.parametrize("case", ALL_CASES, ids=case_ids)
def test_uncertainty_parts_sum_to_the_vertex_hull(case, eps):
    """The interval stage's Minkowski parts and the sample stage's vertices are one set."""
    model = case.model
    V = model.theta_vertices(eps)
    total = minkowski_sum(model.uncertainty_parts(eps))
    for point in total:
        assert hull_gap(V, point)[1] <= HULL_TOL
    for vertex in V:
        assert hull_gap(total, vertex)[1] <= HULL_TOL
    for vertex in model.theta_vertices(0.0):  # enlarging only enlarges
        assert hull_gap(V, vertex)[1] <= HULL_TOL


@pytest.mark.parametrize("case", [c for c in ALL_CASES if c.worst_case], ids=case_ids)
def test_monte_carlo_worst_case_is_a_member_that_maximises(case):
    """Against brute force over many extreme points and members."""
    model = case.model
    rng = np.random.default_rng(13)
    candidates = np.concatenate([case.extremes(rng, 400), case.members(rng, 100)])
    for _ in range(20):
        x, u = random_state(case, rng), random_input(case, rng)
        grad = rng.normal(size=model.n_states)
        worst = np.asarray(case.worst_case(x, grad), float)
        assert case.contains(worst)
        value = grad @ f(model, x, u, worst)
        brute = max(grad @ f(model, x, u, theta) for theta in candidates)
        assert value >= brute - 1e-12
    for theta in case.random_extremes(rng, 50):
        assert case.contains(theta)


@pytest.mark.parametrize("case", [c for c in ALL_CASES if c.sprocedure], ids=case_ids)
def test_sprocedure_description_is_the_set(case):
    """``theta = centre + radius * s`` with ``W_j(s) >= 0`` on the active components."""
    active, centre, radius, constraints = case.sprocedure(0.0)
    active = np.asarray(active, int)
    inactive = np.setdiff1d(np.arange(len(centre)), active)

    def described(theta):
        if np.any(np.abs(theta[inactive] - centre[inactive]) > 1e-12):
            return False
        s = (theta[active] - centre[active]) / radius[active]
        return all(W(s) >= -1e-9 for W in constraints)

    rng = np.random.default_rng(14)
    for theta in np.concatenate([case.members(rng, 30), case.extremes(rng, 30)]):
        assert described(theta), theta
    for theta in case.outsiders(rng, 30):
        assert not described(theta), theta


# -- mirror symmetry ----------------------------------------------------------------


@pytest.mark.parametrize("case", MIRRORED, ids=case_ids)
def test_mirror_is_an_involution_fixing_the_nominal_theta(case):
    model, mirror = case.model, case.model.mirror()
    rng = np.random.default_rng(15)
    for _ in range(5):
        x = random_state(case, rng)
        assert np.max(np.abs(state_difference(model, mirror.state(mirror.state(x)), x))) < 1e-12
    for scale in (mirror.state_scale, mirror.input_scale, mirror.theta_scale):
        np.testing.assert_array_equal(np.abs(scale), 1.0)
    np.testing.assert_array_equal(mirror.theta_scale * model.nominal_theta(), model.nominal_theta())


@pytest.mark.parametrize("case", MIRRORED, ids=case_ids)
def test_mirrored_true_trajectory_is_a_true_trajectory(case):
    model, mirror = case.model, case.model.mirror()
    rng = np.random.default_rng(16)
    for _ in range(3):
        x0 = random_state(case, rng)
        u_of, theta_of = smooth_input(case, rng), smooth_theta(case, rng)
        steps = run_steps(case)
        run = rk4(model, x0, u_of, theta_of, steps)
        image = rk4(
            model,
            mirror.state(x0),
            lambda t: mirror.input_scale * u_of(t),
            lambda t: mirror.theta_scale * theta_of(t),
            steps,
        )
        mirrored = np.array([mirror.state(x) for x in run])
        assert np.max(np.abs(state_difference(model, image, mirrored))) < TRAJECTORY_TOL
        # The image is not the run itself (the check can see a wrong mirror).
        assert np.max(np.abs(state_difference(model, image, run))) > SENSITIVE


@pytest.mark.parametrize("case", MIRRORED, ids=case_ids)
def test_mirror_maps_the_uncertainty_set_onto_itself(case):
    model, mirror = case.model, case.model.mirror()
    rng = np.random.default_rng(17)
    for theta in np.concatenate([case.members(rng, 30), case.extremes(rng, 30)]):
        assert case.contains(mirror.theta_scale * theta)
    for theta in case.outsiders(rng, 30):
        assert not case.contains(mirror.theta_scale * theta)
    for eps in (0.0, 0.05):
        for vertices in [model.theta_vertices(eps), *model.uncertainty_parts(eps)]:
            image = mirror.theta_scale * vertices
            gaps = np.abs(image[:, None, :] - vertices[None, :, :]).max(axis=2).min(axis=1)
            assert np.all(gaps <= VERTEX_MATCH_TOL)
