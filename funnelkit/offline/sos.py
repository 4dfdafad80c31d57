"""One step of the forward sweep as an SOS program, its solver adapter and the
post-solve certificate check.

With ``rho_i`` fixed, sample ``t_i`` of program (3) asks, for each vertex
``theta_k`` of the uncertainty polytope, for a free multiplier ``L_k`` and a
Gram matrix ``G_k >= 0`` with

    s - Vdot_k(zeta)/rho_i - L_k(zeta) (|zeta|^2 - 1) = m(zeta)' G_k m(zeta),

in the scaled variable of :mod:`closed_loop` (``V = rho_i |zeta|^2``), where
``s = rhodot(t_i) / rho_i`` and ``rho_{i+1} = rho_i (1 + h s)``.  Minimising
``s`` is a convex SDP.  Assembly (:func:`build_step`) is pure numpy; the one
place that calls cvxpy/Clarabel is :class:`StepSolver`.
"""

from __future__ import annotations

import time
import warnings
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from funnelkit.core.polynomial import (
    MonomialBasis,
    Polynomial,
    gram_matrix_operator,
    multiplier_operator,
)
from funnelkit.core.polynomial import residual_gram as polynomial_residual_gram

#: Smallest accepted (Gram eigenvalue - residual bound) for a certificate.
CERTIFICATE_TOL = 0.0
#: rho may shrink by at most this fraction per step (keeps rho positive).
MAX_SHRINK = 0.999


@dataclass(frozen=True)
class StepStructure:
    """Solver-independent matrices of a step program for given sizes."""

    n_vars: int
    half_degree: int
    multiplier_degree: int
    P: np.ndarray  # coeffs(m' G m) = P @ G.ravel()
    ML: np.ndarray  # coeffs(L (|z|^2 - 1)) = ML @ l
    constant_index: int

    @property
    def n_monomials(self) -> int:
        return int(round(np.sqrt(self.P.shape[1])))

    @property
    def basis(self) -> MonomialBasis:
        return MonomialBasis(self.n_vars, 2 * self.half_degree)


@lru_cache(maxsize=None)
def step_structure(n_vars: int, half_degree: int, multiplier_degree: int) -> StepStructure:
    basis = MonomialBasis(n_vars, 2 * half_degree)
    sphere = Polynomial.quadratic_form(np.eye(n_vars)) - 1.0
    return StepStructure(
        n_vars=n_vars,
        half_degree=half_degree,
        multiplier_degree=multiplier_degree,
        P=gram_matrix_operator(n_vars, half_degree),
        ML=multiplier_operator(sphere, multiplier_degree, basis),
        constant_index=basis.index[(0,) * n_vars],
    )


@dataclass(frozen=True)
class StepProgram:
    """The data of one step: ``vdots[k]`` are the coefficients of ``Vdot_k / rho_i``."""

    structure: StepStructure
    vdots: np.ndarray  # (k, n_coeffs)
    h: float
    margin: float


def build_step(structure: StepStructure, vdot_polys, h: float, margin: float) -> StepProgram:
    basis = structure.basis
    vdots = np.array([p.to_vector(basis) for p in vdot_polys])
    return StepProgram(structure=structure, vdots=vdots, h=float(h), margin=float(margin))


@dataclass(frozen=True)
class StepSolution:
    status: str
    s: float
    grams: np.ndarray  # (k, m, m)
    multipliers: np.ndarray  # (k, n_L)
    solve_time_s: float

    @property
    def found(self) -> bool:
        return self.status in ("optimal", "optimal_inaccurate") and np.isfinite(self.s)


@dataclass(frozen=True)
class CertificateCheck:
    """What the returned solution proves, recomputed from it in numpy."""

    min_gram_eig: float  # smallest eigenvalue over the Gram matrices
    max_residual: float  # largest coefficient-matching residual
    slack: float  # min over k of (eig_min(G_k) - ||R_k||_2); >= 0 proves the step
    verified: bool


def residual_gram(structure: StepStructure, residual: np.ndarray) -> np.ndarray:
    """See :func:`funnelkit.core.polynomial.residual_gram`."""
    return polynomial_residual_gram(structure.n_vars, structure.half_degree, residual)


def check_step(program: StepProgram, solution: StepSolution) -> CertificateCheck:
    st = program.structure
    e0 = np.zeros(st.P.shape[0])
    e0[st.constant_index] = 1.0
    min_eig = np.inf
    max_res = 0.0
    slack = np.inf
    for G, l, vdot in zip(solution.grams, solution.multipliers, program.vdots):
        G = 0.5 * (G + G.T)
        # s - vdot - L q - m'Gm must vanish coefficient by coefficient.
        residual = solution.s * e0 - vdot - st.ML @ l - st.P @ G.ravel()
        eig = float(np.linalg.eigvalsh(G)[0])
        bound = float(np.linalg.norm(residual_gram(st, residual), 2))
        min_eig = min(min_eig, eig)
        max_res = max(max_res, float(np.max(np.abs(residual))))
        slack = min(slack, eig - bound)
    verified = bool(solution.found and np.isfinite(slack) and slack >= CERTIFICATE_TOL)
    return CertificateCheck(
        min_gram_eig=min_eig, max_residual=max_res, slack=slack, verified=verified
    )


class StepSolver:
    """cvxpy + Clarabel adapter, compiled once per problem size and reused.

    The problem data that change between samples enter only through the
    right-hand side (a cvxpy Parameter), so re-solving skips canonicalisation.
    """

    def __init__(self, structure: StepStructure, n_vertices: int):
        import cvxpy as cp

        self.structure = structure
        m = structure.n_monomials
        n_coeff, n_L = structure.ML.shape
        self.s = cp.Variable()
        self.H = [cp.Variable((m, m), PSD=True) for _ in range(n_vertices)]
        self.L = [cp.Variable(n_L) for _ in range(n_vertices)]
        self.rhs = [cp.Parameter(n_coeff) for _ in range(n_vertices)]
        self.s_min = cp.Parameter()
        e0 = np.zeros(n_coeff)
        e0[structure.constant_index] = 1.0
        constraints = [self.s >= self.s_min]
        for H, L, rhs in zip(self.H, self.L, self.rhs):
            constraints.append(
                structure.P @ cp.vec(H, order="C") + structure.ML @ L - e0 * self.s == rhs
            )
        self.problem = cp.Problem(cp.Minimize(self.s), constraints)
        self._identity = structure.P @ np.eye(m).ravel()

    def solve(self, program: StepProgram) -> StepSolution:
        # G = H + margin I keeps every Gram matrix strictly inside the cone.
        for rhs, vdot in zip(self.rhs, program.vdots):
            rhs.value = -vdot - program.margin * self._identity
        self.s_min.value = -MAX_SHRINK / program.h
        start = time.perf_counter()
        return solve_with_attempts(
            lambda settings: self._attempt(program, settings, start),
            lambda solution: check_step(program, solution).verified,
        )

    def _attempt(self, program: StepProgram, settings: dict, start: float) -> StepSolution:
        status = clarabel_status(self.problem, settings)
        elapsed = time.perf_counter() - start
        if status not in ("optimal", "optimal_inaccurate") or self.s.value is None:
            return StepSolution(
                status, float("nan"), np.zeros((0, 0, 0)), np.zeros((0, 0)), elapsed
            )
        m = self.structure.n_monomials
        grams = np.array([H.value + program.margin * np.eye(m) for H in self.H])
        mults = np.array([L.value for L in self.L])
        return StepSolution(status, float(self.s.value), grams, mults, elapsed)


#: Clarabel settings tried in turn when a solve is not cleanly optimal.
CLARABEL_ATTEMPTS = (
    {},
    {"max_iter": 400, "tol_gap_abs": 1e-7, "tol_gap_rel": 1e-7, "tol_feas": 1e-7},
    {"max_iter": 400, "equilibrate_enable": False},
)


def clarabel_status(problem, settings: dict) -> str:
    """Solve a cvxpy problem with Clarabel; its status, or "solver_error".

    After a failure cvxpy keeps the previous values: callers must not read them.
    """
    import cvxpy as cp

    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)
            problem.solve(solver=cp.CLARABEL, **settings)
        return str(problem.status)
    except cp.error.SolverError:
        return "solver_error"


def solve_with_attempts(attempt, certifies):
    """``attempt(settings)`` for each of CLARABEL_ATTEMPTS until a clean optimum,
    or an inaccurate answer that still certifies (the check decides, not the status)."""
    solution = None
    for settings in CLARABEL_ATTEMPTS:
        solution = attempt(settings)
        if solution.status == "optimal":
            break
        if solution.found and certifies(solution):
            break
    return solution


_SOLVERS: dict[tuple, StepSolver] = {}


def solve_step(program: StepProgram) -> StepSolution:
    """Solve with a cached adapter for this size (one per process)."""
    st = program.structure
    key = (st.n_vars, st.half_degree, st.multiplier_degree, len(program.vdots))
    if key not in _SOLVERS:
        _SOLVERS[key] = StepSolver(st, len(program.vdots))
    return _SOLVERS[key].solve(program)
