"""The forward sweep with quadratic certificates (:mod:`quadratic`).

The same sweep as :func:`funnelkit.offline.sweep.fit_funnel_intervals` (the
inlet, the adaptive steps, the input-limit and chain rows, the objective, the
stored ``S = M``, ``rho = 1``), with each interval certified by
:func:`~funnelkit.offline.quadratic.build_quadratic_interval` and re-checked
by :func:`~funnelkit.offline.quadratic.check_quadratic_interval` from the data
as stored.  Its cost does not grow with the degree of a Gram basis: one
interval is three LMIs of size ``1 + n + p + k`` (``k`` rows with a remainder).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from funnelkit.core.errors import NumericalError
from funnelkit.library.types import Controller, Funnel, Trajectory
from funnelkit.offline.outlet import capped_step, inlet_cylinder
from funnelkit.offline.quadratic import (
    build_quadratic_interval,
    check_quadratic_interval,
    solve_quadratic_interval,
)
from funnelkit.offline.remainder import RemainderError
from funnelkit.offline.sweep import (
    MIN_STEP_FRACTION,
    STEP_GROWTH,
    STEP_SHRINK,
    T_inv_sandwich,
    _chain_limits,
    _inlet_shape,
    _Nominal,
    _shape_target,
    chord_arrays,
    inputs_within,
    interval_input_room,
)


def shell_radii(max_step_change: float) -> tuple[float, float]:
    """``(r_in, r_out)`` of the shell that holds every level set of an interval."""
    return 1.0 / (1.0 + max_step_change) ** 2, (1.0 + max_step_change) ** 2


@dataclass
class _QuadraticSweep:
    """What the sweep has certified so far: the times, the shapes ``M`` (stored
    ``S``, with ``rho = 1``), the end points, and each interval's diagnostics."""

    times: list
    M: list
    ends: list
    diag: dict = field(default_factory=lambda: {
        k: [] for k in ("solve_time_s", "gram_min_eig", "residual", "remainder", "slack")})
    statuses: list = field(default_factory=list)
    multipliers: list = field(default_factory=list)
    attempts: int = 0

    def accept(self, t_b, M_b, b, solution, check) -> None:
        self.M.append(M_b)
        self.multipliers.append(solution.multipliers)
        self.times.append(t_b)
        self.ends.append(b)
        self.statuses.append(solution.status)
        for key, value in (("solve_time_s", solution.solve_time_s),
                           ("gram_min_eig", check.min_eig), ("residual", check.tolerance),
                           ("remainder", check.remainder), ("slack", check.slack)):
            self.diag[key].append(value)


def _certify_step(model, a, b, M_a, h, t_a, t_b, config, shell, target, rows, room, where):
    """One interval's program, solved and re-checked: ``(M_b, solution, check)``,
    with ``check`` None when the solver found nothing."""
    r_in, r_out = shell
    try:
        program = build_quadratic_interval(
            model, a, b, M_a, h, r_in=r_in, r_out=r_out, margin=config.gram_margin,
            target=target, limit_rows=rows, limit_room=room, shape=config.shape,
        )
    except (RemainderError, ZeroDivisionError, ValueError) as exc:
        raise NumericalError(where, f"no remainder bound on [{t_a:.4f}, {t_b:.4f}] s: {exc}",
                             hint="use funnel.certificate: interval for this model") from None
    solution = solve_quadratic_interval(program, config.shape)
    if not solution.found:
        return None, solution, None
    M_b = T_inv_sandwich(program.T, solution.Y)
    check = check_quadratic_interval(model, a, b, M_a, M_b, h, solution.multipliers,
                                     r_in=r_in, r_out=r_out)
    return M_b, solution, check


def _funnel_of_sweep(model, sweep, name, config, limits, rho0, start_clock) -> Funnel:
    """The stored funnel (``S = M``, ``rho = 1``, ``Sdot`` the chords' slopes) with
    its diagnostics; verified when every interval's slack and the input range are."""
    t, x0, u0, K, S, Sdot, rho = chord_arrays(sweep.times, sweep.M, sweep.ends)
    within = inputs_within(name, (t, x0, u0, K, S, Sdot, rho), *limits)
    diagnostics = {k: np.array(v) for k, v in sweep.diag.items()}
    diagnostics.update(
        solve_status=sweep.statuses, seconds=time.perf_counter() - start_clock,
        remainder_bound=True, uncertainty_method=config.uncertainty_method, taylor_order=1,
        certificate="quadratic", shape=config.shape,
        max_step_change=float(config.max_step_change), sdp_attempts=int(sweep.attempts),
        inlet_rho0=float(rho0), certificates=np.array(sweep.multipliers),
    )
    verified = bool(np.all(diagnostics["slack"] >= 0)) and within
    return Funnel(
        name=name, t=t, x0=x0, u0=u0, K=K, S=S, Sdot=Sdot, rho=rho, verified=verified,
        min_gram_eig=float(np.min(diagnostics["gram_min_eig"])),
        max_residual=float(np.max(diagnostics["residual"])),
        angular=model.angular, diagnostics=diagnostics,
    )


def fit_funnel_quadratic(
    model,
    trajectory: Trajectory,
    controller: Controller,
    config,
    name: str | None = None,
    progress=None,
    placement: str | None = None,
) -> Funnel:
    """The funnel of one trajectory, certified on every interval by the
    quadratic route.  ``config``: :class:`funnelkit.config.build.FunnelConfig`;
    ``placement`` (``composability.placement``) says which coordinates
    ``funnel.outlet_target`` leaves free (:mod:`funnelkit.offline.outlet`).
    Raises NumericalError when an interval cannot be certified even at the
    smallest step, or when the model is outside the route (a disturbance
    that is not additive through a constant matrix, scalar parameters)."""
    name = name or trajectory.name
    where = f"funnel '{name}'"
    start_clock = time.perf_counter()
    nominal = _Nominal(model, trajectory, controller)
    knots = trajectory.t
    shell = shell_radii(config.max_step_change)
    limited = config.input_limits
    limits = (np.asarray(model.input_min, float) if limited else None,
              np.asarray(model.input_max, float) if limited else None)
    M_0, rho0, invariant_target = _inlet_shape(model, trajectory, controller, config, where)
    chain_rows, chain_room = _chain_limits(model, config, M_0)
    if config.outlet_target > 0.0:
        invariant_target = _outlet_target(model, config, M_0, invariant_target, placement)
    sweep = _QuadraticSweep([float(knots[0])], [M_0], [nominal.end(knots[0])])
    knot_step = float(np.max(np.diff(knots)))
    h_min = MIN_STEP_FRACTION * float(np.min(np.diff(knots)))
    h_next = float(knots[1] - knots[0]) / 8.0
    while sweep.times[-1] < knots[-1] - 1e-12:
        t_a = sweep.times[-1]
        h = capped_step(t_a, h_next, knots, config.max_step)
        t_b = t_a + h
        a, b = sweep.ends[-1], nominal.end(t_b)
        room = interval_input_room(nominal, a, sweep.M[-1], t_a, t_b, limits, knots, where)
        taper = 1.0 - (1.0 - config.chain_margin) * (t_b - knots[0]) / (knots[-1] - knots[0])
        rows = np.vstack([b.K, chain_rows])
        room = np.concatenate([room, taper * chain_room])
        target = _shape_target(model, nominal, config, invariant_target, b, t_b)
        M_b, solution, check = _certify_step(model, a, b, sweep.M[-1], h, t_a, t_b, config,
                                             shell, target, rows, room, where)
        sweep.attempts += 1
        if check is None or not check.verified:
            if STEP_SHRINK * h < h_min:
                raise NumericalError(
                    where, f"no quadratic certificate on [{t_a:.4f}, {t_b:.4f}] s even at the "
                    f"smallest step ({solution.status})",
                    hint="raise funnel.max_step_change, relax the inlet, or use "
                    "funnel.certificate: interval",
                )
            h_next = STEP_SHRINK * h
            continue
        sweep.accept(t_b, M_b, b, solution, check)
        h_next = min(STEP_GROWTH * h, knot_step)
        if progress is not None:
            progress(float(t_b / knots[-1]))
    return _funnel_of_sweep(model, sweep, name, config, limits, rho0, start_clock)


def _outlet_target(model, config, M_0, invariant_target, placement):
    """The free shape's target with ``funnel.outlet_target``: the inlet's cylinder
    over the coordinates the placement does not move, plus that weight times the
    invariant target (:mod:`funnelkit.offline.outlet`)."""
    if placement is None:
        raise ValueError("funnel.outlet_target needs the placement")
    cylinder = inlet_cylinder(M_0, ~model.shifted_coordinates(placement))
    return cylinder + config.outlet_target * invariant_target


def recheck_funnel_quadratic(model, funnel: Funnel, multipliers, max_step_change: float,
                             input_limits: bool = True) -> bool:
    """Re-prove a stored funnel interval by interval from its own data and the
    multipliers of each interval (e.g. a mirrored funnel's, which keeps them)."""
    from funnelkit.offline.interval import EndPoint

    if np.any(funnel.rho != funnel.rho[0]):
        return False  # the certificate is for M = S / rho linear in t: rho must be constant
    r_in, r_out = shell_radii(max_step_change)
    M = funnel.S / funnel.rho[:, None, None]
    for i in range(len(funnel.t) - 1):
        a = EndPoint(funnel.x0[i], funnel.u0[i], funnel.K[i])
        b = EndPoint(funnel.x0[i + 1], funnel.u0[i + 1], funnel.K[i + 1])
        h = float(funnel.t[i + 1] - funnel.t[i])
        check = check_quadratic_interval(model, a, b, M[i], M[i + 1], h, multipliers[i],
                                         r_in=r_in, r_out=r_out)
        if not check.verified:
            return False
    if input_limits:
        lo, hi = funnel.input_range()
        if np.any(lo < model.input_min - 1e-9) or np.any(hi > model.input_max + 1e-9):
            return False
    return True
