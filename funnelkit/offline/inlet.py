"""rho(0) from program (10): the smallest level whose sublevel set of ``V(., 0)``
contains the desired initial ellipsoid ``X0_des = {xbar' P xbar <= 1}``.

The SOS program of degree 2 reduces to ``min tau s.t. tau P - S0 >= 0`` (the
Gram matrix over ``[1, xbar]`` is ``diag(rho - tau, tau P - S0)``); it is
solved with cvxpy/Clarabel and its certificate re-checked in numpy.  The
closed form ``lambda_max(P^-1/2 S0 P^-1/2)`` is the independent check.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np

from funnelkit.core.errors import NumericalError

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


#: Decay rates alpha tried for the invariant ellipsoid (1/s), log-spaced.
INVARIANT_ALPHAS = np.geomspace(0.05, 20.0, 30)


def disturbance_matrix(model, x0: np.ndarray) -> np.ndarray:
    """``E`` with every uncertainty deviation ``G(x0) (theta - theta0) = E w``, ``|w| <= 1``.

    The disturbance disc enters as ``G_d radius``; each scalar interval as its
    half-range; a point in the product set then has ``|w| <= sqrt(1 + k)`` for
    ``k`` scalar blocks, which scales ``E``.
    """
    unc = model.uncertainty
    G = np.asarray(model.uncertainty_gain(np.asarray(x0, float)), float)
    columns = [G[:, unc.disturbance_slice] * unc.disturbance_radius]
    for i in range(unc.n_scalars):
        half = 0.5 * (unc.upper[i] - unc.lower[i])
        columns.append(G[:, i:i + 1] * half)
    return np.hstack(columns) * np.sqrt(1.0 + unc.n_scalars)


def invariant_inlet(model, x0, u0, K, weights, scale: float,
                    where: str = "inlet", floor=None) -> tuple[np.ndarray, np.ndarray]:
    """The inlet shape ``P`` (``X0_des = {xbar' P xbar <= 1}``) from the robust
    invariant ellipsoid of the linearised closed loop at ``(x0, u0)``, gain ``K``.

    ``{xbar' X^-1 xbar <= 1}`` is invariant for ``xbar' = (A - B K) xbar + E w``,
    ``|w| <= 1`` (:func:`disturbance_matrix`), when for some ``alpha > 0``
    ``(A - BK) X + X (A - BK)' + alpha X + E E' / alpha <= 0`` (bounded-peak
    LMI); ``tr(W X)`` is minimised over a grid of ``alpha``.  The inlet is
    ``{xbar' (scale^2 X)^-1 xbar <= 1}``, so a funnel starts from a shape the
    closed loop can hold.  Only the funnel's start is chosen here: what the
    funnel certifies is decided, and re-checked, by the sweep.  (Keeping only
    the non-position block, or rounding the ellipsoid, let the pitch grow in
    the quadrotor's sweep.)
    ``floor`` (per state, state units / s, or None) adds a push of that size
    on each state's derivative to ``E``: the quadrotor's yaw is not reached by
    the disturbance, so without it the ellipsoid is flat there.

    Returns ``(P, X)``: the inlet's shape and the invariant ellipsoid's ``X``.
    """
    import cvxpy as cp

    n = model.n_states
    A, B, _ = model.linearize(np.asarray(x0, float), np.asarray(u0, float))
    Acl = A - B @ np.asarray(K, float)
    E = disturbance_matrix(model, x0)
    if floor is not None and np.any(np.asarray(floor, float) > 0.0):
        floor = np.asarray(floor, float)
        E = np.hstack([E, np.diag(floor)[:, floor > 0.0]])
    W = np.diag(np.asarray(weights, float))
    best = None
    for alpha in INVARIANT_ALPHAS:
        X = cp.Variable((n, n), symmetric=True)
        lmi = Acl @ X + X @ Acl.T + alpha * X + (E @ E.T) / alpha
        problem = cp.Problem(cp.Minimize(cp.trace(W @ X)), [X >> 1e-9 * np.eye(n), lmi << 0])
        try:
            with warnings.catch_warnings():  # an inaccurate solve is re-checked below
                warnings.simplefilter("ignore")
                problem.solve(solver="CLARABEL")
        except cp.error.SolverError:
            continue
        if problem.status != "optimal" or X.value is None:
            continue
        value = 0.5 * (X.value + X.value.T)
        # Re-check the LMI in numpy (the solver's answer is only a candidate).
        check = Acl @ value + value @ Acl.T + alpha * value + (E @ E.T) / alpha
        if np.linalg.eigvalsh(value)[0] <= 0 or np.linalg.eigvalsh(check)[-1] > 1e-7:
            continue
        if best is None or np.trace(W @ value) < best[0]:
            best = (float(np.trace(W @ value)), value)
    if best is None:
        raise NumericalError(where, "no invariant ellipsoid of the linearised closed loop at "
                             "the start", hint="the controller does not stabilise the trim, or "
                             "the disturbance is too large: retune controller.Q/R")
    X = best[1]
    P = np.linalg.inv(scale**2 * X)
    return 0.5 * (P + P.T), X
