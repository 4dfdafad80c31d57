"""A small quad3d library through the build's own stages, checked by independent means.

One short straight flight (1 m at 2 m/s) of Drake's 12-state quadrotor with the
quadratic certificate (configs/quad3d.yaml's settings, fewer samples): the
stored funnel is written to HDF5 and read back, then

- its certificates are re-proved from the stored data alone (with the solve's
  scalar multipliers) by ``recheck_funnel_quadratic``;
- the input ``u0 - K xbar`` is evaluated on sampled points of the funnel's
  boundary between samples, which must lie in the rotor limits;
- a Monte Carlo of the true dynamics (worst-case and extreme disturbances,
  inputs clipped) stays inside the funnel.
"""

from __future__ import annotations

import h5py
import numpy as np
import pytest

from funnelkit.config.build import make_model, parse_config
from funnelkit.library.io import read_funnel, write_funnel
from funnelkit.offline.build import funnel_time_grid
from funnelkit.offline.composability import RULES, composability_matrix
from funnelkit.offline.quadratic_sweep import fit_funnel_quadratic, recheck_funnel_quadratic
from funnelkit.offline.riccati import solve_riccati
from funnelkit.offline.trajectory import optimize_trajectory
from funnelkit.offline.verify import verify_funnel

#: Boundary points per funnel sample, and times per interval, for the input check.
BOUNDARY_POINTS = 400
INTERVAL_TIMES = 5
#: Slack on the rotor limits in the sampled input check.
INPUT_TOL = 1e-9
MONTE_CARLO_SAMPLES = 30

CONFIG = """
model: quad3d
uncertainty: {disturbance_radius: 0.1}
trajectories:
  start: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 2.0, 0.0, 0.0, 0.0, 0.0, 0.0]
  samples: 6
  input_min: [0.0, 0.0, 0.0, 0.0]
  input_max: [3.8, 3.8, 3.8, 3.8]
  input_margin: 0.2
  duration_bounds: [0.5, 1.0]
  library:
    - {name: straight, end: [1.0, 0, 0, 0, 0, 0, 2.0, 0, 0, 0, 0, 0]}
controller:
  Q: [10.0, 10.0, 10.0, 3.0, 3.0, 3.0, 3.0, 3.0, 3.0, 0.3, 0.3, 0.3]
  R: [[1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0], [0.0, 0.0, 0.0, 1.0]]
  gamma: 5.0
  S_T: steady
funnel:
  inlet: invariant
  inlet_scale: 1.5
  inlet_floor: [0.003, 0.003, 0.003, 0.003, 0.003, 0.04, 0.003, 0.003, 0.003, 0.003, 0.003, 0.06]
  certificate: quadratic
  shape: free
  shape_weights: [10.0, 10.0, 10.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 0.1, 0.1, 0.1]
  max_step_change: 0.15
  input_limits: true
  mirror: false
  tail_samples: 0
composability: {placement: shift-xy, inlet_set: projection}
"""


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    """``(config, model, stored funnel, multipliers, composability)``."""
    config = parse_config(CONFIG)
    model = make_model(config)
    spec = config.trajectories.library[0]
    trajectory = funnel_time_grid(
        model, optimize_trajectory(model, spec, config.trajectories), config.funnel)
    controller = solve_riccati(model, trajectory, config.controller)
    funnel = fit_funnel_quadratic(model, trajectory, controller, config.funnel, name=spec.name)
    multipliers = funnel.diagnostics.pop("certificates")
    C, _ = composability_matrix([funnel], config.placement, model,
                                      rule=RULES[config.inlet_set])
    # Written and read back: what is checked below is the stored funnel.
    path = tmp_path_factory.mktemp("quad3d") / "straight.h5"
    with h5py.File(path, "w") as h5:
        write_funnel(h5.create_group("funnel"), funnel)
    with h5py.File(path, "r") as h5:
        stored = read_funnel(h5["funnel"], spec.name)
    return config, model, stored, multipliers, C


def test_funnel_is_verified(built):
    _, _, funnel, _, _ = built
    assert funnel.verified


def test_projection_rule_with_three_position_axes_matches_closed_form(built):
    """Condition (4) for the straight funnel after itself, shifted in x, y and z:
    both ends sit at the trim, so the projections are concentric and containment
    is ``lambda_max(A_out^-1/2 A_in A_out^-1/2) <= 1`` (an independent formula)."""
    config, model, funnel, _, C = built
    keep = ~model.shifted_coordinates(config.placement)
    assert np.flatnonzero(~keep).tolist() == [0, 1, 2]
    A_out = np.linalg.inv(np.linalg.inv(funnel.S[-1])[np.ix_(keep, keep)]) / funnel.rho[-1]
    A_in = np.linalg.inv(np.linalg.inv(funnel.S[0])[np.ix_(keep, keep)]) / funnel.rho[0]
    assert np.max(np.abs(funnel.x0[-1][keep] - funnel.x0[0][keep])) < 1e-9
    w, V = np.linalg.eigh(A_out)
    root_inv = (V / np.sqrt(w)) @ V.T
    largest = float(np.linalg.eigvalsh(root_inv @ A_in @ root_inv)[-1])
    assert bool(C[0, 0]) == (largest <= 1.0 + 1e-9)


def test_stored_certificate_rechecks(built):
    config, model, funnel, multipliers, _ = built
    assert recheck_funnel_quadratic(model, funnel, multipliers, config.funnel.max_step_change)


def test_recheck_refuses_a_wider_funnel(built):
    import dataclasses

    config, model, funnel, multipliers, _ = built
    S = funnel.S.copy()
    S[len(S) // 2:] /= 1.3 ** 2  # the second half 30% wider
    wider = dataclasses.replace(funnel, S=S)
    assert not recheck_funnel_quadratic(model, wider, multipliers, config.funnel.max_step_change)


def test_inputs_within_limits_on_the_boundary(built):
    _, model, funnel, _, _ = built
    rng = np.random.default_rng(3)
    worst_lo, worst_hi = np.inf, -np.inf
    for i in range(len(funnel.t) - 1):
        for s in np.linspace(0.0, 1.0, INTERVAL_TIMES):
            # Everything stored is linear between samples (M = S / rho too).
            M = ((1 - s) * funnel.S[i] / funnel.rho[i] + s * funnel.S[i + 1] / funnel.rho[i + 1])
            K = (1 - s) * funnel.K[i] + s * funnel.K[i + 1]
            u0 = (1 - s) * funnel.u0[i] + s * funnel.u0[i + 1]
            w, V = np.linalg.eigh(M)
            z = rng.standard_normal((BOUNDARY_POINTS, model.n_states))
            z /= np.linalg.norm(z, axis=1, keepdims=True)
            xbar = z @ ((V / np.sqrt(w)) @ V.T)
            u = u0 - xbar @ K.T
            worst_lo, worst_hi = min(worst_lo, u.min()), max(worst_hi, u.max())
    assert worst_lo >= model.input_min.min() - INPUT_TOL
    assert worst_hi <= model.input_max.max() + INPUT_TOL


def test_monte_carlo_true_dynamics_stays_inside(built):
    _, model, funnel, _, _ = built
    check = verify_funnel(funnel, model, samples=MONTE_CARLO_SAMPLES, seed=0)
    assert check.escapes == 0
    assert check.max_ratio <= 1.0
