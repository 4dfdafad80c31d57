"""Interval certificates (free shape), their re-check, mirroring and input limits.

The funnels here are short (3 m, a few knots) so that they build in seconds.
Independent checks: the true nonlinear dynamics flown at 1 ms through the
whole funnel (between samples too), a perturbed shape that the re-check must
reject, and a mirrored funnel against the one solved directly.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from funnelkit.config.build import make_model, parse_config
from funnelkit.offline.interval import EndPoint, check_interval, interval_structure
from funnelkit.offline.mirror import mirror_funnel
from funnelkit.offline.riccati import solve_riccati
from funnelkit.offline.sweep import fit_funnel_intervals
from funnelkit.offline.trajectory import optimize_trajectory
from funnelkit.offline.verify import verify_funnel

CONFIG = """
model: plane2d
uncertainty: {wind_set: disc, disc_polygon_vertices: 6}
trajectories:
  samples: 5
  duration_bounds: [0.1, 2.0]
  library:
    - {name: left10,  end: [-0.26147, 2.98858, 1.396263, 0.0]}
    - {name: right10, end: [0.26147,  2.98858, 1.745329, 0.0]}
controller: {S_T: [10.0, 0.1, 10.0, 1.0]}
funnel:
  x0_des: [0.05, 0.05, 0.03, 0.2]
  tail_samples: 0
  max_step_change: 0.15
  certificate: interval
  shape: free
"""
#: Relative agreement of a mirrored funnel with the one solved directly
#: (both are solver optima to Clarabel's 1e-8 tolerances).
MIRROR_RTOL = 1e-4


@pytest.fixture(scope="module")
def setup():
    config = parse_config(CONFIG)
    model = make_model(config)
    funnels = {}
    for spec in config.trajectories.library:
        trajectory = optimize_trajectory(model, spec, config.trajectories)
        controller = solve_riccati(model, trajectory, config.controller)
        funnels[spec.name] = fit_funnel_intervals(
            model, trajectory, controller, config.funnel, name=spec.name
        )
    return config, model, funnels


def _interval(funnel, i):
    a = EndPoint(funnel.x0[i], funnel.u0[i], funnel.K[i])
    b = EndPoint(funnel.x0[i + 1], funnel.u0[i + 1], funnel.K[i + 1])
    M = funnel.S / funnel.rho[:, None, None]
    return a, b, M[i], M[i + 1], funnel.t[i + 1] - funnel.t[i]


def test_free_funnel_is_verified_and_within_input_limits(setup):
    config, model, funnels = setup
    funnel = funnels["left10"]
    assert funnel.verified
    assert np.all(funnel.diagnostics["slack"] >= 0)
    assert np.allclose(funnel.rho, 1.0)
    # the inlet is X0_des itself
    assert np.allclose(funnel.S[0], config.funnel.x0_des)
    demand = funnel.max_input_demand()
    assert np.all(demand <= model.input_max)


def test_true_dynamics_stay_inside_between_samples(setup):
    _, model, funnels = setup
    check = verify_funnel(funnels["left10"], model, samples=150, seed=3, dt=1e-3)
    assert check.escapes == 0, check


def test_recheck_rejects_a_shape_that_is_too_small(setup):
    config, model, funnels = setup
    funnel = funnels["left10"]
    certificate = funnel.diagnostics["certificates"]
    delta = config.funnel.max_step_change
    st = interval_structure(4, 1.0 / (1.0 + delta) ** 2, (1.0 + delta) ** 2)
    i = len(funnel.t) // 2
    a, b, M_a, M_b, h = _interval(funnel, i)
    T, solution = certificate[i]
    kwargs = dict(order=config.funnel.taylor_order, remainder=True, structure=st, T=T)
    assert check_interval(model, a, b, M_a, M_b, h, solution, **kwargs).verified
    # The same certificate cannot prove a funnel 2% narrower at t_b.
    assert not check_interval(model, a, b, M_a, 1.02 * M_b, h, solution, **kwargs).verified
    # Nor a faster centre: the chord velocity is part of the condition.
    moved = dataclasses.replace(b, x0=b.x0 + np.array([0.0, 0.05, 0.0, 0.0]))
    assert not check_interval(model, a, moved, M_a, M_b, h, solution, **kwargs).verified


def test_mirror_matches_the_funnel_solved_directly(setup):
    config, model, funnels = setup
    image = mirror_funnel(model, funnels["left10"], "right10", config.funnel)
    direct = funnels["right10"]
    assert image.verified
    assert len(image.t) == len(direct.t)
    np.testing.assert_allclose(image.x0, direct.x0, atol=1e-4)  # two IPOPT solves
    scale = np.abs(direct.S).max(axis=(1, 2))[:, None, None]
    np.testing.assert_allclose(image.S / scale, direct.S / scale, atol=MIRROR_RTOL)


def test_mirror_of_a_tampered_funnel_fails_its_check(setup):
    config, model, funnels = setup
    original = funnels["left10"]
    S = original.S.copy()
    S[-1] = 1.05 * S[-1]  # a narrower outlet than the certificate proves
    tampered = dataclasses.replace(original, S=S, diagnostics=dict(original.diagnostics))
    assert not mirror_funnel(model, tampered, "right10", config.funnel).verified


def test_riccati_shape_keeps_the_riccati_shape_and_certifies(setup):
    """``shape: riccati`` scales the Riccati S at every sample (only the level is free)."""
    from funnelkit.offline.sweep import _Nominal

    config, model, _ = setup
    funnel_config = dataclasses.replace(config.funnel, shape="riccati", mirror=False)
    spec = config.trajectories.library[0]
    trajectory = optimize_trajectory(model, spec, config.trajectories)
    controller = solve_riccati(model, trajectory, config.controller)
    funnel = fit_funnel_intervals(model, trajectory, controller, funnel_config, name="ric")
    assert funnel.verified
    nominal = _Nominal(model, trajectory, controller)
    for t, S in zip(funnel.t, funnel.S):
        S_ric = nominal.riccati_shape(t)
        scale = np.trace(S) / np.trace(S_ric)
        np.testing.assert_allclose(S, scale * S_ric, atol=1e-6 * np.abs(S).max())
