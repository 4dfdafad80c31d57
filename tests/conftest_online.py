"""Synthetic funnel libraries for the online tests (until the real one exists).

Turns are flown by the yaw acceleration ``u = A sin(2 pi t / T)`` with
``A = 2 pi turn / T^2`` (yaw rate zero at both ends), integrated with the
nominal dynamics; the controller is the H-infinity Riccati design of section
5 (``Plane2D.linearize``), and ``rho`` grows roughly like the reference trim funnel
(0.3 -> 2.4 over one second, times ``rho_scale``).  Composability is computed
from its definition for this placement: only ``psidot`` is non-trivial, so
``i -> j`` iff ``S_j(0)[3,3] * rho_i(T) * (S_i(T)^-1)[3,3] <= rho_j(0)``.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.integrate import solve_ivp

from funnelkit.library.io import write_library
from funnelkit.library.types import Funnel, FunnelLibrary
from funnelkit.models.plane2d import Plane2D, UncertaintyBounds

#: The plane's heading coordinate, which placements of its funnels turn.
PLANE_HEADING = Plane2D.heading_index
#: The plane's position coordinates (the sections' planar QP (7) check takes them).
PLANE_POSITION = Plane2D.position

START = np.array([0.0, 0.0, math.pi / 2, 0.0])
Q = np.diag([10.0, 0.5, 10.0, 1.0])
R = np.array([[0.1]])
S_T = 10.0 * Q
GAMMA = 10.0  # 5 (the paper's) escapes for the 45 and 60 degree turns with these weights
#: rho(T) / rho(0); below 1 / (S(0)[3,3] (S(T)^-1)[3,3]) ~ 9.3, so the funnels compose.
RHO_GROWTH = 8.0

SMALL_TURNS = {"straight": 0.0, "left20": -20.0, "right20": 20.0}
DEFAULT_TURNS = {
    "straight": 0.0,
    "left10": -10.0,
    "right10": 10.0,
    "left20": -20.0,
    "right20": 20.0,
    "left30": -30.0,
    "right30": 30.0,
    "left45": -45.0,
    "right45": 45.0,
    "left60": -60.0,
    "right60": 60.0,
}

#: (min_gram_eig, max_residual) of the synthetic funnels: figures a certificate
#: that passed its check could have (the loader refuses verified funnels without).
CERTIFICATE_FIGURES = (1e-6, 1e-10)
FLIGHT_YAML = """
forest: {density_per_m2: 0.006, length_m: 60.0, corridor_width_m: 24.0}
flight: {max_time_s: 12.0}
"""


def nominal(turn_deg: float, duration: float, samples: int, v: float):
    turn = math.radians(turn_deg)
    A = 2.0 * math.pi * turn / duration**2

    def u_of(t):
        return A * math.sin(2.0 * math.pi * t / duration)

    def rhs(t, x):
        return [-v * math.cos(x[2]), v * math.sin(x[2]), x[3], u_of(t)]

    t = np.linspace(0.0, duration, samples)
    sol = solve_ivp(rhs, (0.0, duration), START, t_eval=t, rtol=1e-11, atol=1e-12)
    return t, sol.y.T, np.array([[u_of(tk)] for tk in t])


def riccati(model: Plane2D, t, x0, u0):
    """Backward H-infinity Riccati ``-Sdot = Q + SA + A'S - S (B R^-1 B' - D D'/g^2) S``."""
    from scipy.interpolate import interp1d

    x_of = interp1d(t, x0, axis=0)

    def rhs(tau, s):
        S = s.reshape(4, 4)
        A, B, D = model.linearize(x_of(tau), None)
        M = B @ np.linalg.solve(R, B.T) - D @ D.T / GAMMA**2
        return -(Q + S @ A + A.T @ S - S @ M @ S).ravel()

    sol = solve_ivp(rhs, (t[-1], t[0]), S_T.ravel(), t_eval=t[::-1], rtol=1e-10, atol=1e-10)
    S = sol.y.T[::-1].reshape(-1, 4, 4)
    S = 0.5 * (S + np.swapaxes(S, 1, 2))
    Sdot = np.empty_like(S)
    K = np.empty((len(t), 1, 4))
    for k in range(len(t)):
        A, B, D = model.linearize(x0[k], u0[k])
        M = B @ np.linalg.solve(R, B.T) - D @ D.T / GAMMA**2
        Sdot[k] = -(Q + S[k] @ A + A.T @ S[k] - S[k] @ M @ S[k])
        K[k] = np.linalg.solve(R, B.T @ S[k])
    return S, 0.5 * (Sdot + np.swapaxes(Sdot, 1, 2)), K


def make_library(
    turns: dict | None = None,
    samples: int = 21,
    duration: float = 1.0,
    rho_scale: float = 1.0,
    verified: bool = True,
    placement: str = "shift-xy-heading",
    wind_set: str = "disc",
    config_yaml: str = FLIGHT_YAML,
    input_bound: float = 20.0,
) -> FunnelLibrary:
    turns = SMALL_TURNS if turns is None else turns
    bounds = UncertaintyBounds(10.0, 9.5, 10.5, -0.3, 0.3, wind_set=wind_set)
    model = Plane2D(bounds)
    funnels = []
    for name, turn in turns.items():
        t, x0, u0 = nominal(turn, duration, samples, bounds.v_nominal)
        S, Sdot, K = riccati(model, t, x0, u0)
        rho = rho_scale * 0.3 * RHO_GROWTH ** (t / duration)
        funnels.append(
            Funnel(name=name, t=t, x0=x0, u0=u0, K=K, S=S, Sdot=Sdot, rho=rho, verified=verified,
                   min_gram_eig=CERTIFICATE_FIGURES[0], max_residual=CERTIFICATE_FIGURES[1])
        )
    F = len(funnels)
    comp = np.zeros((F, F), dtype=bool)
    for i, fi in enumerate(funnels):
        spread = fi.rho[-1] * np.linalg.inv(fi.S[-1])[3, 3]
        for j, fj in enumerate(funnels):
            comp[i, j] = fj.S[0][3, 3] * spread <= fj.rho[0]
    return FunnelLibrary(
        model="plane2d",
        state_names=("x", "y", "psi", "psidot"),
        parameters={
            "v_nominal": bounds.v_nominal,
            "v_min": bounds.v_min,
            "v_max": bounds.v_max,
            "wind_min": bounds.wind_min,
            "wind_max": bounds.wind_max,
            "wind_set": wind_set,
        },
        funnels=tuple(funnels),
        composable=comp,
        placement=placement,
        input_min=(-input_bound,),
        input_max=(input_bound,),
        config_yaml=config_yaml,
        funnelkit_version="test",
    )


def write_synthetic(path, **kwargs) -> FunnelLibrary:
    library = make_library(**kwargs)
    write_library(library, path)
    return library
