"""The quadrotor's Taylor model and a rigorous bound on what it leaves out.

The dynamics (:mod:`funnelkit.models.quad3d`) are control-affine with a
wrench that is linear in the inputs:

    f(x, u, d) = F(x) + Phi(x) Gamma u + G d

``Gamma`` (4 x 4, constant) maps the rotor commands to ``v = (thrust, Mx, My,
Mz)``; ``Phi`` (12 x 4) holds ``R e_z / m`` in the translational rows (column
0) and ``N^-1 I^-1`` in the angular rows (columns 1-3); ``F`` holds the
velocities, gravity and the gyroscopic and rpy-kinematic terms; ``G d`` is
exact.  Every entry of ``F`` and ``Phi`` is built with Taylor-model arithmetic
(:mod:`funnelkit.models.taylor_model`) from ``cos``/``sin`` of roll, pitch and
yaw, ``1 / cos(pitch)`` and the rates, so one construction yields both the
Taylor polynomials of total degree ``order`` in the 12 deviations
(``taylor_parts``: ``F_T`` and ``B_T = Phi_T Gamma``) and, over a box
``|xbar_i| <= h_i``, a bound ``e_F`` on ``|F - F_T|`` and ``e_Phi`` on
``|Phi - Phi_T|`` entrywise.

Bound of the closed loop.  With ``u = u0 - K xbar`` the certificate's model is
``F_T + B_T u`` (degree ``order + 1``), and

    |f - (F_T + B_T u + G d)|_k = |(F - F_T)_k + sum_l (Phi - Phi_T)_kl v_l|
                                <= e_F,k + sum_l e_Phi,kl max|v_l|,

with ``v = Gamma u0 - (Gamma K) xbar``, so ``max|v_l| = |Gamma u0|_l + sum_i
|(Gamma K)_li| h_i`` on the box.  Rows 0-5 (velocities and rates) are exact.
A second valid bound uses the Taylor models one order higher: the error is
then ``F_top + Phi_top v(xbar)`` (their terms of degree ``order + 1``, exact
coefficients, bounded as one polynomial) plus that model's remainders; each
row takes the smaller (see :func:`box_remainder`).
Using the wrench rather than the four inputs keeps the bound tight: the four
rotors' columns of ``B`` share one thrust direction, whose remainder is paid
once, times the total thrust.

The order used is the caller's (the conformance suite checks 1 to 3); the
12-state certificate's SOS programs grow fast with it, and order 2 or 3
(deviation degree 3 or 4) is the practical range.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from funnelkit.core.polynomial import Polynomial
from funnelkit.models.base import TaylorParts
from funnelkit.models.taylor_model import TaylorArithmetic

N_STATES = 12


@dataclass(frozen=True)
class DynamicsTaylor:
    """``F`` (12 Taylor models) and ``Phi`` (12 x 4 Taylor models, None where
    zero) about ``x0``, and the Taylor parts built from their polynomials."""

    F: list
    Phi: list
    parts: TaylorParts


def dynamics_taylor(model, x0: np.ndarray, order: int, half_widths=None) -> DynamicsTaylor:
    """Taylor models of ``F`` and ``Phi`` about ``x0`` (on the box ``half_widths``,
    or polynomials only when None)."""
    x0 = np.asarray(x0, dtype=float)
    t = TaylorArithmetic(N_STATES, order, half_widths)
    mul, add, scale = t.mul, t.add, t.scale
    cr, sr = t.cos_sin(3, x0[3])
    cp, sp = t.cos_sin(4, x0[4])
    cy, sy = t.cos_sin(5, x0[5])
    rd, pd, yd = (t.coordinate(k, x0[k]) for k in (9, 10, 11))
    sec = t.reciprocal(cp)
    tp = mul(sp, sec)
    Ix, Iy, Iz = model.inertia
    m = model.m

    # Body angular velocity and the gyroscopic part of Euler's equation.
    wx = add(rd, scale(mul(sp, yd), -1.0))
    cpcr, cpsr = mul(cp, cr), mul(cp, sr)
    wy = add(mul(cr, pd), mul(cpsr, yd))
    wz = add(scale(mul(sr, pd), -1.0), mul(cpcr, yd))
    gx = scale(mul(wy, wz), -(Iz - Iy) / Ix)
    gy = scale(mul(wz, wx), -(Ix - Iz) / Iy)
    gz = scale(mul(wx, wy), -(Iy - Ix) / Iz)
    # N^-1, the body-to-rpy-rate map.
    srtp, crtp = mul(sr, tp), mul(cr, tp)
    srsec, crsec = mul(sr, sec), mul(cr, sec)
    rdpd, pdyd = mul(rd, pd), mul(pd, yd)
    zero = t.constant(0.0)
    F = [t.coordinate(k, x0[k]) for k in range(6, 12)]
    F += [zero, zero, t.constant(-model.g)]
    F.append(add(gx, mul(srtp, gy), mul(crtp, gz), mul(tp, rdpd), mul(sec, pdyd)))
    F.append(add(mul(cr, gy), scale(mul(sr, gz), -1.0), scale(mul(cp, rd, yd), -1.0)))
    F.append(add(mul(srsec, gy), mul(crsec, gz), mul(tp, pdyd), mul(sec, rdpd)))

    # R e_z / m: the thrust direction.
    thrust_x = add(mul(cy, sp, cr), mul(sy, sr))
    thrust_y = add(mul(sy, sp, cr), scale(mul(cy, sr), -1.0))
    Phi = [[None] * 4 for _ in range(N_STATES)]
    for k, direction in zip((6, 7, 8), (thrust_x, thrust_y, cpcr)):
        Phi[k][0] = scale(direction, 1.0 / m)
    rows = [[t.constant(1.0), srtp, crtp], [zero, cr, scale(sr, -1.0)], [zero, srsec, crsec]]
    for k, row in zip((9, 10, 11), rows):
        for l, (entry, inertia) in enumerate(zip(row, (Ix, Iy, Iz))):
            Phi[k][l + 1] = scale(entry, 1.0 / inertia)

    parts = _parts(F, Phi, model.Gamma)
    return DynamicsTaylor(F=F, Phi=Phi, parts=parts)


def _parts(F, Phi, Gamma) -> TaylorParts:
    n = N_STATES
    zero = Polynomial.constant(0.0, n)
    B = []
    for k in range(n):
        row = []
        for j in range(Gamma.shape[1]):
            entry = zero
            for l in range(Gamma.shape[0]):
                if Phi[k][l] is not None and Gamma[l, j] != 0.0:
                    entry = entry + Phi[k][l].poly * float(Gamma[l, j])
            row.append(entry)
        B.append(row)
    one = Polynomial.constant(1.0, n)
    G = [[zero] * 3 for _ in range(n)]
    for k in range(3):
        G[6 + k] = [one if i == k else zero for i in range(3)]
    return TaylorParts(F=[f.poly for f in F], B=B, G=G)


def ellipsoid_box(S, rho: float) -> np.ndarray:
    """Half-widths of the bounding box of ``xbar' S xbar <= rho``: ``sqrt(rho (S^-1)_ii)``."""
    return np.sqrt(np.maximum(float(rho) * np.diag(np.linalg.inv(S)), 0.0))


def box_remainder(model, x0, u0, K, half_widths, order: int) -> np.ndarray:
    """Per-row bound (12,) on ``|f - (F_T + B_T (u0 - K xbar) + G d)|`` over the box
    ``|xbar_i| <= half_widths[i]`` (the module docstring has the derivation).

    Each row's bound is the smaller of two valid ones: ``e_F + e_Phi max|v|``
    from the order-``order`` Taylor models, and the same one order higher plus a
    bound of the polynomial the higher model adds to the closed loop, ``F_top +
    Phi_top v(xbar)`` (the terms of degree ``order + 1`` of ``F`` and ``Phi``,
    with ``v`` the wrench polynomial): the leading part of the error, with exact
    coefficients, tighter on small boxes.  Raises ValueError when the box
    reaches pitch = +-pi/2."""
    h = np.asarray(half_widths, dtype=float)
    Gamma = np.asarray(model.Gamma)
    u0, K = np.asarray(u0, dtype=float), np.asarray(K, dtype=float)
    v0, GK = Gamma @ u0, Gamma @ K
    v_max = np.abs(v0) + np.abs(GK) @ h
    wrench = [Polynomial.constant(float(v0[l]), N_STATES) - Polynomial.linear(GK[l], N_STATES)
              for l in range(len(v0))]
    coarse = dynamics_taylor(model, x0, order, h)
    fine = dynamics_taylor(model, x0, order + 1, h)
    arithmetic = TaylorArithmetic(N_STATES, order + 1, h)

    def top(poly: Polynomial) -> Polynomial:
        return Polynomial({e: c for e, c in poly.terms.items() if sum(e) == order + 1}, N_STATES)

    out = np.zeros(N_STATES)
    for k in range(N_STATES):
        entries = [(l, a, b) for l, (a, b) in enumerate(zip(coarse.Phi[k], fine.Phi[k]))
                   if a is not None]
        first = coarse.F[k].rem + sum(a.rem * v_max[l] for l, a, _ in entries)
        leading = top(fine.F[k].poly)
        for l, _, b in entries:
            leading = leading + top(b.poly) * wrench[l]
        second = (arithmetic.bound(leading) + fine.F[k].rem
                  + sum(b.rem * v_max[l] for l, _, b in entries))
        out[k] = min(first, second)
    return out


def closed_loop_taylor(model, x0, u0, K, order: int) -> list:
    """``F_T + B_T (u0 - K xbar)``, 12 polynomials of degree ``order + 1``."""
    parts = dynamics_taylor(model, x0, order).parts
    n = N_STATES
    inputs = [Polynomial.constant(float(u0[j]), n) - Polynomial.linear(np.asarray(K)[j], n)
              for j in range(len(u0))]
    out = []
    for k in range(n):
        poly = parts.F[k]
        for j, u_j in enumerate(inputs):
            poly = poly + parts.B[k][j] * u_j
        out.append(poly)
    return out

