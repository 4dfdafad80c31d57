"""Robust funnels by the forward sweep over program (3).

``rho(t_0)`` comes from program (10) (or the config).  Then, sample by sample,
``rho(t_{i+1})`` is the smallest value for which ``Vdot <= rhodot`` holds on
``V = rho(t_i)`` for every vertex of the uncertainty polytope, with
``rhodot(t_i) = (rho(t_{i+1}) - rho(t_i)) / h`` (forward differences): with
``rho(t_i)`` known this is a convex SDP (:mod:`sos`).  With ``remainder`` on,
the polytope is enlarged by the model's bound on the Taylor remainder over the
sublevel set ``V <= rho(t_i)``, so the certificate holds for the true
dynamics, not only for the Taylor model.
"""

from __future__ import annotations

import math
import time

import numpy as np

from funnelkit.core.errors import NumericalError
from funnelkit.library.types import Controller, Funnel, Trajectory
from funnelkit.offline.closed_loop import scaled_vdot
from funnelkit.offline.inlet import solve_inlet
from funnelkit.offline.sos import build_step, check_step, solve_step, step_structure


def sos_degrees(order: int, multiplier_degree: int) -> int:
    """Half-degree of the Gram basis: Vdot has degree (deviation degree) + 1."""
    degree = max(order + 1, multiplier_degree + 2, 2)
    return math.ceil(degree / 2)


def fit_funnel(
    model,
    trajectory: Trajectory,
    controller: Controller,
    config,
    name: str | None = None,
    progress=None,
) -> Funnel:
    """Compute ``rho(t_i)`` for one trajectory and its controller.

    ``config`` is a :class:`funnelkit.config.build.FunnelConfig`.  ``progress`` is
    called with the sample index after each step.  Raises NumericalError if a
    step's SDP has no solution; a solution whose re-checked certificate fails
    gives a funnel with ``verified=False``.
    """
    name = name or trajectory.name
    where = f"funnel '{name}'"
    t = trajectory.t
    N = len(t)
    S, K = controller.S, controller.K
    start = time.perf_counter()
    rho0, inlet_eig = _inlet_level(S[0], config, where)
    solve = _step_solver(model, config, where)
    rho = np.empty(N)
    rho[0] = rho0
    diag = {
        k: np.zeros(N - 1)
        for k in ("solve_time_s", "gram_min_eig", "residual", "remainder", "slack")
    }
    statuses = []
    verified = True
    for i in range(N - 1):
        h = t[i + 1] - t[i]
        eps = (
            model.remainder_bound(S[i], rho[i], config.taylor_order, K[i], trajectory.u[i])
            if config.remainder
            else 0.0
        )
        vdot = _sample_vdot(model, trajectory, controller, rho[i], i, h, config)
        s, check, status, seconds = solve(vdot, eps, h, f"sample {i} (t = {t[i]:.3f} s)")
        rho[i + 1] = rho[i] * (1.0 + h * s)
        if not np.isfinite(rho[i + 1]) or rho[i + 1] > 1e8 * rho0:
            raise NumericalError(
                where,
                f"rho escapes at sample {i + 1} (t = {t[i + 1]:.3f} s)",
                hint="the funnel blows up: tighten x0_des or tune Q, S_T",
            )
        verified &= check.verified
        statuses.append(status)
        for key, value in (
            ("solve_time_s", seconds),
            ("gram_min_eig", check.min_gram_eig),
            ("residual", check.max_residual),
            ("remainder", eps),
            ("slack", check.slack),
        ):
            diag[key][i] = value
        if progress is not None:
            progress(i + 1)
    diagnostics = dict(diag)
    diagnostics.update(
        solve_status=statuses,
        inlet_gram_eig=inlet_eig,
        seconds=time.perf_counter() - start,
        remainder_bound=bool(config.remainder),
        uncertainty_method=config.uncertainty_method,
        taylor_order=int(config.taylor_order),
    )
    return _sampled_funnel(name, model, trajectory, controller, rho,
                           verified and bool(np.all(diag["slack"] >= 0)), diagnostics)


def _step_solver(model, config, where: str):
    """``solve(vdot, eps, h, at) -> (s, check, status, seconds)``: one step of the
    sweep, by vertices (program (3)) or by the S-procedure (``uncertainty_method``)."""
    structure = step_structure(
        model.n_states,
        sos_degrees(model.deviation_degree(config.taylor_order), config.multiplier_degree),
        config.multiplier_degree,
    )
    if config.uncertainty_method == "s-procedure":
        from funnelkit.offline.sprocedure import solve_step_sprocedure

        return lambda vdot, eps, h, at: solve_step_sprocedure(model, vdot, eps, h, config)
    return lambda vdot, eps, h, at: _solve_sample_step(model, structure, vdot, eps, h, config,
                                                       at, where)


def _inlet_level(S0: np.ndarray, config, where: str) -> tuple[float, float]:
    """``(rho0, inlet Gram eigenvalue)``: the config's ``rho0``, else program (10)'s."""
    if config.rho0 is not None:
        return float(config.rho0), float("nan")
    inlet = solve_inlet(S0, config.x0_des, where)
    return inlet.rho0, inlet.min_gram_eig


def _sampled_funnel(name, model, trajectory: Trajectory, controller: Controller, rho, verified,
                    diagnostics) -> Funnel:
    return Funnel(
        name=name,
        t=trajectory.t,
        x0=trajectory.x,
        u0=trajectory.u,
        K=controller.K,
        S=controller.S,
        Sdot=controller.Sdot,
        rho=rho,
        verified=verified,
        min_gram_eig=float(np.min(diagnostics["gram_min_eig"])),
        max_residual=float(np.max(diagnostics["residual"])),
        angular=model.angular,
        diagnostics=diagnostics,
    )


def _sample_vdot(model, trajectory: Trajectory, controller: Controller, rho_i: float, i: int,
                 h: float, config):
    """``Vdot`` on ``V = rho_i`` at sample ``i``, scaled (:func:`scaled_vdot`)."""
    S, K = controller.S, controller.K
    if config.derivatives == "interpolant":
        # Certify V and rho exactly as stored: linear between samples, so
        # on [t_i, t_i+1) the centre moves with the chord's velocity and S
        # with the slope of its interpolant.
        x0dot = (trajectory.x[i + 1] - trajectory.x[i]) / h
        nominal = np.asarray(
            model.dynamics(trajectory.x[i], trajectory.u[i], model.nominal_theta())
        )
        offset, S_rate = nominal - x0dot, (S[i + 1] - S[i]) / h
    else:
        offset, S_rate = None, controller.Sdot[i]
    return scaled_vdot(
        model, trajectory.x[i], K[i], S[i], S_rate, rho_i, config.taylor_order, offset=offset,
        u0=trajectory.u[i],
    )


def _solve_sample_step(model, structure, vdot, eps: float, h: float, config, at: str,
                       where: str):
    """Program (3) over the uncertainty polytope's vertices (grown by ``eps``):
    ``(s, check, status, seconds)``, ``rhodot = s rho``."""
    program = build_step(
        structure, [vdot.at(th) for th in model.theta_vertices(eps)], h, config.gram_margin
    )
    solution = solve_step(program)
    if not solution.found:
        raise NumericalError(
            where,
            f"SOS program at {at} is {solution.status}",
            hint="the funnel may be growing without bound: "
            "try a tighter x0_des, a larger Q or more samples",
        )
    return solution.s, check_step(program, solution), solution.status, solution.solve_time_s
