"""The forward sweep with interval certificates (:mod:`interval`).

From the inlet ``M_0`` the sweep decides, interval by interval, the next
sample's shape ``M_{i+1}`` (the funnel is ``xbar' M(t) xbar <= 1``, linear in
``t`` between samples).  Steps adapt: an interval whose SDP is infeasible, or
whose certificate fails its re-check, is halved; after a success the next
step may double, up to the trajectory's knot spacing.  Samples that fall
between knots take the state from the collocation's own cubic, the input,
gain and Riccati shape from the linear interpolants of the knot values.

``shape = "free"``: the inlet is ``X0_des`` itself (placement makes the
start's cyclic errors zero), the stored ``S`` is ``M`` and ``rho = 1``.
``shape = "riccati"``: the inlet is program (10)'s level of ``S_0`` and each
``M_i = S_i / rho_i`` keeps the Riccati shape.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from funnelkit.core.errors import NumericalError
from funnelkit.library.types import Controller, Funnel, Trajectory
from funnelkit.offline.inlet import invariant_inlet, solve_inlet
from funnelkit.offline.interval import (
    EndPoint,
    build_interval,
    check_interval,
    interval_structure,
    solve_interval,
)
from funnelkit.offline.trajectory import trajectory_state

#: An interval is not halved below this fraction of the knot spacing.
MIN_STEP_FRACTION = 1.0 / 256
#: Room given to an input without limits.
UNLIMITED = 1e6
#: After a certified interval the next may be this much longer; after a
#: failure it is this much shorter.
STEP_GROWTH = 1.25
STEP_SHRINK = 0.6


class _Nominal:
    """Trajectory, gains and Riccati shape at any time (knot data interpolated)."""

    def __init__(self, model, trajectory: Trajectory, controller: Controller):
        self.model, self.trajectory, self.controller = model, trajectory, controller
        self.t = trajectory.t

    def _lerp(self, data, t):
        i = int(np.clip(np.searchsorted(self.t, t, side="right") - 1, 0, len(self.t) - 2))
        a = (t - self.t[i]) / (self.t[i + 1] - self.t[i])
        return (1.0 - a) * data[i] + a * data[i + 1]

    def end(self, t: float) -> EndPoint:
        k = np.flatnonzero(np.isclose(self.t, t, rtol=0.0, atol=1e-12))
        if len(k):
            x0 = self.trajectory.x[k[0]]
        else:
            x0 = trajectory_state(self.trajectory, self.model, np.array([t]))[0]
        return EndPoint(
            x0=np.asarray(x0, float),
            u0=self._lerp(self.trajectory.u, t),
            K=self._lerp(self.controller.K, t),
        )

    def riccati_shape(self, t: float) -> np.ndarray:
        return self._lerp(self.controller.S, t)

    def input_range(self, t_lo: float, t_hi: float) -> tuple[np.ndarray, np.ndarray]:
        """Smallest and largest ``u0`` on ``[t_lo, t_hi]`` (piecewise linear)."""
        inside = self.trajectory.u[(self.t > t_lo) & (self.t < t_hi)]
        ends = np.array([self._lerp(self.trajectory.u, t_lo), self._lerp(self.trajectory.u, t_hi)])
        values = np.concatenate([ends, inside]) if len(inside) else ends
        return values.min(axis=0), values.max(axis=0)


def input_room(nominal, t_lo, t_hi, input_min, input_max) -> np.ndarray:
    """Largest half-width of ``K xbar`` each input may use on ``[t_lo, t_hi]``."""
    lo, hi = nominal.input_range(t_lo, t_hi)
    return np.minimum(input_max - hi, lo - input_min)


def input_half_width(K: np.ndarray, M: np.ndarray) -> np.ndarray:
    """``max |K xbar|`` per input over ``xbar' M xbar <= 1``."""
    return np.sqrt(np.einsum("ri,ij,rj->r", K, np.linalg.inv(M), K))


@dataclass
class _Sweep:
    """What the sweep has certified so far: the sample times, shapes ``M`` and
    nominal end points, and per interval its diagnostics and certificate."""

    times: list
    M: list
    ends: list
    diag: dict = field(default_factory=lambda: {
        k: [] for k in ("solve_time_s", "gram_min_eig", "residual", "remainder", "slack")})
    statuses: list = field(default_factory=list)
    certificates: list = field(default_factory=list)  # (T, solution), kept for mirroring
    attempts: int = 0

    def accept(self, t_b: float, b: EndPoint, M_b, program, solution, check) -> None:
        self.M.append(M_b)
        self.certificates.append((program.T, solution))
        self.times.append(t_b)
        self.ends.append(b)
        self.statuses.append(solution.status)
        for key, value in (
            ("solve_time_s", solution.solve_time_s),
            ("gram_min_eig", check.min_gram_eig),
            ("residual", check.max_residual),
            ("remainder", program.eps),
            ("slack", check.slack),
        ):
            self.diag[key].append(value)


def fit_funnel_intervals(
    model,
    trajectory: Trajectory,
    controller: Controller,
    config,
    name: str | None = None,
    progress=None,
) -> Funnel:
    """The funnel of one trajectory, certified on every interval.

    ``config`` is a :class:`funnelkit.config.build.FunnelConfig`.  Raises
    NumericalError when an interval cannot be certified even at the smallest
    step.
    """
    name = name or trajectory.name
    where = f"funnel '{name}'"
    start_clock = time.perf_counter()
    nominal = _Nominal(model, trajectory, controller)
    knots = trajectory.t
    delta = config.max_step_change
    st = interval_structure(model.n_states, 1.0 / (1.0 + delta) ** 2, (1.0 + delta) ** 2)
    input_min = np.asarray(model.input_min, float) if config.input_limits else None
    input_max = np.asarray(model.input_max, float) if config.input_limits else None
    M0, rho0, invariant_target = _inlet_shape(model, trajectory, controller, config, where)
    chain_rows, chain_room = _chain_limits(model, config, M0)
    sweep = _Sweep([float(knots[0])], [M0], [nominal.end(knots[0])])
    knot_step = float(np.max(np.diff(knots)))
    h_min = MIN_STEP_FRACTION * float(np.min(np.diff(knots)))
    h_next = float(knots[1] - knots[0]) / 8.0
    while sweep.times[-1] < knots[-1] - 1e-12:
        t_a = sweep.times[-1]
        h = _step_length(t_a, h_next, knots)
        t_b = t_a + h
        a, b = sweep.ends[-1], nominal.end(t_b)
        room = interval_input_room(nominal, a, sweep.M[-1], t_a, t_b, (input_min, input_max),
                                   knots, where)
        rows = np.vstack([b.K, chain_rows])
        # The allowance tapers from the inlet's extent to chain_margin of it at T.
        taper = 1.0 - (1.0 - config.chain_margin) * (t_b - knots[0]) / (knots[-1] - knots[0])
        room = np.concatenate([room, taper * chain_room])
        target = _shape_target(model, nominal, config, invariant_target, b, t_b)
        program, solution, M_b, check = _certify_interval(
            model, config, st, a, b, sweep.M[-1], h, target, rows, room
        )
        sweep.attempts += 1
        if check is None or not check.verified:
            if STEP_SHRINK * h < h_min:
                raise NumericalError(
                    where,
                    f"no certificate on [{t_a:.4f}, {t_b:.4f}] s even at the smallest step "
                    f"({solution.status})",
                    hint="the funnel may grow faster than funnel.max_step_change allows: "
                    "raise it, or relax x0_des",
                )
            h_next = STEP_SHRINK * h
            continue
        sweep.accept(t_b, b, M_b, program, solution, check)
        h_next = min(STEP_GROWTH * h, knot_step)
        if progress is not None:
            progress(float(t_b / knots[-1]))
    return _swept_funnel(name, model, config, sweep, rho0, input_min, input_max, start_clock)


def _inlet_shape(model, trajectory: Trajectory, controller: Controller, config, where: str):
    """``(M_0, rho0, invariant_target)``: the inlet's shape, program (10)'s level
    (1 for the free shape) and, for the invariant inlet, the shape to keep near."""
    x0_des = np.asarray(config.x0_des, float)
    invariant_target = None
    if config.inlet == "invariant":
        x0_des, invariant = invariant_inlet(
            model, trajectory.x[0], trajectory.u[0], controller.K[0], config.shape_weights,
            config.inlet_scale, where=where, floor=config.inlet_floor,
        )
        # Half-widths measured along the invariant ellipsoid's axes: the funnel
        # is kept near the shape that the closed loop can hold.
        invariant_target = np.linalg.inv(invariant)
    if config.shape == "free":
        return x0_des, 1.0, invariant_target
    inlet = solve_inlet(controller.S[0], x0_des, where)
    return controller.S[0] / inlet.rho0, inlet.rho0, invariant_target


def _chain_limits(model, config, M0: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Rows and room of the optional chain constraint (``funnel.chain_margin > 0``):
    keep the non-cyclic coordinates inside the inlet's slice at zero cyclic
    deviation at every sample, so that every funnel can follow every other.  Off
    by default: on the plane it made mid-funnel steps infeasible for every inlet
    tried, and a wide enough yaw-rate inlet composes without it (the check is
    exact anyway)."""
    non_cyclic = np.flatnonzero(~np.asarray(model.cyclic))
    if not config.chain_margin > 0.0:  # 0 turns the constraint off
        non_cyclic = non_cyclic[:0]
    return np.eye(model.n_states)[non_cyclic], 1.0 / np.sqrt(np.diag(M0)[non_cyclic])


def _step_length(t_a: float, h_next: float, knots: np.ndarray) -> float:
    """The next interval's length: ``h_next``, cut at the next knot, and
    stretched to it rather than leave a sliver before it."""
    following = knots[knots > t_a + 1e-12][0]
    h = min(h_next, following - t_a)
    if following - (t_a + h) < 0.25 * h:
        h = following - t_a
    return h


def _refuse_missing_input_room(room, K, M, t_a: float, where: str) -> None:
    if np.any(room <= 0.0) or np.any(input_half_width(K, M) > room + 1e-9):
        raise NumericalError(
            where,
            f"the funnel at t = {t_a:.3f} s needs more input than the limits allow",
            hint="widen the input limits, raise trajectories.input_margin, or lower the "
            "controller's gains",
        )


def interval_input_room(nominal, a: EndPoint, M_a, t_a: float, t_b: float, limits, knots,
                        where: str) -> np.ndarray:
    """The room each input has on ``[t_a, t_b]`` (looking one knot step past it;
    UNLIMITED without limits); NumericalError when the funnel at ``t_a`` already
    needs more than the limits allow."""
    input_min, input_max = limits
    if input_max is None:
        return np.full(len(a.u0), UNLIMITED)
    knot_step = float(np.max(np.diff(knots)))
    room = input_room(nominal, t_a, min(t_b + knot_step, knots[-1]), input_min, input_max)
    room = np.where(np.isfinite(room), room, UNLIMITED)
    _refuse_missing_input_room(room, a.K, M_a, t_a, where)
    return room


def _shape_target(model, nominal: _Nominal, config, invariant_target, b: EndPoint, t_b: float):
    """The shape the interval's next sample is pulled towards."""
    if config.shape != "free":
        return nominal.riccati_shape(t_b)
    if invariant_target is not None:
        return invariant_target
    return model.path_weight(b.x0, np.diag(config.shape_weights))


def _certify_interval(model, config, st, a: EndPoint, b: EndPoint, M_a, h: float, target, rows,
                      room):
    """Build and solve the interval's SDP and re-check its certificate:
    ``(program, solution, M_b, check)``, ``M_b`` and ``check`` None when no
    solution was found."""
    program = build_interval(
        model,
        a,
        b,
        M_a,
        h,
        order=config.taylor_order,
        remainder=config.remainder,
        structure=st,
        margin=config.gram_margin,
        target=target,
        limit_rows=rows,
        limit_room=room,
        shape=config.shape,
    )
    solution = solve_interval(program, config.shape)
    if not solution.found:
        return program, solution, None, None
    T = program.T
    M_b = T_inv_sandwich(T, solution.Y)
    check = check_interval(
        model,
        a,
        b,
        M_a,
        M_b,
        h,
        solution,
        order=config.taylor_order,
        remainder=config.remainder,
        structure=st,
        T=T,
    )
    return program, solution, M_b, check


def chord_arrays(times, M, ends) -> tuple:
    """``(t, x0, u0, K, S, Sdot, rho)`` of a sweep's certified shapes ``M`` at
    ``times`` and their end points.  What is certified is ``M(t)``, linear between
    samples; ``S = M`` and ``rho = 1`` store exactly that (``S`` and ``rho`` both
    linear with ``S / rho = M`` would not be), and ``Sdot`` is each chord's slope."""
    t = np.array(times)
    S = np.array(M)
    rho = np.ones(len(t))
    slopes = np.diff(S, axis=0) / np.diff(t)[:, None, None]
    Sdot = np.concatenate([slopes, slopes[-1:]])
    Sdot = 0.5 * (Sdot + np.swapaxes(Sdot, 1, 2))
    x0 = np.array([e.x0 for e in ends])
    u0 = np.array([e.u0 for e in ends])
    K = np.array([e.K for e in ends])
    return t, x0, u0, K, S, Sdot, rho


def inputs_within(name, arrays, input_min, input_max) -> bool:
    """Whether the funnel of ``arrays`` (:func:`chord_arrays`) demands only inputs
    within the limits on every interval (True without limits)."""
    if input_max is None:
        return True
    lo, hi = Funnel(name, *arrays).input_range()
    return bool(np.all(lo >= input_min - 1e-9) and np.all(hi <= input_max + 1e-9))


def _swept_funnel(name, model, config, sweep: _Sweep, rho0: float, input_min, input_max,
                  start_clock: float) -> Funnel:
    """The certified samples as a :class:`Funnel`, with the sweep's diagnostics."""
    t, x0, u0, K, S, Sdot, rho = chord_arrays(sweep.times, sweep.M, sweep.ends)
    within = inputs_within(name, (t, x0, u0, K, S, Sdot, rho), input_min, input_max)
    diagnostics = {k: np.array(v) for k, v in sweep.diag.items()}
    diagnostics.update(
        solve_status=sweep.statuses,
        seconds=time.perf_counter() - start_clock,
        remainder_bound=bool(config.remainder),
        uncertainty_method=config.uncertainty_method,
        taylor_order=int(config.taylor_order),
        certificate="interval",
        shape=config.shape,
        max_step_change=float(config.max_step_change),
        sdp_attempts=int(sweep.attempts),
        inlet_rho0=float(rho0),
        certificates=sweep.certificates,
    )
    verified = bool(np.all(diagnostics["slack"] >= 0)) and within
    return Funnel(
        name=name,
        t=t,
        x0=x0,
        u0=u0,
        K=K,
        S=S,
        Sdot=Sdot,
        rho=rho,
        verified=verified,
        min_gram_eig=float(np.min(diagnostics["gram_min_eig"])),
        max_residual=float(np.max(diagnostics["residual"])),
        angular=model.angular,
        diagnostics=diagnostics,
    )


def T_inv_sandwich(T: np.ndarray, Y: np.ndarray) -> np.ndarray:
    """``M = T^-1 Y T^-1``: the shape in ``xbar`` of ``Y`` in ``zeta = T^-1 xbar``."""
    T_inv = np.linalg.inv(T)
    M = T_inv @ Y @ T_inv
    return 0.5 * (M + M.T)
