"""A small, hand-written 12-state quadrotor library of *trim* funnels, for flying
the 3-D online stage before the shipped quad3d library exists.

NOT CERTIFIED.  Every funnel is a constant-velocity flight (hover thrust, level
attitude: an exact trim of Drake's QuadrotorPlant, which has no drag), its
controller the infinite-horizon LQR gain, ``S`` the LQR cost-to-go (constant) and
``rho(t) = rho0 exp(-rate t)`` with ``rate`` a fraction of the decay rate the
*linear, disturbance-free* closed loop guarantees for ``V = y' S y``.  No SOS or
quadratic certificate is computed and the funnels are written ``verified =
False`` (``fly --allow-unverified``).  The composability relation is computed
exactly as a containment: funnel ``j`` may follow ``i`` when every state of
``i``'s outlet, placed at its own position, passes ``j``'s inlet slice test
(a sufficient test: ``|A^1/2 c| + sqrt(lambda_max) <= 1``).

    python benchmarks/quad3d_trim_library.py OUT.h5
"""

from __future__ import annotations

import itertools
import sys

import numpy as np
import scipy.linalg as sl

from funnelkit.library.types import Funnel, FunnelLibrary
from funnelkit.models.quad3d import Quad3D

#: The cruise speed (m/s) along +x and the sideways / vertical velocities (m/s).
SPEED = 2.0
OFFSETS = (-0.6, 0.0, 0.6)
#: Fraction of the linear closed loop's guaranteed decay rate rho follows.
RATE_FRACTION = 0.8

CONFIG = """\
# Hand-written trim library (benchmarks/quad3d_trim_library.py): NOT certified.
model: quad3d
flight:
  horizon: 2
  preview: 1
  sensor_range_m: 8.0
forest:
  length_m: 30.0
  width_m: 10.0
  height_m: 6.0
"""


def _lqr(model):
    x0 = np.zeros(12)
    x0[6] = SPEED
    u0 = model.input_reference()
    A, B, _ = model.linearize(x0, u0)
    Q = np.diag([10.0, 10.0, 10.0, 3.0, 3.0, 3.0, 3.0, 3.0, 3.0, 0.3, 0.3, 0.3])
    R = np.eye(4)
    P = sl.solve_continuous_are(A, B, Q, R)
    K = np.linalg.solve(R, B.T @ P)
    M = Q + P @ B @ K
    L = np.linalg.inv(np.linalg.cholesky(P))
    rate = float(np.linalg.eigvalsh(L @ M @ L.T)[0])
    return u0, K, P, rate


def _composes(Pi, rho_T, ci, Pj, rho_0, cj, free) -> bool:
    """Every outlet state of i (placed at its own position) passes j's inlet slice."""
    A = Pj[np.ix_(free, free)] / rho_0
    W = rho_T * np.linalg.inv(Pi)[np.ix_(free, free)]
    L = np.linalg.cholesky(A)
    c = (ci - cj)[free]
    return float(np.sqrt(c @ A @ c) + np.sqrt(np.linalg.eigvalsh(L.T @ W @ L)[-1])) <= 1.0


def trim_library(duration: float = 1.5, samples: int = 7, rho0: float = 2.0,
                 offsets=OFFSETS, diagonals: bool = True) -> FunnelLibrary:
    model = Quad3D()
    u0, K, P, rate = _lqr(model)
    t = np.linspace(0.0, duration, samples)
    rho = rho0 * np.exp(-RATE_FRACTION * rate * t)
    funnels = []
    for vy, vz in itertools.product(offsets, offsets):
        if not diagonals and vy != 0.0 and vz != 0.0:
            continue
        v = np.array([SPEED, vy, vz])
        x0 = np.zeros((samples, 12))
        x0[:, :3] = t[:, None] * v
        x0[:, 6:9] = v
        side = {1: "left", 0: "", -1: "right"}[int(np.sign(vy))]
        level = {1: "up", 0: "", -1: "down"}[int(np.sign(vz))]
        name = "-".join(p for p in (side, level) if p) or "straight"
        funnels.append(Funnel(
            name=name, t=t, x0=x0, u0=np.tile(u0, (samples, 1)), K=np.tile(K, (samples, 1, 1)),
            S=np.tile(P, (samples, 1, 1)), Sdot=np.zeros((samples, 12, 12)), rho=rho,
            verified=False, angular=model.angular,
        ))
    funnels.sort(key=lambda f: f.name != "straight")  # a flight starts on the first's start
    free = np.ones(12, dtype=bool)
    free[list(model.position)] = False
    comp = np.array([[_composes(P, rho[-1], fi.x0[-1], P, rho[0], fj.x0[0], free)
                      for fj in funnels] for fi in funnels])
    return FunnelLibrary(
        model="quad3d", state_names=model.state_names, parameters=model.parameters(),
        funnels=tuple(funnels), composable=comp, placement="shift-xy",
        input_min=(0.0,) * 4, input_max=(3.8,) * 4, config_yaml=CONFIG, inlet_set="slice",
    )


if __name__ == "__main__":
    from funnelkit.library.io import write_library

    library = trim_library()
    write_library(library, sys.argv[1])
    print(f"{sys.argv[1]}: {len(library.funnels)} trim funnels (NOT certified), "
          f"{int(library.composable.sum())} composable pairs")
    print(library.composable.astype(int))
