"""SOS funnels against the independent reference funnels, and certificates
re-checked from the returned Gram matrices."""

import dataclasses
import json
import math
from pathlib import Path

import numpy as np
import pytest

from funnelkit.config.build import parse_config
from funnelkit.core.polynomial import MonomialBasis
from funnelkit.library.types import Controller, Trajectory
from funnelkit.models import Plane2D, UncertaintyBounds
from funnelkit.offline.closed_loop import scaled_vdot
from funnelkit.offline.funnel import fit_funnel
from funnelkit.offline.inlet import closed_form_rho0, solve_inlet
from funnelkit.offline.sos import build_step, check_step, solve_step, step_structure

REFERENCE = Path(__file__).resolve().parents[2] / "shared" / "reference"
if not REFERENCE.is_dir():
    REFERENCE = Path("/work/shared/reference")
#: The two reference implementations agree to 2e-9; our Gram margin (1e-7)
#: makes rho slightly larger.
REFERENCE_RTOL = 1e-5
X_INTERVAL = UncertaintyBounds(10.0, 9.5, 10.5, -0.3, 0.3, "x-interval")


def base_config(**changes):
    text = "trajectories: {library: [{name: a, end: [0, 10, 1.5707963, 0]}]}\n"
    return dataclasses.replace(parse_config(text).funnel, **changes)


def reference_case(name, samples=None):
    data = np.load(REFERENCE / f"{name}.npz")
    n = samples or len(data["t"])
    traj = Trajectory(name, data["t"][:n], data["x0"][:n], data["u0"][:n])
    ctrl = Controller(data["t"][:n], data["S"][:n], data["Sdot"][:n], data["K"][:n])
    return data, traj, ctrl


def expected(case, variant):
    with open(REFERENCE / "expected_rho.json") as handle:
        return np.array(json.load(handle)[case][variant]["rho_cvxpy"])


@pytest.mark.parametrize("case", ["trim_case", "trim_tuned_case"])
def test_taylor_only_funnel_matches_the_reference(case):
    data, traj, ctrl = reference_case(case)
    config = base_config(rho0=float(data["rho0"]), remainder=False, derivatives="riccati")
    funnel = fit_funnel(Plane2D(X_INTERVAL), traj, ctrl, config)
    ref = expected(case, "taylor_only")
    assert funnel.verified
    np.testing.assert_allclose(funnel.rho, ref, rtol=REFERENCE_RTOL)


def test_remainder_bound_is_at_most_the_reference_upper_bound():
    data, traj, ctrl = reference_case("trim_tuned_case")
    config = base_config(rho0=float(data["rho0"]), remainder=True, derivatives="riccati")
    funnel = fit_funnel(Plane2D(X_INTERVAL), traj, ctrl, config)
    ref = expected("trim_tuned_case", "with_remainder")
    assert funnel.verified
    assert np.all(funnel.rho <= ref * (1 + REFERENCE_RTOL))
    # ... and it costs something over the Taylor-only funnel.
    assert funnel.rho[-1] > expected("trim_tuned_case", "taylor_only")[-1]


def one_step(index=3, margin=1e-7):
    data, traj, ctrl = reference_case("trim_tuned_case")
    model = Plane2D(X_INTERVAL)
    vdot = scaled_vdot(model, traj.x[index], ctrl.K[index], ctrl.S[index], ctrl.Sdot[index], 0.3, 3,
                       traj.u[index])
    polys = [vdot.at(theta) for theta in model.theta_vertices(0.0)]
    program = build_step(step_structure(4, 2, 2), polys, traj.t[1] - traj.t[0], margin)
    return program, polys, solve_step(program)


def test_certificate_identity_holds_pointwise():
    program, polys, solution = one_step()
    assert check_step(program, solution).verified
    basis = MonomialBasis(4, 2)
    rng = np.random.default_rng(1)
    z = rng.normal(size=(50, 4))
    monomials = np.stack([np.prod(z ** np.array(e), axis=1) for e in basis.exponents], axis=1)
    for poly, G, l in zip(polys, solution.grams, solution.multipliers):
        L = basis.polynomial(l)
        lhs = solution.s - poly(z) - L(z) * (np.sum(z**2, axis=1) - 1.0)
        rhs = np.einsum("ni,ij,nj->n", monomials, G, monomials)
        np.testing.assert_allclose(lhs, rhs, atol=1e-6)
        # On the unit sphere (the level set) the certified inequality itself:
        u = z / np.linalg.norm(z, axis=1, keepdims=True)
        assert np.all(poly(u) <= solution.s + 1e-9)


def test_a_corrupted_certificate_is_rejected():
    program, _, solution = one_step()
    check = check_step(program, solution)
    tight = int(np.argmin([np.linalg.eigvalsh(G)[0] for G in solution.grams]))
    grams = solution.grams.copy()
    # Break coefficient matching at the vertex whose Gram matrix is tightest,
    # by far more than its smallest eigenvalue can absorb.
    grams[tight, 0, 0] -= 1e3 * max(check.min_gram_eig, 1e-9)
    bad = dataclasses.replace(solution, grams=grams)
    assert not check_step(program, bad).verified
    s_low = dataclasses.replace(solution, s=solution.s - 1e-2)
    assert not check_step(program, s_low).verified


def test_remainder_bound_covers_the_true_dynamics():
    data, traj, ctrl = reference_case("trim_tuned_case")
    model = Plane2D(UncertaintyBounds(10.0, 9.5, 10.5, -0.3, 0.3, "disc"))
    rng = np.random.default_rng(2)
    for i in (0, 20, 39):
        rho = 3.0
        eps = model.remainder_bound(ctrl.S[i], rho, 3)
        vdot = scaled_vdot(model, traj.x[i], ctrl.K[i], ctrl.S[i], ctrl.Sdot[i], rho, 3, traj.u[i])
        z = rng.normal(size=(400, 4))
        z /= np.linalg.norm(z, axis=1, keepdims=True)
        xbar = z @ vdot.T.T
        psi0 = traj.x[i, 2]
        for v in (9.5, 10.5):
            true_vel = v * np.stack([-np.cos(psi0 + xbar[:, 2]), np.sin(psi0 + xbar[:, 2])], 1)
            p = xbar[:, 2]
            taylor = sum(
                p**k
                / math.factorial(k)
                * np.array([[-np.cos(psi0 + k * np.pi / 2)], [np.sin(psi0 + k * np.pi / 2)]])
                for k in range(4)
            )
            error = np.linalg.norm(true_vel - v * taylor.T, axis=1)
            assert np.all(error <= eps * (1 + 1e-12))


def test_sprocedure_agrees_with_vertices_on_a_small_case():
    data, traj, ctrl = reference_case("trim_tuned_case", samples=6)
    model = Plane2D(UncertaintyBounds(10.0, 10.0, 10.0, -0.3, 0.3, "x-interval"))
    rhos = {}
    for method in ("vertices", "s-procedure"):
        config = base_config(
            rho0=0.3, remainder=False, derivatives="riccati", uncertainty_method=method
        )
        funnel = fit_funnel(model, traj, ctrl, config)
        assert funnel.verified
        rhos[method] = funnel.rho
    # The S-procedure is never better than the exact vertex route, and here
    # (affine uncertainty, degree-2 multipliers) it is no worse either.
    assert np.all(rhos["s-procedure"] >= rhos["vertices"] * (1 - 1e-6))
    np.testing.assert_allclose(rhos["s-procedure"], rhos["vertices"], rtol=1e-4)


def test_program_10_matches_the_closed_form():
    rng = np.random.default_rng(3)
    for _ in range(5):
        M = rng.normal(size=(4, 4))
        S0 = M @ M.T + 0.1 * np.eye(4)
        P = np.diag(1.0 / rng.uniform(0.05, 1.0, 4) ** 2)
        result = solve_inlet(S0, P)
        assert result.min_gram_eig >= 0.0
        assert result.rho0 == pytest.approx(closed_form_rho0(S0, P), rel=1e-6)
        # X0_des boundary points are inside the inlet.
        u = rng.normal(size=(200, 4))
        u /= np.linalg.norm(u, axis=1, keepdims=True)
        x = u / np.sqrt(np.diag(P))
        assert np.all(np.einsum("ni,ij,nj->n", x, S0, x) <= result.rho0 * (1 + 1e-9))
