"""The quadratic certificate route (``funnel.certificate: quadratic``), by
independent checks: interval jets against finite differences, the remainder
bound against sampled errors of the true dynamics, a linear system whose
invariant intervals are known in closed form, a funnel flown through the true
dynamics, and the re-check refusing tampered funnels."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from funnelkit.config.build import make_model, parse_config
from funnelkit.library.types import Trajectory
from funnelkit.models.quad2d import Quad2D
from funnelkit.models.quad3d import Quad3D
from funnelkit.models.uncertainty import UncertaintySet
from funnelkit.offline.interval import EndPoint
from funnelkit.offline.jets import INTERVAL_OPS, box_jets
from funnelkit.offline.quadratic import (
    build_quadratic_interval,
    check_quadratic_interval,
    solve_quadratic_interval,
)
from funnelkit.offline.quadratic_sweep import (
    fit_funnel_quadratic,
    recheck_funnel_quadratic,
    shell_radii,
)
from funnelkit.offline.remainder import interval_linear_model
from funnelkit.offline.riccati import solve_riccati
from funnelkit.offline.sweep import T_inv_sandwich, input_half_width
from funnelkit.offline.verify import verify_funnel

#: Rounding of the sampled "truth" itself (sums of O(10) numbers of O(10)).
SAMPLE_ROUNDING = 1e-12
#: Finite-difference step and the agreement asked of its Hessian (central differences).
FD_STEP = 1e-4
FD_TOL = 1e-5


class ScalarLinear:
    """``x' = -a x + d_1``, ``|d| <= r`` (a disc; only ``d_1`` acts): the interval
    ``|x| <= rho`` is invariant iff ``rho >= r / a``."""

    name = "scalar"
    n_states, n_inputs = 1, 1

    def __init__(self, a: float, r: float):
        self.a = a
        self.uncertainty = UncertaintySet(names=(), lower=(), nominal_values=(), upper=(),
                                          disturbance="disc", radius=r)

    def nominal_theta(self):
        return self.uncertainty.nominal

    def dynamics(self, x, u, theta, ops=np):
        return [x[0] * -self.a + theta[0] + u[0] * 0.0]


def test_jets_contain_the_hessian_of_the_dynamics():
    model = Quad3D()
    rng = np.random.default_rng(1)
    centre = np.concatenate([rng.normal(scale=0.3, size=12), model.input_reference(),
                             np.zeros(3)])
    half = np.concatenate([np.full(12, 0.05), np.full(4, 0.2), np.full(3, 0.4)])
    rows = model.dynamics(*_split(box_jets(centre - half, centre + half)), ops=INTERVAL_OPS)

    def f(y):
        return np.array(model.dynamics(*_split(list(y))), float)

    for _ in range(5):
        y = centre + half * rng.uniform(-0.9, 0.9, size=centre.size)
        N = y.size
        H = np.zeros((12, N, N))
        E = np.eye(N) * FD_STEP
        for i in range(N):
            for j in range(N):
                H[:, i, j] = (f(y + E[i] + E[j]) - f(y + E[i] - E[j]) - f(y - E[i] + E[j])
                              + f(y - E[i] - E[j])) / (4 * FD_STEP**2)
        for k, row in enumerate(rows):
            if not hasattr(row, "Hlo"):
                continue
            assert np.all(H[k] >= row.Hlo - FD_TOL) and np.all(H[k] <= row.Hhi + FD_TOL)


def _split(y):
    return y[:12], y[12:16], y[16:19]


@pytest.mark.parametrize("model", [Quad2D(), Quad3D()], ids=["quad2d", "quad3d"])
def test_remainder_bound_holds_on_sampled_true_dynamics(model):
    rng = np.random.default_rng(2)
    n, m = model.n_states, model.n_inputs
    x0_a = rng.normal(scale=0.2, size=n)
    x0_b = x0_a + rng.normal(scale=0.02, size=n)
    u0 = model.input_reference()
    a = EndPoint(x0_a, u0 + 0.05, rng.normal(scale=0.5, size=(m, n)))
    b = EndPoint(x0_b, u0 + 0.07, a.K + rng.normal(scale=0.05, size=(m, n)))
    h = 0.05
    R = np.diag(np.full(n, 0.05)) ** 2
    linear = interval_linear_model(model, a, b, h, R)
    L = np.linalg.cholesky(R)
    worst = np.zeros(n)
    for _ in range(3000):
        z = rng.normal(size=n)
        z *= rng.uniform() ** (1 / n) / np.linalg.norm(z)
        xbar, tau = L @ z, rng.uniform()
        x = (1 - tau) * x0_a + tau * x0_b + xbar
        u = (1 - tau) * (a.u0 - a.K @ xbar) + tau * (b.u0 - b.K @ xbar)
        truth = np.array(model.dynamics(x, u, model.nominal_theta())) - (x0_b - x0_a) / h
        lin = (1 - tau) * (linear.c_a + linear.A_a @ xbar) + tau * (linear.c_b + linear.A_b @ xbar)
        worst = np.maximum(worst, np.abs(truth - lin))
    assert np.all(worst <= linear.w_bound + SAMPLE_ROUNDING)
    # The bound is informative (not merely sound): within 5x of what the samples reach.
    informative = linear.w_bound > 1e-9
    assert np.all(linear.w_bound[informative] <= 5.0 * worst[informative] + 1e-9)
    # And the linear part is the model's own linearisation.
    A, B, _ = model.linearize(x0_a, a.u0)
    np.testing.assert_allclose(linear.A_a, A - B @ a.K, atol=1e-9)


def _scalar_certificate(model, rho):
    """The largest ``mu`` with ``M_b = mu M_a`` certified from ``|x| <= rho``."""
    r_in, r_out = shell_radii(0.15)
    end = EndPoint(np.zeros(1), np.zeros(1), np.zeros((1, 1)))
    M_a = np.array([[1.0 / rho**2]])
    program = build_quadratic_interval(
        model, end, end, M_a, 0.05, r_in=r_in, r_out=r_out, margin=0.0, target=M_a,
        limit_rows=np.zeros((1, 1)), limit_room=np.array([10.0]), shape="riccati")
    solution = solve_quadratic_interval(program, "riccati")
    return program, solution, (r_in, r_out, end, M_a)


def test_scalar_linear_system_matches_the_closed_form():
    """``|x| <= rho`` held (``M_b = M_a``) needs the flow inward on the whole shell
    ``x^2 >= r_in rho^2``: ``rho sqrt(r_in) >= r / a``."""
    a, r = 2.0, 0.5
    model = ScalarLinear(a, r)
    r_in, _ = shell_radii(0.15)
    critical = r / a / np.sqrt(r_in)
    for factor, holds in ((1.05, True), (0.95, False)):
        program, solution, (r_in, r_out, end, M_a) = _scalar_certificate(model, factor * critical)
        assert solution.found
        mu = solution.Y[0, 0]
        # The next shape may stay (mu >= 1) exactly when the closed form says so.
        assert (mu >= 1.0) == holds
        check = check_quadratic_interval(model, end, end, M_a, T_inv_sandwich(program.T,
                                         solution.Y), 0.05, solution.multipliers,
                                         r_in=r_in, r_out=r_out)
        assert check.verified
        if not holds:
            # The same multipliers do not prove the constant funnel.
            constant = check_quadratic_interval(model, end, end, M_a, M_a, 0.05,
                                                solution.multipliers, r_in=r_in, r_out=r_out)
            assert not constant.verified


@pytest.fixture(scope="module")
def quad2d_funnel():
    """A short level-flight funnel of the planar quadrotor (the trim at 3 m/s)."""
    text = open("configs/quad2d.yaml").read()
    config = parse_config(text)
    model = make_model(config)
    t = np.linspace(0.0, 0.4, 5)
    x = np.zeros((5, 6))
    x[:, 0], x[:, 3] = 3.0 * t, 3.0
    trajectory = Trajectory("level", t, x, np.tile(model.input_reference(), (5, 1)))
    controller = solve_riccati(model, trajectory, config.controller)
    funnel_config = dataclasses.replace(config.funnel, certificate="quadratic")
    funnel = fit_funnel_quadratic(model, trajectory, controller, funnel_config)
    return model, funnel, funnel_config, controller


def test_quad2d_funnel_is_verified_within_the_input_limits(quad2d_funnel):
    model, funnel, config, _ = quad2d_funnel
    assert funnel.verified
    assert funnel.diagnostics["certificate"] == "quadratic"
    lo, hi = funnel.input_range()
    assert np.all(lo >= model.input_min - 1e-9) and np.all(hi <= model.input_max + 1e-9)
    assert recheck_funnel_quadratic(model, funnel, funnel.diagnostics["certificates"],
                                    config.max_step_change)


def test_quad2d_funnel_holds_the_true_dynamics(quad2d_funnel):
    model, funnel, _, _ = quad2d_funnel
    check = verify_funnel(funnel, model, samples=24, seed=3, dt=2e-3)
    assert check.escapes == 0
    assert check.saturated_steps == 0


def test_recheck_refuses_tampered_funnels(quad2d_funnel):
    model, funnel, config, _ = quad2d_funnel
    certificates = funnel.diagnostics["certificates"]
    k = len(funnel.t) // 2
    rho = funnel.rho.copy()
    rho[k:] *= 1.3  # the second half 14% wider
    wider = dataclasses.replace(funnel, rho=rho)
    assert not recheck_funnel_quadratic(model, wider, certificates, config.max_step_change)
    S = funnel.S.copy()
    S[k] = S[k] / 1.1  # one sample 5% wider
    assert not recheck_funnel_quadratic(model, dataclasses.replace(funnel, S=S), certificates,
                                        config.max_step_change)
    x0 = funnel.x0.copy()
    x0[k:, 0] += 0.05  # the centre jumps ahead
    assert not recheck_funnel_quadratic(model, dataclasses.replace(funnel, x0=x0),
                                        certificates, config.max_step_change)
    stronger = Quad2D(disturbance_radius=3.0 * model.disturbance_radius,
                      input_min=model.input_min, input_max=model.input_max)
    assert not recheck_funnel_quadratic(stronger, funnel, certificates, config.max_step_change)


def test_input_rows_bound_the_next_shape(quad2d_funnel):
    model, funnel, config, _ = quad2d_funnel
    a = EndPoint(funnel.x0[1], funnel.u0[1], funnel.K[1])
    b = EndPoint(funnel.x0[2], funnel.u0[2], funnel.K[2])
    M_a = funnel.S[1] / funnel.rho[1]
    h = float(funnel.t[2] - funnel.t[1])
    r_in, r_out = shell_radii(config.max_step_change)
    def next_shape(room):
        program = build_quadratic_interval(
            model, a, b, M_a, h, r_in=r_in, r_out=r_out, margin=0.0, target=np.eye(6),
            limit_rows=b.K, limit_room=room)
        solution = solve_quadratic_interval(program, "free")
        assert solution.found
        return T_inv_sandwich(program.T, solution.Y)

    free = input_half_width(b.K, next_shape(np.full(2, 10.0)))
    room = np.array([0.99 * free[0], 10.0])  # a limit that binds on the first input
    used = input_half_width(b.K, next_shape(room))
    assert used[0] <= room[0] * (1 + 1e-6)


def test_build_writes_a_library_certified_by_the_quadratic_route(tmp_path):
    """``funnel.certificate: quadratic`` through the build, the file and the reader."""
    import yaml

    from funnelkit.library.io import read_library, write_library
    from funnelkit.offline.build import build_library

    data = yaml.safe_load(open("configs/quad2d.yaml").read())
    data["trajectories"]["samples"] = 7
    data["trajectories"]["library"] = data["trajectories"]["library"][:1]
    data["funnel"]["certificate"] = "quadratic"
    config = parse_config(yaml.safe_dump(data))
    library, _ = build_library(config)
    path = tmp_path / "quad2d_quadratic.h5"
    write_library(library, path)
    (funnel,) = read_library(path).funnels
    assert funnel.verified and funnel.diagnostics["certificate"] == "quadratic"
    assert 0.0 < funnel.max_residual <= funnel.min_gram_eig


def test_mirrored_funnel_rechecks_with_the_same_multipliers(quad2d_funnel):
    """The planar quadrotor's mirror x -> -x (pitch and its rate flip, the rotors
    swap): the image of a certified funnel is proved by the original's scalar
    multipliers, re-derived from the image's own data."""
    model, funnel, config, _ = quad2d_funnel
    D = np.array([-1.0, 1.0, -1.0, -1.0, 1.0, -1.0])
    swap = np.array([[0.0, 1.0], [1.0, 0.0]])
    image = dataclasses.replace(
        funnel, x0=funnel.x0 * D, u0=funnel.u0 @ swap.T, K=swap @ funnel.K * D,
        S=funnel.S * D[:, None] * D[None, :], Sdot=funnel.Sdot * D[:, None] * D[None, :])
    assert recheck_funnel_quadratic(model, image, funnel.diagnostics["certificates"],
                                    config.max_step_change)


def test_scalar_uncertain_parameters_are_refused():
    """The plane's speed is a scalar parameter, not a disturbance ball: the route
    says so instead of certifying something else."""
    from funnelkit.models.plane2d import Plane2D, UncertaintyBounds
    from funnelkit.offline.remainder import RemainderError

    model = Plane2D(UncertaintyBounds(10.0, 9.5, 10.5, -0.3, 0.3, "disc"))
    end = EndPoint(np.zeros(4), np.zeros(1), np.zeros((1, 4)))
    with pytest.raises(RemainderError, match="scalar parameters"):
        interval_linear_model(model, end, end, 0.1, np.eye(4) * 1e-4)
