"""Benchmark: certificate routes per state count (issue 17, item 3).

Prints, per route and per number of variables, the time of one interval
program and the funnel size it gives; asserts nothing.

Routes:

- ``quadratic``: ``funnel.certificate: quadratic`` (:mod:`funnelkit.offline.quadratic`):
  the interpolated linearisation, its remainder bounded by interval jets and
  three LMIs of size ``1 + n + p + k``;
- ``sos``: the interval certificate (:mod:`funnelkit.offline.interval`):
  degree-4 Putinar certificates on the shell, Gram ``C(n+2, 2)``-square for the
  drift, the Minkowski split for the disturbance polytope's vertices;
- ``dsos``: the same program with the drift's Gram matrices only diagonally
  dominant (an LP cone instead of the PSD cone).

Systems:

1. ``quad2d`` (6 states): the ``level`` funnel of ``configs/quad2d.yaml``, whole
   funnels: ``quadratic`` built here, ``sos`` read from ``libraries/quad2d.h5``
   (``--rebuild-sos`` rebuilds it, about 70 s);
2. synthetic stable systems with cubic terms and a disturbance ball, n = 6, 12,
   15 states: one interval from the ball ``|xbar| <= 0.3`` (the same data for
   every route; the polynomial routes need no remainder, the system being
   cubic);
3. ``quad3d`` (12 states, Drake's quadrotor, hover-trimmed 2 m/s straight):
   ``quadratic`` intervals of a sweep (``--quad3d``).

    python benchmarks/bench_certificate_routes.py [--sizes 6,12,15] [--routes quadratic,sos,dsos]
        [--rebuild-sos] [--quad3d] [--samples 100] [--skip-quad2d] [--seed 0]

Timings are CPU seconds of this process (all threads), so that a loaded
machine does not inflate them.  The SOS routes at 12 and 15 states take tens
of minutes (the program's assembly and cvxpy's compilation of the dense Gram
operators before the timed re-solve); ``--routes quadratic`` is quick.  The
README's table holds the figures of one run.
"""

from __future__ import annotations

import argparse
import sys
import time
import warnings
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from funnelkit.core.polynomial import Polynomial  # noqa: E402
from funnelkit.models.base import TaylorParts  # noqa: E402
from funnelkit.models.uncertainty import UncertaintySet  # noqa: E402
from funnelkit.offline.interval import (  # noqa: E402
    EndPoint,
    IntervalSolution,
    build_interval,
    check_interval,
    interval_structure,
    solve_interval,
)
from funnelkit.offline.quadratic import (  # noqa: E402
    build_quadratic_interval,
    check_quadratic_interval,
    solve_quadratic_interval,
)
from funnelkit.offline.quadratic_sweep import shell_radii  # noqa: E402
from funnelkit.offline.sweep import T_inv_sandwich  # noqa: E402

#: The synthetic interval: the ball |xbar| <= RADIUS, a step of H s, shells of 15%.
RADIUS = 0.3
H = 0.05
STEP_CHANGE = 0.15
#: The dummy input row's room (a large room^2 made Clarabel start at 1e12).
LIMIT_ROOM = 10.0


class CubicSystem:
    """``xdot = A x + c(x) + E d``: ``A`` stable, ``c`` cubic, ``|d| <= r``.

    Enough of :class:`funnelkit.models.base.Model` for both certificate routes:
    ``dynamics`` (any ``ops``), ``taylor_parts`` (exact: the system is a
    polynomial), ``interval_disturbance`` (0: nothing is left out, nothing moves
    in time) and the uncertainty set.  One dummy input (no effect) keeps the
    programs' input rows.
    """

    name = "cubic"

    def __init__(self, n: int, p: int, rng: np.random.Generator, radius: float = 0.5):
        Q, _ = np.linalg.qr(rng.normal(size=(n, n)))
        self.A = Q @ np.diag(-rng.uniform(0.5, 2.0, n)) @ Q.T + 0.5 * rng.normal(size=(n, n)) / n
        self.A -= max(0.0, np.linalg.eigvals(self.A).real.max() + 0.3) * np.eye(n)
        self.cubic = [(i, (i + 1) % n, (i + 2) % n, float(rng.normal())) for i in range(n)]
        self.E = np.zeros((n, p))
        self.E[n - p:, :] = np.eye(p)
        self.n_states, self.n_inputs = n, 1
        kind = "ball" if p == 3 else "disc"
        self.uncertainty = UncertaintySet(names=(), lower=(), nominal_values=(), upper=(),
                                          disturbance=kind, radius=radius, polygon_vertices=6)

    def nominal_theta(self):
        return self.uncertainty.nominal

    def uncertainty_parts(self, extra=0.0):
        return self.uncertainty.parts(extra)

    def interval_disturbance(self, *args) -> float:
        return 0.0

    def dynamics(self, x, u, theta, ops=np):
        n = self.n_states
        out = []
        for i in range(n):
            row = x[i] * x[i] * x[i] * -0.3
            for j in range(n):
                row = row + x[j] * float(self.A[i, j])
            for k in range(self.E.shape[1]):
                if self.E[i, k]:
                    row = row + theta[k]
            out.append(row)
        for i, j, k, c in self.cubic:
            out[i] = out[i] + x[j] * x[j] * x[k] * (0.2 * c)
        return out

    def taylor_parts(self, x0, order):
        n, p = self.n_states, self.E.shape[1]
        xs = [Polynomial.variable(k, n) for k in range(n)]
        F = self.dynamics(xs, None, [0.0] * p)
        F = [f if isinstance(f, Polynomial) else Polynomial.constant(float(f), n) for f in F]
        zero = Polynomial.constant(0.0, n)
        B = [[zero] for _ in range(n)]
        G = [[Polynomial.constant(float(self.E[i, k]), n) for k in range(p)] for i in range(n)]
        return TaylorParts(F=F, B=B, G=G)


def synthetic_interval(system: CubicSystem):
    n = system.n_states
    end = EndPoint(np.zeros(n), np.zeros(1), np.zeros((1, n)))
    M_a = np.eye(n) / RADIUS**2
    return end, end, M_a


def half_widths(M: np.ndarray) -> np.ndarray:
    return np.sqrt(np.diag(np.linalg.inv(M)))


def run_quadratic(system, rows) -> tuple[float, float, bool, str]:
    a, b, M_a = synthetic_interval(system)
    r_in, r_out = shell_radii(STEP_CHANGE)
    program = build_quadratic_interval(
        system, a, b, M_a, H, r_in=r_in, r_out=r_out, margin=0.0, target=np.eye(system.n_states),
        limit_rows=rows, limit_room=np.array([LIMIT_ROOM]), shape="free")
    solve_quadratic_interval(program, "free")  # compile once
    start = time.process_time()
    solution = solve_quadratic_interval(program, "free")
    seconds = time.process_time() - start
    if not solution.found:
        return seconds, np.nan, False, solution.status
    M_b = T_inv_sandwich(program.T, solution.Y)
    check = check_quadratic_interval(system, a, b, M_a, M_b, H, solution.multipliers,
                                     r_in=r_in, r_out=r_out)
    return seconds, float(np.max(half_widths(M_b))), check.verified, solution.status


def run_sos(system, rows, cone: str) -> tuple[float, float, bool, str, float]:
    a, b, M_a = synthetic_interval(system)
    n = system.n_states
    r_in, r_out = shell_radii(STEP_CHANGE)
    start = time.process_time()
    st = interval_structure(n, r_in, r_out)
    program = build_interval(system, a, b, M_a, H, order=3, remainder=True, structure=st,
                             margin=1e-6, target=np.eye(n), limit_rows=rows,
                             limit_room=np.array([LIMIT_ROOM]), shape="free")
    assembly = time.process_time() - start
    if cone == "psd":
        solve_interval(program, "free")  # compile once
        start = time.process_time()
        solution = solve_interval(program, "free")
        seconds = time.process_time() - start
        if not solution.found:
            return seconds, np.nan, False, solution.status, assembly
        M_b = T_inv_sandwich(program.T, solution.Y)
        check = check_interval(system, a, b, M_a, M_b, H, solution, order=3, remainder=True,
                               structure=st, T=program.T)
        return seconds, float(np.max(half_widths(M_b))), check.verified, solution.status, assembly
    return (*solve_dsos(program, system, a, b, M_a), assembly)


def solve_dsos(program, system, a, b, M_a) -> tuple[float, float, bool, str]:
    """The interval program with each drift Gram matrix diagonally dominant (an
    LP cone; the small disturbance Gram blocks and shell multipliers stay PSD).
    A DD matrix is PSD, so a solution is a valid (more conservative) certificate."""
    import cvxpy as cp
    import scipy.sparse as sp

    st = program.structure
    n = st.n
    Y = cp.Variable((n, n), symmetric=True)
    y = cp.vec(Y, order="C")
    lam = cp.Variable((3, st.split_embed.shape[1]))
    constraints = [Y >> (1 + 1e-6) / st.r_out * np.eye(n), Y << (1 - 1e-6) / st.r_in * np.eye(n)]
    blocks = [[None] * program.L.shape[1] for _ in range(3)]
    for j in range(3):
        for k in range(program.L.shape[1]):
            kind = st.kinds[program.kinds[k]]
            rows = kind.rows
            mg, ms = kind.sizes
            if program.kinds[k] == "full":
                G = cp.Variable((mg, mg), symmetric=True)
                off = cp.Variable((mg, mg), symmetric=True)
                constraints += [off >= cp.abs(G - cp.diag(cp.diag(G))),
                                cp.diag(G) >= cp.sum(off, axis=1) - cp.diag(off) + 1e-6]
            else:
                G = cp.Variable((mg, mg), PSD=True)
            s_in, s_out = cp.Variable((ms, ms), PSD=True), cp.Variable((ms, ms), PSD=True)
            blocks[j][k] = (G, s_in, s_out)
            B = program.L[j, k][rows] @ y + program.c[j, k][rows]
            if program.signs[k]:
                B = B + float(program.signs[k]) * (st.split_embed[rows] @ lam[j])
            gram = (sp.csr_matrix(kind.P[rows]) @ cp.vec(G, order="C")
                    + kind.S_in[rows] @ cp.vec(s_in, order="C")
                    + kind.S_out[rows] @ cp.vec(s_out, order="C"))
            constraints.append(gram + B == 0)
    Z = cp.Variable((n, n), symmetric=True)
    constraints.append(cp.bmat([[Y, program.target], [program.target.T, Z]]) >> 0)
    problem = cp.Problem(cp.Minimize(cp.trace(Z)), constraints)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            problem.solve(solver=cp.CLARABEL)  # compile (and solve) once
            start = time.process_time()
            problem.solve(solver=cp.CLARABEL)
        except cp.error.SolverError:
            return np.nan, np.nan, False, "solver_error"
    seconds = time.process_time() - start
    if Y.value is None:
        return seconds, np.nan, False, str(problem.status)
    M_b = T_inv_sandwich(program.T, 0.5 * (Y.value + Y.value.T))
    solution = IntervalSolution(str(problem.status), 0.5 * (Y.value + Y.value.T),
                                tuple(tuple(tuple(v.value for v in block) for block in row)
                                      for row in blocks), np.array(lam.value), seconds)
    check = check_interval(system, a, b, M_a, M_b, H, solution, order=3, remainder=True,
                           structure=st, T=program.T)
    return seconds, float(np.max(half_widths(M_b))), check.verified, str(problem.status)


def synthetic_figures(sizes, routes, seed: int) -> None:
    print(f"synthetic cubic systems, one interval from |xbar| <= {RADIUS} (h = {H} s, shells "
          f"{STEP_CHANGE:.0%}); half-width = the largest of the next sample's; seconds are\n"
          "CPU seconds of this process (all threads) for a re-solve after one compile, and for\n"
          "the SOS routes' numpy assembly of the program")
    print(f"  {'n':>3s} {'p':>2s}  {'route':<10s} {'LMI / Gram':<22s} {'solve cpu':>9s} "
          f"{'assembly s':>10s} {'half-width':>10s}  re-checked  status")
    for n in sizes:
        rng = np.random.default_rng(seed + n)
        p = 2 if n < 12 else 3
        system = CubicSystem(n, p, rng)
        rows = np.zeros((1, n))
        for route in routes:
            assembly = 0.0
            if route == "quadratic":
                seconds, width, ok, status = run_quadratic(system, rows)
                size = f"3 x {1 + n + p + n}^2"
            else:
                seconds, width, ok, status, assembly = run_sos(system, rows,
                                                               "psd" if route == "sos" else "dd")
                g = (n + 1) * (n + 2) // 2
                size = f"3 x {g}^2 ({'PSD' if route == 'sos' else 'DD'}) + small"
            print(f"  {n:3d} {p:2d}  {route:<10s} {size:<22s} {seconds:9.3f} {assembly:10.1f} "
                  f"{width:10.4f}  {str(ok):<10s}  {status}", flush=True)


def quad2d_figures(rebuild_sos: bool) -> None:
    from funnelkit.config.build import make_model, parse_config
    from funnelkit.library.io import read_library
    from funnelkit.offline.build import funnel_time_grid
    from funnelkit.offline.quadratic_sweep import fit_funnel_quadratic
    from funnelkit.offline.riccati import solve_riccati
    from funnelkit.offline.sweep import fit_funnel_intervals
    from funnelkit.offline.trajectory import optimize_trajectory

    config = parse_config((ROOT / "configs" / "quad2d.yaml").read_text())
    model = make_model(config)
    spec = config.trajectories.library[0]
    trajectory = funnel_time_grid(model, optimize_trajectory(model, spec, config.trajectories),
                                  config.funnel)
    controller = solve_riccati(model, trajectory, config.controller)
    cpu = {}
    start = time.process_time()
    funnels = {"quadratic": fit_funnel_quadratic(model, trajectory, controller, config.funnel,
                                                 name=spec.name)}
    cpu["quadratic"] = time.process_time() - start
    if rebuild_sos:
        start = time.process_time()
        funnels["sos"] = fit_funnel_intervals(model, trajectory, controller, config.funnel,
                                              name=spec.name)
        cpu["sos"] = time.process_time() - start
    else:
        funnels["sos (stored)"] = read_library(ROOT / "libraries" / "quad2d.h5").funnel(spec.name)
    print(f"quad2d (6 states, p = 2), funnel '{spec.name}' of configs/quad2d.yaml, whole funnels")
    print("  (wall s per interval: the solves' mean; CPU s: the whole sweep over its SDPs, "
          "where it was run here)")
    print(f"  {'route':<13s} {'intervals':>9s} {'SDPs':>5s} {'wall s/int':>10s} "
          f"{'cpu s/SDP':>9s} {'funnel s':>8s}  verified  outlet half-widths "
          f"({', '.join(model.state_names)})")
    for route, f in funnels.items():
        d = f.diagnostics
        solves = np.asarray(d["solve_time_s"], float)
        sdps = int(d.get("sdp_attempts", 0))
        per_sdp = cpu[route] / sdps if route in cpu else np.nan
        print(f"  {route:<13s} {len(f.t) - 1:9d} {sdps:5d} {np.mean(solves):10.3f} "
              f"{per_sdp:9.3f} {float(d['seconds']):8.1f}  {str(f.verified):<8s}  "
              + " ".join(f"{w:.3f}" for w in f.half_widths(len(f.t) - 1)))


def trim_trajectory(model, speed: float, duration: float, samples: int):
    """Level flight along +x at ``speed`` (m/s), hover-trimmed (exact: no drag)."""
    from funnelkit.library.types import Trajectory

    t = np.linspace(0.0, duration, samples)
    x = np.zeros((samples, model.n_states))
    x[:, 0], x[:, 6] = speed * t, speed
    u = np.tile(model.input_reference(), (samples, 1))
    return Trajectory("straight", t, x, u, cost=0.0, max_defect=0.0)


def regular_invariant_inlet(model, x0, u0, K, weights, scale: float, floor: float):
    """:func:`funnelkit.offline.inlet.invariant_inlet` with ``floor * I`` added to the
    disturbance directions: the quadrotor's yaw is not reached by ``d``, so the
    plain invariant ellipsoid is flat there."""
    import cvxpy as cp

    from funnelkit.offline.inlet import INVARIANT_ALPHAS, disturbance_matrix

    n = model.n_states
    A, B, _ = model.linearize(x0, u0)
    Acl = A - B @ K
    E = np.hstack([disturbance_matrix(model, x0), floor * np.eye(n)])
    W, best = np.diag(weights), None
    for alpha in INVARIANT_ALPHAS:
        X = cp.Variable((n, n), symmetric=True)
        lmi = Acl @ X + X @ Acl.T + alpha * X + E @ E.T / alpha
        problem = cp.Problem(cp.Minimize(cp.trace(W @ X)), [X >> 1e-9 * np.eye(n), lmi << 0])
        try:
            problem.solve(solver=cp.CLARABEL)
        except cp.error.SolverError:
            continue
        if problem.status == "optimal" and (best is None or problem.value < best[0]):
            best = (problem.value, 0.5 * (X.value + X.value.T))
    P = np.linalg.inv(scale**2 * best[1])
    return 0.5 * (P + P.T)


def quad3d_figures(samples: int) -> None:
    import dataclasses

    from funnelkit.config.build import make_model, parse_config
    from funnelkit.offline.quadratic_sweep import fit_funnel_quadratic
    from funnelkit.offline.riccati import solve_riccati
    from funnelkit.offline.verify import verify_funnel

    config = parse_config((ROOT / "benchmarks" / "quad3d_straight.yaml").read_text())
    model = make_model(config)
    trajectory = trim_trajectory(model, 2.0, 2.0, 21)
    start = time.perf_counter()
    controller = solve_riccati(model, trajectory, config.controller)
    P = regular_invariant_inlet(model, trajectory.x[0], trajectory.u[0], controller.K[0],
                                config.funnel.shape_weights, 1.5, 0.003)
    funnel_config = dataclasses.replace(config.funnel, x0_des=P, inlet="box")
    cpu = time.process_time()
    funnel = fit_funnel_quadratic(model, trajectory, controller, funnel_config)
    cpu = time.process_time() - cpu
    wall = time.perf_counter() - start
    d = funnel.diagnostics
    print(f"quad3d (12 states, p = 3, |d| <= {model.disturbance_radius} m/s^2), straight 2 m/s, "
          f"hover-trimmed, {trajectory.t[-1]:.1f} s: verified {funnel.verified}, "
          f"{len(funnel.t) - 1} intervals, {d['sdp_attempts']} SDPs")
    print(f"  build {wall:.0f} s wall (controller and inlet included), funnel {cpu:.0f} s CPU; "
          f"per interval {np.mean(d['solve_time_s']):.2f} s wall; largest remainder bound "
          f"{np.max(d['remainder']):.3f}")
    for label, k in (("inlet ", 0), ("outlet", len(funnel.t) - 1)):
        print(f"  {label} half-widths " + " ".join(
            f"{name} {w:.3f}" for name, w in zip(model.state_names, funnel.half_widths(k))))
    lo, hi = funnel.input_range()
    print(f"  inputs inside the funnel in [{lo.min():.3f}, {hi.max():.3f}] "
          f"(limits [{model.input_min.min():.1f}, {model.input_max.max():.1f}])")
    check = verify_funnel(funnel, model, samples=samples, seed=0)
    print(f"  Monte Carlo, true dynamics, inputs clipped: {check.samples} samples, "
          f"{check.escapes} escapes, max V/rho {check.max_ratio:.3f}, "
          f"{check.saturated_steps} saturated steps")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", default="6,12,15")
    parser.add_argument("--routes", default="quadratic,sos,dsos")
    parser.add_argument("--rebuild-sos", action="store_true")
    parser.add_argument("--skip-quad2d", action="store_true")
    parser.add_argument("--quad3d", action="store_true")
    parser.add_argument("--samples", type=int, default=100, help="quad3d Monte Carlo samples")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    warnings.simplefilter("ignore")
    if not args.skip_quad2d:
        quad2d_figures(args.rebuild_sos)
    synthetic_figures([int(s) for s in args.sizes.split(",")], args.routes.split(","), args.seed)
    if args.quad3d:
        quad3d_figures(args.samples)


if __name__ == "__main__":
    main()
