"""The paper's general route for the uncertainty (program (3) as written):
the uncertainty is an indeterminate ``u`` of the SOS program, confined by
S-procedure multipliers ``M_j(zeta, u) W_j(u)`` with ``M_j`` SOS:

    s - Vdot(zeta, u)/rho - L(zeta, u)(|zeta|^2 - 1) - sum_j M_j W_j = sigma_0,

``sigma_0`` and every ``M_j`` SOS.  It handles any semialgebraic set (the
wind disc without a polygon), at the price of larger SDPs and multiplier
conservatism.  For the affine uncertainty of the plane the vertex route of
:mod:`sos` is exact for the set; this module exists to cross-check it and for
sets with no vertices.
"""

from __future__ import annotations

import math
import time
import warnings

import numpy as np

from funnelkit.core.polynomial import (
    MonomialBasis,
    Polynomial,
    gram_matrix_operator,
    lift,
    multiplier_operator,
    sos_multiplier_operator,
)
from funnelkit.offline.sos import CERTIFICATE_TOL, CertificateCheck, residual_gram, step_structure


def sprocedure_polynomial(model, vdot, extra: float):
    """``Vdot/rho`` in (zeta, u) and the constraints ``W_j`` lifted to the same variables."""
    from funnelkit.models.plane2d import plane_uncertainty_description

    active, centre, radius, constraints = plane_uncertainty_description(model, extra)
    n = vdot.parts[0].n_vars
    nv = n + len(active)
    poly = lift(vdot.parts[0], nv)
    for m, part in enumerate(vdot.parts[1:]):
        theta_m = Polynomial.constant(centre[m], nv)
        if m in active:
            theta_m = theta_m + Polynomial.variable(n + active.index(m), nv) * radius[m]
        poly = poly + lift(part, nv) * theta_m
    Ws = [lift(W, nv, offset=n) for W in constraints]
    return poly, Ws, nv


def solve_step_sprocedure(model, vdot, extra: float, h: float, config):
    """One forward-sweep step by the S-procedure.  Returns (s, check, status, seconds)."""
    import cvxpy as cp

    n = vdot.parts[0].n_vars
    poly, Ws, nv = sprocedure_polynomial(model, vdot, extra)
    degree = max(poly.degree, config.multiplier_degree + 2, 2)
    half = math.ceil(degree / 2)
    basis = MonomialBasis(nv, 2 * half)
    sphere = lift(Polynomial.quadratic_form(np.eye(n)) - 1.0, nv)
    P0 = gram_matrix_operator(nv, half)
    ML = multiplier_operator(sphere, 2 * half - 2, basis)
    PM = [sos_multiplier_operator(W, half - 1, basis) for W in Ws]
    m0 = len(MonomialBasis(nv, half))
    mM = len(MonomialBasis(nv, half - 1))
    vd = poly.to_vector(basis)
    e0 = np.zeros(len(basis))
    e0[basis.index[(0,) * nv]] = 1.0
    margin = config.gram_margin
    s = cp.Variable()
    H0 = cp.Variable((m0, m0), PSD=True)
    HM = [cp.Variable((mM, mM), PSD=True) for _ in Ws]
    L = cp.Variable(ML.shape[1])
    lhs = P0 @ cp.vec(H0, order="C") + ML @ L - e0 * s
    rhs = -vd - margin * (P0 @ np.eye(m0).ravel())
    for H, PMj in zip(HM, PM):
        lhs = lhs + PMj @ cp.vec(H, order="C")
        rhs = rhs - margin * (PMj @ np.eye(mM).ravel())
    problem = cp.Problem(cp.Minimize(s), [lhs == rhs, s >= -0.999 / h])
    start = time.perf_counter()
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)
            problem.solve(solver=cp.CLARABEL)
        status = str(problem.status)
    except cp.error.SolverError:
        status = "solver_error"
    seconds = time.perf_counter() - start
    if status not in ("optimal", "optimal_inaccurate") or s.value is None:
        from funnelkit.core.errors import NumericalError

        raise NumericalError("s-procedure step", f"SOS program is {status}")
    G0 = H0.value + margin * np.eye(m0)
    GM = [H.value + margin * np.eye(mM) for H in HM]
    residual = float(s.value) * e0 - vd - ML @ L.value - P0 @ G0.ravel()
    for G, PMj in zip(GM, PM):
        residual = residual - PMj @ G.ravel()
    structure = step_structure(nv, half, 2 * half - 2)
    bound = float(np.linalg.norm(residual_gram(structure, residual), 2))
    eig0 = float(np.linalg.eigvalsh(0.5 * (G0 + G0.T))[0])
    eigM = min((float(np.linalg.eigvalsh(0.5 * (G + G.T))[0]) for G in GM), default=np.inf)
    slack = min(eig0 - bound, eigM)
    check = CertificateCheck(
        min_gram_eig=min(eig0, eigM),
        max_residual=float(np.max(np.abs(residual))),
        slack=slack,
        verified=bool(slack >= CERTIFICATE_TOL),
    )
    return float(s.value), check, status, seconds
