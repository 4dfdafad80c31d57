"""The linear model of an interval's deviation dynamics, and a rigorous bound
on what it leaves out.

On ``[t_a, t_b]`` the library stores ``x0``, ``u0`` and ``K`` linear in
``tau = (t - t_a)/h``.  With ``y = (x, u)`` and ``f`` the model's dynamics at
the nominal uncertainty, the closed loop at ``x = x0(tau) + xbar`` is
``f(y(tau, xbar)) + E d`` with

    y(tau, xbar) = (1 - tau) Y_a(xbar) + tau Y_b(xbar),
    Y_e(xbar) = (x0_e + xbar, u0_e - K_e xbar)

(exactly, because ``u0 - K xbar`` is bilinear in ``tau`` and ``xbar``).  The
certificate's model is the interpolated linearisation

    g(tau, xbar) = (1 - tau)(c_a + A_a xbar) + tau (c_b + A_b xbar) + E d,
    c_e = f(y_e) - x0dot,   A_e = f_x(y_e) - f_u(y_e) K_e,

and the truth differs from it, row by row, by at most

    w_i = |dY|' |H_i| |dY| / 8
          + max_e [ max_xbar |delta_e' mid(H_i) delta_e| + |delta_e|' rad(H_i) |delta_e| ] / 2,

where ``H_i = [mid - rad, mid + rad]`` holds ``d^2 f_i / dy^2`` over a box
holding every ``y`` the interval reaches, ``dY = Y_b - Y_a`` and
``delta_e = Y_e(xbar) - y_e = L_e xbar`` (``|.|``: componentwise bounds).  The
first term is the interpolation error of ``f`` along the segment from
``Y_a`` to ``Y_b``; the second the Lagrange remainders of the two
linearisations, whose midpoint part is maximised exactly over the region's
ellipsoid (an eigenvalue of ``R^1/2 L_e' mid L_e R^1/2``), so that the
correlation of ``xbar`` and ``K xbar`` is kept.  ``H_i`` comes from interval jets of
the model's own ``dynamics`` (:mod:`funnelkit.offline.jets`), so no bound is
written by hand per model.  ``E`` must not depend on ``x`` or ``u`` (the
jets check that the Hessian's disturbance blocks are exactly zero).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from funnelkit.offline.jets import INTERVAL_OPS, as_jet, box_jets

#: Relative widening of the summed bounds (floating-point sums of n^2 terms).
ROUNDING_SAFETY = 1e-12
#: Relative widening of a computed eigenvalue (its error is ~ n eps ||A||).
EIG_SAFETY = 1e-9


def _sqrtm_psd(R: np.ndarray) -> np.ndarray:
    eigvals, eigvecs = np.linalg.eigh(0.5 * (R + R.T))
    return (eigvecs * np.sqrt(np.maximum(eigvals, 0.0))) @ eigvecs.T


class RemainderError(ValueError):
    """The model is outside what the quadratic certificate supports."""


@dataclass(frozen=True)
class IntervalLinearModel:
    """``g = (1 - tau)(c_a + A_a xbar) + tau (c_b + A_b xbar) + E d + w``,
    ``|d| <= radius``, ``|w_i| <= w_bound[i]`` on the region assumed."""

    A_a: np.ndarray
    A_b: np.ndarray
    c_a: np.ndarray
    c_b: np.ndarray
    E: np.ndarray  # (n, p): d enters as E d
    radius: float
    w_bound: np.ndarray  # (n,)


def _disturbance(model):
    unc = model.uncertainty
    if unc.n_scalars:
        raise RemainderError(
            f"the quadratic certificate covers a disturbance ball only; the {model.name} "
            f"model also has the scalar parameters {', '.join(unc.names)}"
        )
    return unc.disturbance_slice, float(unc.disturbance_radius)


def _evaluate(model, x_lo, x_hi, u_lo, u_hi, d_lo, d_hi):
    """Jets of ``f(x, u, theta0 + d)`` over the box, one per state row."""
    n, m = len(x_lo), len(u_lo)
    jets = box_jets(np.concatenate([x_lo, u_lo, d_lo]), np.concatenate([x_hi, u_hi, d_hi]))
    x, u, d = jets[:n], jets[n:n + m], jets[n + m:]
    where, _ = _disturbance(model)
    theta = list(np.asarray(model.nominal_theta(), float))
    for k, j in enumerate(range(where.start, where.stop)):
        theta[j] = d[k] + theta[j]
    rows = model.dynamics(x, u, theta, ops=INTERVAL_OPS)
    return [as_jet(r, len(jets)) for r in rows]


def _end_linearisation(model, x0, u0, K, x0dot, p):
    """``(A_cl, c, E, error)`` at one end: the jets at a point, so the linear
    model is the model's own derivative; ``error(delta)`` bounds the rounding."""
    n, m = len(x0), len(u0)
    zero = np.zeros(p)
    rows = _evaluate(model, x0, x0, u0, u0, zero, zero)
    grad = np.array([r.gradient_mid() for r in rows])
    grad_rad = np.array([r.gradient_radius() for r in rows])
    value = np.array([0.5 * (r.vlo + r.vhi) for r in rows])
    value_rad = np.array([0.5 * (r.vhi - r.vlo) for r in rows])
    J_x, J_u, E = grad[:, :n], grad[:, n:n + m], grad[:, n + m:]
    A = J_x - J_u @ K
    return A, value - x0dot, E, value_rad, grad_rad[:, :n + m]


def interval_linear_model(model, a, b, h: float, R: np.ndarray) -> IntervalLinearModel:
    """The linear model of ``[t_a, t_a + h]`` and its remainder bound on the
    region ``{xbar' R^-1 xbar <= 1}`` (``a``, ``b``:
    :class:`funnelkit.offline.interval.EndPoint`)."""
    where, radius = _disturbance(model)
    p = where.stop - where.start
    n = model.n_states
    x0dot = (b.x0 - a.x0) / h
    ends = []
    for e in (a, b):
        K = np.asarray(e.K, float)
        ends.append(_end_linearisation(model, np.asarray(e.x0, float), np.asarray(e.u0, float),
                                       K, x0dot, p))
    (A_a, c_a, E_a, vr_a, gr_a), (A_b, c_b, E_b, vr_b, gr_b) = ends
    x_reach = np.sqrt(np.maximum(np.diag(R), 0.0))

    def input_reach(K):
        return np.sqrt(np.maximum(np.einsum("ri,ij,rj->r", K, R, K), 0.0))

    K_a, K_b = np.asarray(a.K, float), np.asarray(b.K, float)
    u_reach = [input_reach(K_a), input_reach(K_b)]
    delta = [np.concatenate([x_reach, r]) for r in u_reach]
    dY = np.concatenate([np.abs(b.x0 - a.x0), np.abs(b.u0 - a.u0) + input_reach(K_b - K_a)])
    x_lo = np.minimum(a.x0, b.x0) - x_reach
    x_hi = np.maximum(a.x0, b.x0) + x_reach
    u_lo = np.minimum(a.u0 - u_reach[0], b.u0 - u_reach[1])
    u_hi = np.maximum(a.u0 + u_reach[0], b.u0 + u_reach[1])
    d_box = np.full(p, radius)
    rows = _evaluate(model, x_lo, x_hi, u_lo, u_hi, -d_box, d_box)
    ny = len(dY)
    # delta_e = L_e xbar: the linearisation's remainder 1/2 delta' H(xi) delta is
    # bounded by its midpoint part exactly over the ellipsoid (an eigenvalue) and
    # by the radius part on the box.
    R_half = _sqrtm_psd(R)
    lifts = [np.vstack([np.eye(n), -K]) @ R_half for K in (K_a, K_b)]
    w = np.empty(n)
    for i, row in enumerate(rows):
        H = row.hessian_abs()
        if np.any(H[ny:, :]) or np.any(H[:, ny:]):
            raise RemainderError(
                f"the quadratic certificate needs the disturbance to enter through a "
                f"constant matrix; in the {model.name} model row {i} it depends on the state"
            )
        lo, hi = row.Hlo[:ny, :ny], row.Hhi[:ny, :ny]
        mid, rad = 0.5 * (lo + hi), 0.5 * (hi - lo)
        mid = 0.5 * (mid + mid.T)
        taylor = []
        for L, dl in zip(lifts, delta):
            spectral = float(np.max(np.abs(np.linalg.eigvalsh(L.T @ mid @ L)))) if np.any(mid) \
                else 0.0
            taylor.append(spectral * (1.0 + EIG_SAFETY) + dl @ rad @ dl)
        w[i] = dY @ H[:ny, :ny] @ dY / 8.0 + max(taylor) / 2.0
    # The point evaluations' own rounding (the linear model uses their midpoints).
    w += np.maximum(vr_a + gr_a @ delta[0], vr_b + gr_b @ delta[1])
    if np.max(np.abs(E_a - E_b)) > 0.0:
        raise RemainderError(f"the {model.name} model's disturbance gain differs between samples")
    w = w * (1.0 + ROUNDING_SAFETY)
    return IntervalLinearModel(A_a=A_a, A_b=A_b, c_a=c_a, c_b=c_b, E=E_a, radius=radius,
                               w_bound=w)
