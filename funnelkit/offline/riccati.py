"""Time-varying H-infinity controllers (paper, section 5).

Along a nominal trajectory the dynamics are linearised,
``xbar' = A(t) xbar + B(t) ubar + D(t) w``, and ``S(t)`` solves the
generalised Riccati differential equation

    -S' = Q + S A + A' S - S (B R^-1 B' - gamma^-2 D D') S,   S(T) = S_T,

backward in time.  The feedback is ``ubar = -K xbar`` with ``K = R^-1 B' S``;
``gamma = inf`` drops the disturbance term and gives the LQR controller.

The equation is integrated interval by interval between the trajectory's
knots, where ``A(t)`` has its (mild) kinks, with scipy's DOP853.  Between
knots the state comes from the cubic Hermite interpolant of the trajectory
and the input from its linear interpolant.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from scipy.integrate import solve_ivp

from funnelkit.config.build import ControllerConfig
from funnelkit.core.errors import NumericalError
from funnelkit.library.types import Controller, Trajectory
from funnelkit.models.base import Model
from funnelkit.offline.trajectory import trajectory_input, trajectory_spline

#: Tolerances of the backward integration (S has entries of order 1-100).
RICCATI_RTOL = 1e-10
RICCATI_ATOL = 1e-12
#: S is said to escape when its Frobenius norm exceeds this multiple of
#: ``max(|S_T|, |Q| duration, 1)``: a well-posed solution stays within a small
#: multiple of that scale, an escaping one reaches it just before blowing up.
ESCAPE_FACTOR = 1e6
#: S is said to lose definiteness when its smallest eigenvalue drops below
#: this fraction of its largest (the Controller also requires S > 0).
DEFINITE_TOL = 1e-12


def riccati_rhs(
    S: np.ndarray,
    A: np.ndarray,
    B: np.ndarray,
    D: np.ndarray,
    Q: np.ndarray,
    R: np.ndarray,
    gamma: float,
) -> np.ndarray:
    """``S'`` (units of S per second) from the generalised Riccati equation.

    ``gamma = inf`` gives the LQR equation.
    """
    M = B @ np.linalg.solve(R, B.T)
    if math.isfinite(gamma):
        M = M - (D @ D.T) / gamma**2
    return -(Q + S @ A + A.T @ S - S @ M @ S)


def _scale(config: ControllerConfig, duration: float) -> float:
    S_T = config.Q if config.S_T is None else config.S_T
    horizon = duration + (config.steady_horizon if config.S_T is None else 0.0)
    return max(float(np.linalg.norm(S_T)), float(np.linalg.norm(config.Q)) * horizon, 1.0)


def steady_terminal(model: Model, trajectory: Trajectory, config: ControllerConfig):
    """``S_T`` as the Riccati solution of the end's frozen linearisation, integrated
    backward from ``Q`` over ``config.steady_horizon`` seconds.

    With it the gains do not change character near ``T`` (a terminal weight
    ``Q`` would leave only yaw-rate feedback at ``T``).  Coordinates the input
    cannot reach (the plane's along-track error) keep growing like ``Q t``,
    but they do not enter the gain.
    """
    A, B, D = model.linearize(trajectory.x[-1], trajectory.u[-1])
    Q = model.path_weight(trajectory.x[-1], config.Q)
    R = np.asarray(config.R, dtype=float)
    times = np.linspace(0.0, config.steady_horizon, 11)
    S, failure = _integrate_backward(
        lambda time, S: riccati_rhs(S, A, B, D, Q, R, float(config.gamma)),
        Q,
        times,
        ESCAPE_FACTOR * _scale(config, 0.0),
    )
    if failure is not None:
        raise _escape(trajectory.name, float(config.gamma), *failure)
    return S[0]


def _escape(name: str, gamma: float, t: float, problem: str) -> NumericalError:
    if math.isfinite(gamma):
        hint = f"gamma = {gamma:g} is too small; try a larger gamma"
    else:
        hint = "the LQR equation should not escape: check controller.Q, R and S_T"
    return NumericalError(
        f"controller for '{name}'",
        f"Riccati solution escapes at t={t:.4g} s ({problem})",
        hint=hint,
    )


def _integrate_backward(rhs, S_T: np.ndarray, t: np.ndarray, limit: float):
    """The scipy adapter: integrate ``S' = rhs(t, S)`` from ``t[-1]`` down to ``t[0]``.

    Returns ``(S (N, n, n), None)`` on success, or ``(None, (t_fail, problem))``.
    """
    n = S_T.shape[0]

    def flat_rhs(time, y):
        S = y.reshape(n, n)
        return rhs(time, 0.5 * (S + S.T)).ravel()

    def blow_up(time, y):
        return limit - np.linalg.norm(y)

    blow_up.terminal = True
    S = np.empty((len(t), n, n))
    S[-1] = S_T
    for i in range(len(t) - 2, -1, -1):
        sol = solve_ivp(
            flat_rhs,
            (t[i + 1], t[i]),
            S[i + 1].ravel(),
            method="DOP853",
            rtol=RICCATI_RTOL,
            atol=RICCATI_ATOL,
            events=blow_up,
        )
        if sol.status != 0:
            reached = float(sol.t[-1])
            if sol.status == 1:
                return None, (reached, f"|S| exceeds {limit:.3g}")
            return None, (reached, f"the integrator failed: {sol.message}")
        y = sol.y[:, -1].reshape(n, n)
        if not np.all(np.isfinite(y)):
            return None, (float(t[i]), "S is not finite")
        S[i] = 0.5 * (y + y.T)
        eig = np.linalg.eigvalsh(S[i])
        if eig[0] <= DEFINITE_TOL * abs(eig[-1]):
            return None, (float(t[i]), f"S loses positive definiteness, eigenvalue {eig[0]:.3g}")
    return S, None


def solve_riccati(model: Model, trajectory: Trajectory, config: ControllerConfig) -> Controller:
    """The H-infinity controller along ``trajectory`` with ``config.gamma``.

    Returns, at the trajectory's knots, ``S (N, n, n)``, ``Sdot (N, n, n)``
    (the Riccati right-hand side at ``S(t_i)``, i.e. ``dS/dt`` in 1/s times the
    units of S) and ``K (N, m, n)``.  Raises NumericalError when ``S`` escapes.
    """
    gamma = float(config.gamma)
    t = trajectory.t
    spline = trajectory_spline(trajectory, model)
    Q, R = np.asarray(config.Q, dtype=float), np.asarray(config.R, dtype=float)

    def linearization(time: float):
        return model.linearize(spline(time), trajectory_input(trajectory, time))

    # Q and S_T are given in the model's path frame (see Model.path_frame).
    weights = model.path_weight

    def rhs(time: float, S: np.ndarray) -> np.ndarray:
        A, B, D = linearization(time)
        return riccati_rhs(S, A, B, D, weights(spline(time), Q), R, gamma)

    if config.S_T is None:
        S_T = steady_terminal(model, trajectory, config)
    else:
        S_T = weights(trajectory.x[-1], np.asarray(config.S_T, dtype=float))
    limit = ESCAPE_FACTOR * _scale(config, trajectory.duration)
    S, failure = _integrate_backward(rhs, S_T, t, limit)
    if failure is not None:
        raise _escape(trajectory.name, gamma, *failure)
    Sdot = np.empty_like(S)
    K = np.empty((len(t), R.shape[0], S.shape[1]))
    for i, time in enumerate(t):
        A, B, D = model.linearize(trajectory.x[i], trajectory.u[i])
        rate = riccati_rhs(S[i], A, B, D, weights(trajectory.x[i], Q), R, gamma)
        Sdot[i] = 0.5 * (rate + rate.T)
        K[i] = np.linalg.solve(R, B.T @ S[i])
    return Controller(t=t, S=S, Sdot=Sdot, K=K, gamma=gamma)


def solve_lqr_riccati(model: Model, trajectory: Trajectory, config: ControllerConfig) -> Controller:
    """The LQR controller (``gamma = inf``) with the weights of ``config``."""
    return solve_riccati(model, trajectory, dataclasses.replace(config, gamma=math.inf))
