"""A small, hand-written 12-state quadrotor library of *trim* funnels with yaw
turns, placed by ``shift-xyz-yaw`` (translation in x, y, z plus yaw), for the
online plumbing of the turning placement and its tests.

NOT CERTIFIED (``verified = False``; ``fly --allow-unverified``).  Every funnel
is a relative equilibrium of Drake's QuadrotorPlant (no drag): a coordinated
turn at yaw rate ``r`` and speed ``V`` (``r = 0``: straight flight, or a
constant-velocity lane change / climb as in ``quad3d_trim_library.py``).  The
turn's trim ``x*`` (roll, pitch, inputs) solves ``f(x*, u*) = r G x* + (V, 0, 0,
0, 0, r, 0, ...)``, so ``x0(t) = P(r t) x* + p(t)`` is an exact solution
(``P`` the model's turn, ``G`` its generator; the dynamics are invariant to
turns about z).  In the turning frame the deviation's linear dynamics are
time-invariant, ``A - r G``: the controller is that LQR gain ``K*`` turned
along, ``K(t) = K* P(rt)'``, ``S(t) = P S* P'``, ``rho(t) = rho0 exp(-c t)`` as in
the trim library.

The relation is the library's own rule (condition (4) with the turn fixed by
the predecessor's nominal end yaw,
:func:`funnelkit.offline.composability.composable_turned`).

    python benchmarks/quad3d_turn_library.py OUT.h5
"""

from __future__ import annotations

import sys

import numpy as np
import scipy.linalg as sl
from scipy.optimize import fsolve

from funnelkit.library.types import Funnel, FunnelLibrary
from funnelkit.models.quad3d import Quad3D
from funnelkit.offline.composability import composability_matrix, composable_turned

SPEED = 2.0
RATE_FRACTION = 0.8
#: name -> (yaw rate r (rad/s), sideways velocity, vertical velocity (m/s)).
MANOEUVRES = {
    "straight": (0.0, 0.0, 0.0),
    "left": (0.3, 0.0, 0.0),
    "right": (-0.3, 0.0, 0.0),
    "left-hard": (0.6, 0.0, 0.0),
    "right-hard": (-0.6, 0.0, 0.0),
    "lane-left": (0.0, 0.5, 0.0),
    "lane-right": (0.0, -0.5, 0.0),
    "up": (0.0, 0.0, 0.5),
    "down": (0.0, 0.0, -0.5),
}
Q_WEIGHTS = (10.0, 10.0, 10.0, 3.0, 3.0, 3.0, 3.0, 3.0, 3.0, 0.3, 0.3, 0.3)

CONFIG = """\
# Hand-written turn library (benchmarks/quad3d_turn_library.py): NOT certified.
model: quad3d
composability:
  placement: shift-xyz-yaw
  inlet_set: projection
flight:
  horizon: 2
  preview: 1
  sensor_range_m: 8.0
forest:
  length_m: 30.0
  width_m: 10.0
  height_m: 6.0
"""


def turn_generator(model) -> np.ndarray:
    """``G = dP/da`` at 0 (the linear part of the model's turn)."""
    eps = 1e-6
    return (model.turn_matrix(eps) - model.turn_matrix(-eps)) / (2 * eps)


def trim(model, rate: float, velocity) -> tuple[np.ndarray, np.ndarray]:
    """``(x*, u*)``: the relative equilibrium turning at ``rate`` with ``velocity``."""
    G = turn_generator(model)

    def residual(z):
        x = np.zeros(12)
        x[3], x[4] = z[0], z[1]
        x[6:9] = velocity
        x[11] = rate
        flow = np.asarray(model.dynamics(x, z[2:], np.zeros(3)), float)
        want = rate * G @ x
        want[:3] += velocity
        want[5] += rate
        return (flow - want)[6:]  # the velocities' and the rates' derivatives

    z0 = np.concatenate([[0.0, 0.0], model.input_reference()])
    z, info, ok, msg = fsolve(residual, z0, full_output=True, xtol=1e-13)
    if ok != 1 or np.abs(residual(z)).max() > 1e-9:
        raise RuntimeError(f"no trim at rate {rate}: {msg}")
    x = np.zeros(12)
    x[3], x[4], x[6:9], x[11] = z[0], z[1], velocity, rate
    return x, z[2:]


def trim_funnel(model, name, rate, velocity, t, rho0) -> Funnel:
    x_star, u_star = trim(model, rate, velocity)
    A, B, _ = model.linearize(x_star, u_star)
    G = turn_generator(model)
    A_turning = A - rate * G
    Q, R = np.diag(Q_WEIGHTS), np.eye(4)
    S_star = sl.solve_continuous_are(A_turning, B, Q, R)
    K_star = np.linalg.solve(R, B.T @ S_star)
    L = np.linalg.inv(np.linalg.cholesky(S_star))
    decay = float(np.linalg.eigvalsh(L @ (Q + S_star @ B @ K_star) @ L.T)[0])
    N = len(t)
    x0, S, K, Sdot = np.zeros((N, 12)), np.zeros((N, 12, 12)), np.zeros((N, 4, 12)), []
    for k, tk in enumerate(t):
        P = model.turn_matrix(rate * tk)
        x0[k] = P @ x_star
        x0[k, 5] = rate * tk
        x0[k, :3] = _path(rate, velocity, tk)
        S[k] = P @ S_star @ P.T
        K[k] = K_star @ P.T
        Sdot.append(rate * (G @ S[k] + S[k] @ G.T))
    return Funnel(name=name, t=t, x0=x0, u0=np.tile(u_star, (N, 1)), K=K, S=S,
                  Sdot=np.array(Sdot), rho=rho0 * np.exp(-RATE_FRACTION * decay * t),
                  verified=False, angular=model.angular)


def _path(rate, velocity, t) -> np.ndarray:
    """The position at ``t`` of the turn starting at the origin with ``velocity``."""
    v = np.asarray(velocity, float)
    if rate == 0.0:
        return v * t
    a = rate * t
    return np.array([(v[0] * np.sin(a) + v[1] * (np.cos(a) - 1.0)) / rate,
                     (v[0] * (1.0 - np.cos(a)) + v[1] * np.sin(a)) / rate, v[2] * t])


def turn_library(names=tuple(MANOEUVRES), duration: float = 1.5, samples: int = 7,
                 rho0: float = 2.0) -> FunnelLibrary:
    model = Quad3D()
    t = np.linspace(0.0, duration, samples)
    funnels = tuple(trim_funnel(model, name, MANOEUVRES[name][0],
                                (SPEED, *MANOEUVRES[name][1:]), t, rho0) for name in names)
    comp, margins = composability_matrix(funnels, "shift-xyz-yaw", model, rule=composable_turned)
    return FunnelLibrary(
        model="quad3d", state_names=model.state_names, parameters=model.parameters(),
        funnels=funnels, composable=comp, placement="shift-xyz-yaw",
        input_min=(0.0,) * 4, input_max=(3.8,) * 4, config_yaml=CONFIG, inlet_set="projection",
        extras={"composable_margin": margins},
    )


if __name__ == "__main__":
    from funnelkit.library.io import write_library

    library = turn_library()
    write_library(library, sys.argv[1])
    print(f"{sys.argv[1]}: {len(library.funnels)} trim funnels with turns (NOT certified), "
          f"{int(library.composable.sum())} composable pairs")
    print(library.composable.astype(int))
