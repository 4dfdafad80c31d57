"""rho(0) from program (10): the smallest level whose sublevel set of ``V(., 0)``
contains the desired initial ellipsoid ``X0_des = {xbar' P xbar <= 1}``.

The SOS program of degree 2 reduces to ``min tau s.t. tau P - S0 >= 0`` (the
Gram matrix over ``[1, xbar]`` is ``diag(rho - tau, tau P - S0)``); it is
solved with cvxpy/Clarabel and its certificate re-checked in numpy.  The
closed form ``lambda_max(P^-1/2 S0 P^-1/2)`` is the independent check.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from funnelkit.errors import NumericalError

#: Relative step by which tau is raised until tau P - S0 is provably PSD.
TAU_BUMP = 1e-9


@dataclass(frozen=True)
class InletResult:
    rho0: float
    tau: float
    min_gram_eig: float  # eig_min(tau P - S0) after the check
    status: str


def closed_form_rho0(S0: np.ndarray, P: np.ndarray) -> float:
    eigvals, eigvecs = np.linalg.eigh(P)
    P_inv_half = (eigvecs / np.sqrt(eigvals)) @ eigvecs.T
    return float(np.linalg.eigvalsh(P_inv_half @ S0 @ P_inv_half)[-1])


def solve_inlet(S0: np.ndarray, P: np.ndarray, where: str = "inlet") -> InletResult:
    import cvxpy as cp

    n = S0.shape[0]
    tau = cp.Variable(nonneg=True)
    rho = cp.Variable()
    gram = cp.Variable((n, n), PSD=True)
    problem = cp.Problem(cp.Minimize(rho), [gram == tau * P - S0, rho >= tau])
    problem.solve(solver=cp.CLARABEL)
    if problem.status not in ("optimal", "optimal_inaccurate") or tau.value is None:
        raise NumericalError(where, f"program (10) for rho(0) is {problem.status}")
    # Re-check the certificate from the returned value: raise tau until the
    # Gram matrix is PSD in floating point, and take rho(0) = tau.
    value = float(tau.value)
    for _ in range(60):
        eig = float(np.linalg.eigvalsh(value * P - S0)[0])
        if eig >= 0.0:
            return InletResult(rho0=value, tau=value, min_gram_eig=eig, status=str(problem.status))
        value *= 1.0 + TAU_BUMP * 10
    raise NumericalError(where, "program (10) returned a multiplier that does not certify X0_des")
