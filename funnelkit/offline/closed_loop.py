"""The Taylor-expanded closed loop and ``Vdot`` as polynomials, at one sample.

With ``u = u0 - K xbar`` and ``xdot = F(x) + B(x) u + G(x) theta`` the deviation obeys

    xbar' = F(x0 + xbar) - F(x0) + B(x0 + xbar) (u0 - K xbar) - B(x0) u0
            + G(x0 + xbar) theta - G(x0) theta0,

and ``Vdot = xbar' Sdot xbar + 2 xbar' S xbar'`` is affine in ``theta``:
``Vdot = V_0 + sum_m theta_m V_m``.  Everything is written in the scaled
variable ``zeta`` with ``xbar = T zeta``, ``T = sqrt(rho) S^(-1/2)``, so that the
level set ``V = rho`` is the unit sphere and the polynomials are divided by
``rho``: Clarabel then sees numbers of order one whatever ``S`` and ``rho`` are.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from funnelkit.core.polynomial import Polynomial


@dataclass(frozen=True)
class ScaledVdot:
    """``Vdot(T zeta; theta) / rho = parts[0] + sum_m theta_m parts[m + 1]``."""

    parts: tuple[Polynomial, ...]
    T: np.ndarray  # xbar = T zeta
    rho: float

    def at(self, theta: np.ndarray) -> Polynomial:
        poly = self.parts[0]
        for value, part in zip(theta, self.parts[1:]):
            poly = poly + part * float(value)
        return poly


def input_terms(B, u0, K, T, n: int, split: bool = False):
    """``B(x0 + T zeta) (u0 - K T zeta)``, component by component, in ``zeta``.

    ``B`` holds the Taylor polynomials of the input matrix
    (:class:`funnelkit.models.base.TaylorParts`).  A constant column (the
    plane's) contributes a linear and a constant term exactly.  With ``split``
    the constant columns' constant terms ``B u0`` are returned apart, as a
    vector: ``(polynomials, constants)`` (so that a caller adds them to its own
    constants in one rounding, as the plane's certificate always did).
    """
    K = np.asarray(K, float)
    u0 = np.asarray(u0, float)
    # The constant entries of B act as a matrix: -(B K) T and B u0, computed as the
    # plane's certificate always computed them (same roundings).
    Bc = np.array([[b.coefficient((0,) * n) if b.terms and b.degree == 0 else 0.0
                    for b in row] for row in B])
    feedback = -(Bc @ K) @ T
    constants = Bc @ u0
    gain = K @ T  # (m, n): K xbar = gain zeta
    out = []
    for c, row in enumerate(B):
        poly = Polynomial.linear(feedback[c], n)
        for j, b in enumerate(row):
            if b.terms and b.degree > 0:
                feedback_j = Polynomial.constant(float(u0[j]), n) + Polynomial.linear(-gain[j], n)
                poly = poly + b.substitute_linear(T) * feedback_j
        out.append(poly)
    if split:
        return out, constants
    return [p + float(k) for p, k in zip(out, constants)]


def scaling_matrix(S: np.ndarray, rho: float) -> np.ndarray:
    """``T = sqrt(rho) S^(-1/2)``, so that ``V(T zeta) = rho |zeta|^2``."""
    eigvals, eigvecs = np.linalg.eigh(S)
    return np.sqrt(rho) * (eigvecs / np.sqrt(eigvals)) @ eigvecs.T


def scaled_vdot(
    model,
    x0: np.ndarray,
    K: np.ndarray,
    S: np.ndarray,
    Sdot: np.ndarray,
    rho: float,
    order: int,
    u0: np.ndarray,
    offset: np.ndarray | None = None,
) -> ScaledVdot:
    """The parts of ``Vdot / rho`` in scaled coordinates at one time sample.

    ``offset`` is ``f(x0, u0, theta0) - x0dot`` when the centre moves with a
    velocity ``x0dot`` other than the nominal dynamics (the slope of the
    linearly interpolated trajectory); it enters as a constant drift.  ``u0``
    is the nominal input there (``B(x) u0`` changes with the state for a model
    whose input matrix does).
    """
    n = model.n_states
    T = scaling_matrix(S, rho)
    parts = model.taylor_parts(x0, order)
    F, G = parts.F, parts.G
    theta0 = model.nominal_theta()
    # The input's part of xbar' (feedback and the change of B), in zeta.
    inputs = input_terms(parts.B, u0, K, T, n)
    # The deviation dynamics, component by component, in zeta.
    drift = []
    for k in range(n):
        poly = F[k].substitute_linear(T) - F[k].coefficient((0,) * n)
        poly = poly + (inputs[k] - inputs[k].coefficient((0,) * n))
        poly = poly - sum(G[k][m].coefficient((0,) * n) * theta0[m] for m in range(len(theta0)))
        if offset is not None:
            poly = poly + float(offset[k])
        drift.append(poly)
    gains = [[G[k][m].substitute_linear(T) for m in range(len(theta0))] for k in range(n)]
    # 2 xbar' S = 2 zeta' T' S; divided by rho.
    weights = 2.0 * (T.T @ S) / rho  # column k: coefficient vector of (2 S xbar)_k / rho
    V0 = Polynomial.quadratic_form(T.T @ Sdot @ T / rho)
    parts = []
    for k in range(n):
        lin = Polynomial.linear(weights[:, k], n)
        V0 = V0 + lin * drift[k]
    parts.append(V0)
    for m in range(len(theta0)):
        Vm = Polynomial.constant(0.0, n)
        for k in range(n):
            if gains[k][m].terms:
                Vm = Vm + Polynomial.linear(weights[:, k], n) * gains[k][m]
        parts.append(Vm)
    return ScaledVdot(parts=tuple(parts), T=T, rho=rho)
