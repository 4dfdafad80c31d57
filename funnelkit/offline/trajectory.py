"""Nominal trajectories by direct collocation (paper, section 5).

Each library trajectory minimises ``J = integral of (1 + R |u - u_ref|^2) dt``
over a free final time ``T`` subject to the nominal dynamics, the boundary
states, the input limits and bounds on named states (the plane's yaw rate);
``u_ref`` is the model's :meth:`~funnelkit.models.base.Model.input_reference`
(zero for the plane, hover thrust for the quadrotor).  The transcription is Hermite-Simpson on
``N`` uniform knots with the input *piecewise linear* between knots (the
midpoint input is the mean of its neighbours), so the stored knot values
describe the input completely: :func:`trajectory_input` interpolates linearly
and :func:`trajectory_state` is the cubic Hermite interpolant that the
collocation itself implies.

The problem is assembled as plain data (:func:`build_collocation`); the
defects and cost are written once for ``ops=numpy`` or ``ops=casadi``
(:func:`hermite_simpson_defects`, :func:`collocation_cost`); every CasADi call
sits in :func:`_solve_collocation`; and the answer is re-checked in numpy
(:func:`check_collocation`) before a :class:`Trajectory` is returned.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np
from scipy.interpolate import CubicHermiteSpline

from funnelkit.config.build import TrajectoryConfig, TrajectorySpec
from funnelkit.core.errors import NumericalError
from funnelkit.library.types import Trajectory
from funnelkit.models.base import Model

#: Slack allowed on the input, yaw-rate, duration and boundary constraints
#: when the solution is re-checked (IPOPT's own constraint tolerance is 1e-8).
BOUND_TOL = 1e-6
#: IPOPT settings: convergence tolerance and iteration cap (an infeasible
#: problem is declared after at most this many iterations).
IPOPT_TOL = 1e-10
IPOPT_MAX_ITER = 500
#: IPOPT statuses accepted as converged; the numpy re-check decides the rest.
ACCEPTED_STATUSES = ("Solve_Succeeded", "Solved_To_Acceptable_Level")


@dataclass(frozen=True)
class CollocationProblem:
    """Everything the solver needs, as plain numbers (SI units: m, s, rad)."""

    name: str
    n_knots: int
    start: np.ndarray  # (n,)
    end: np.ndarray  # (n,)
    theta: np.ndarray  # nominal uncertainty
    R: float  # input weight in J (1/input unit^2)
    input_min: np.ndarray  # (m,) the planning limits on u
    input_max: np.ndarray  # (m,)
    bounded_states: tuple[int, ...]  # indices k with |x_k| <= state_bound
    state_bound: tuple[float, ...]
    duration_bounds: tuple[float, float]  # s
    x_guess: np.ndarray  # (N, n)
    u_guess: np.ndarray  # (N, m)
    T_guess: float  # s
    u_ref: np.ndarray = None  # (m,) the input the cost measures deviations from
    state_names: tuple[str, ...] = ()
    input_rate_weight: float = 0.0  # weight of integral |du/dt|^2 dt (s/input unit^2)
    trim_end_inputs: bool = False  # u at both ends fixed to u_ref (steady flight in and out)


@dataclass(frozen=True)
class CollocationSolution:
    """The raw solver answer with its status and wall time (s)."""

    x: np.ndarray  # (N, n)
    u: np.ndarray  # (N, m)
    T: float
    status: str
    converged: bool
    iterations: int
    solve_time: float


def build_collocation(
    model: Model, spec: TrajectorySpec, config: TrajectoryConfig
) -> CollocationProblem:
    """Assemble the collocation problem for one library entry (no solver involved).

    The initial guess interpolates the states on a straight line and takes
    ``T`` = chord length / nominal speed, clipped to ``duration_bounds``; the
    chord is measured over the model's position axes, however many.
    """
    start = np.asarray(config.start, dtype=float)
    end = np.asarray(spec.end, dtype=float)
    N = config.samples
    theta = np.asarray(model.nominal_theta(), dtype=float)
    speed = float(model.guess_speed(start, end))
    # Any number of position axes; np.hypot.reduce of two is np.hypot itself,
    # so the 2-D libraries are unchanged to the bit.
    axes = list(model.position)
    chord = float(np.hypot.reduce(end[axes] - start[axes]))
    lo, hi = config.duration_bounds
    T_guess = float(np.clip(chord / speed, lo, hi))
    s = np.linspace(0.0, 1.0, N)[:, None]
    planning = config.planning_limits
    u_ref = np.clip(np.asarray(model.input_reference(), float), *planning)
    names = sorted(config.state_bounds)
    return CollocationProblem(
        name=spec.name,
        n_knots=N,
        start=start,
        end=end,
        theta=theta,
        R=float(config.R),
        input_min=planning[0],
        input_max=planning[1],
        bounded_states=tuple(model.state_names.index(k) for k in names),
        state_bound=tuple(float(config.state_bounds[k]) for k in names),
        duration_bounds=(float(lo), float(hi)),
        x_guess=(1.0 - s) * start + s * end,
        u_guess=np.tile(u_ref, (N, 1)),
        T_guess=T_guess,
        u_ref=u_ref,
        state_names=tuple(model.state_names),
        input_rate_weight=float(config.input_rate_weight),
        trim_end_inputs=bool(config.trim_end_inputs),
    )


def _column(parts, ops):
    return np.array(parts, dtype=float) if ops is np else ops.vertcat(*parts)


def hermite_simpson_defects(model: Model, x, u, T, theta, ops=np) -> list:
    """Hermite-Simpson defects of knot states ``x[k]`` and inputs ``u[k]``.

    ``x[k]``, ``u[k]`` are indexable vectors (numpy rows or CasADi columns);
    returns one defect vector per interval (state units).  With ops=numpy the
    defects are arrays, with ops=casadi expressions.
    """
    N = len(x)
    h = T / (N - 1)
    f = [_column(model.dynamics(x[k], u[k], theta, ops=ops), ops) for k in range(N)]
    defects = []
    for k in range(N - 1):
        x_c = 0.5 * (x[k] + x[k + 1]) + h / 8.0 * (f[k] - f[k + 1])
        u_c = 0.5 * (u[k] + u[k + 1])
        f_c = _column(model.dynamics(x_c, u_c, theta, ops=ops), ops)
        defects.append(x[k + 1] - x[k] - h / 6.0 * (f[k] + 4.0 * f_c + f[k + 1]))
    return defects


def collocation_cost(u, T, R: float, u_ref=None, rate_weight: float = 0.0):
    """``J = T + R * integral of |u - u_ref|^2 dt`` (s) by Simpson's rule, which is
    exact for the piecewise-linear input, plus ``rate_weight * integral |du/dt|^2 dt``
    (exact too: ``du/dt`` is constant on each interval) when ``rate_weight > 0``.
    ``u[k]`` are numpy rows or CasADi columns."""
    N, m = len(u), u[0].shape[0]
    h = T / (N - 1)
    ref = np.zeros(m) if u_ref is None else np.asarray(u_ref, float)
    energy = 0.0
    for k in range(N - 1):
        for j in range(m):
            a, b = u[k][j] - ref[j], u[k + 1][j] - ref[j]
            energy = energy + h / 6.0 * (a**2 + (a + b) ** 2 + b**2)
    cost = T + R * energy
    if rate_weight > 0.0:  # a separate term, so the cost without it is unchanged to the bit
        roughness = 0.0
        for k in range(N - 1):
            for j in range(m):
                roughness = roughness + (u[k + 1][j] - u[k][j]) ** 2 / h
        cost = cost + rate_weight * roughness
    return cost


def _solve_collocation(model: Model, problem: CollocationProblem) -> CollocationSolution:
    """The thin CasADi/IPOPT adapter: the only function here that calls CasADi."""
    import casadi

    N, n, m = problem.n_knots, len(problem.start), problem.u_guess.shape[1]
    opti = casadi.Opti()
    X = opti.variable(n, N)
    U = opti.variable(m, N)
    T = opti.variable()
    xs = [X[:, k] for k in range(N)]
    us = [U[:, k] for k in range(N)]
    theta = [float(v) for v in problem.theta]
    for defect in hermite_simpson_defects(model, xs, us, T, theta, ops=casadi):
        opti.subject_to(defect == 0)
    opti.subject_to(X[:, 0] == problem.start)
    opti.subject_to(X[:, -1] == problem.end)
    if problem.trim_end_inputs:
        opti.subject_to(U[:, 0] == problem.u_ref)
        opti.subject_to(U[:, -1] == problem.u_ref)
    for j in range(m):
        opti.subject_to(opti.bounded(problem.input_min[j], U[j, :], problem.input_max[j]))
    for i, bound in zip(problem.bounded_states, problem.state_bound):
        opti.subject_to(opti.bounded(-bound, X[i, :], bound))
    opti.subject_to(opti.bounded(problem.duration_bounds[0], T, problem.duration_bounds[1]))
    opti.minimize(collocation_cost(us, T, problem.R, problem.u_ref, problem.input_rate_weight))
    opti.set_initial(X, problem.x_guess.T)
    opti.set_initial(U, problem.u_guess.T)
    opti.set_initial(T, problem.T_guess)
    opti.solver(
        "ipopt",
        {"print_time": False},
        {"print_level": 0, "sb": "yes", "tol": IPOPT_TOL, "max_iter": IPOPT_MAX_ITER},
    )
    started = time.perf_counter()
    try:
        sol = opti.solve()
    except RuntimeError:
        # A failed solve raises; its last iterate is still there for the report.
        sol = opti.debug
    elapsed = time.perf_counter() - started
    stats = opti.stats()
    status = str(stats.get("return_status", "unknown"))
    x = np.asarray(sol.value(X), dtype=float).reshape(n, N).T
    u = np.asarray(sol.value(U), dtype=float).reshape(m, N).T
    return CollocationSolution(
        x=x,
        u=u,
        T=float(sol.value(T)),
        status=status,
        converged=bool(stats.get("success", False)) and status in ACCEPTED_STATUSES,
        iterations=int(stats.get("iter_count", -1)),
        solve_time=elapsed,
    )


def check_collocation(
    model: Model, problem: CollocationProblem, solution: CollocationSolution, defect_tol: float
) -> tuple[float, list[str]]:
    """Re-check a solution in numpy; returns ``(max_defect, problems)``.

    ``problems`` is empty when the defects are within ``defect_tol`` and every
    bound and boundary condition holds to within :data:`BOUND_TOL`.
    """
    x, u, T = solution.x, solution.u, solution.T
    problems = []
    if not (np.all(np.isfinite(x)) and np.all(np.isfinite(u)) and math.isfinite(T)):
        return math.inf, ["the solution is not finite"]
    defects = hermite_simpson_defects(model, list(x), list(u), T, problem.theta)
    max_defect = float(np.max(np.abs(defects)))
    if max_defect > defect_tol:
        problems.append(f"largest collocation defect {max_defect:.3g} > defect_tol {defect_tol:g}")
    lo, hi = problem.duration_bounds
    if not lo - BOUND_TOL <= T <= hi + BOUND_TOL:
        problems.append(f"duration {T:.4g} s outside [{lo:g}, {hi:g}] s")
    for j in range(u.shape[1]):
        lo, hi = float(np.min(u[:, j])), float(np.max(u[:, j]))
        if lo < problem.input_min[j] - BOUND_TOL or hi > problem.input_max[j] + BOUND_TOL:
            problems.append(f"input {j} reaches [{lo:.4g}, {hi:.4g}], outside the limits "
                            f"[{problem.input_min[j]:g}, {problem.input_max[j]:g}]")
    for i, bound in zip(problem.bounded_states, problem.state_bound):
        rate_max = float(np.max(np.abs(x[:, i])))
        if rate_max > bound + BOUND_TOL:
            name = problem.state_names[i] if problem.state_names else str(i)
            problems.append(f"|{name}| reaches {rate_max:.4g} > its bound {bound:g}")
    ends = [("start state", x[0], problem.start), ("end state", x[-1], problem.end)]
    if problem.trim_end_inputs:
        ends += [("start input", u[0], problem.u_ref), ("end input", u[-1], problem.u_ref)]
    for label, value, want in ends:
        miss = float(np.max(np.abs(value - want)))
        if miss > BOUND_TOL:
            problems.append(f"{label} misses its target by {miss:.3g}")
    return max_defect, problems


def optimize_trajectory(model: Model, spec: TrajectorySpec, config: TrajectoryConfig) -> Trajectory:
    """Solve, re-check and return the trajectory ``spec`` (t in s, x, u in model units).

    Raises NumericalError naming the trajectory when IPOPT does not converge
    or the numpy re-check fails.
    """
    problem = build_collocation(model, spec, config)
    solution = _solve_collocation(model, problem)
    where = f"trajectory '{spec.name}'"
    if not solution.converged:
        raise NumericalError(
            where,
            f"IPOPT did not converge (status {solution.status} "
            f"after {solution.iterations} iterations)",
            hint="the end state may be unreachable: widen trajectories.duration_bounds, "
            "relax the input limits or state_bounds, or move the end state",
        )
    max_defect, problems = check_collocation(model, problem, solution, config.defect_tol)
    if problems:
        raise NumericalError(
            where,
            "solution fails its check: " + "; ".join(problems),
            hint="increase trajectories.samples, or relax the bounds or duration_bounds",
        )
    t = np.linspace(0.0, solution.T, problem.n_knots)
    cost = float(collocation_cost(list(solution.u), solution.T, problem.R, problem.u_ref,
                                  problem.input_rate_weight))
    return Trajectory(spec.name, t, solution.x, solution.u, cost=cost, max_defect=max_defect)


def trajectory_spline(traj: Trajectory, model: Model) -> CubicHermiteSpline:
    """Cubic Hermite interpolant of the state with knot slopes ``f(x_k, u_k, nominal)``.

    On each interval this is exactly the cubic that Hermite-Simpson collocation
    assumes.  Evaluate it with ``spline(t)`` (t in s).
    """
    theta = model.nominal_theta()
    slopes = np.array([model.dynamics(x, u, theta) for x, u in zip(traj.x, traj.u)], dtype=float)
    return CubicHermiteSpline(traj.t, traj.x, slopes)


def trajectory_state(traj: Trajectory, model: Model, t) -> np.ndarray:
    """Nominal state at time(s) ``t`` (s): shape (n,) for a scalar, (len(t), n) for an array.

    Times outside ``[t_0, t_N]`` are clipped to the ends.
    """
    times = np.clip(np.asarray(t, dtype=float), traj.t[0], traj.t[-1])
    return trajectory_spline(traj, model)(times)


def trajectory_input(traj: Trajectory, t) -> np.ndarray:
    """Nominal input at time(s) ``t`` (s), linear between knots (as in the collocation).

    Shape (m,) for a scalar, (len(t), m) for an array; clipped to the ends.
    """
    times = np.asarray(t, dtype=float)
    columns = [np.interp(times, traj.t, traj.u[:, j]) for j in range(traj.u.shape[1])]
    return np.stack(columns, axis=-1)
