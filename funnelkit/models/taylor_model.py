"""Taylor models: a polynomial in the deviation plus a bound on what it leaves out.

A :class:`TaylorModel` over the box ``|xbar_i| <= h_i`` is a pair ``(poly, rem)``
with ``|f(x0 + xbar) - poly(xbar)| <= rem`` for every ``xbar`` in the box
(Berz and Makino's Taylor models, with scalar remainders).  The arithmetic
keeps ``poly`` the exact Taylor polynomial of degree ``order`` of the function
it builds (a truncated product of Taylor polynomials is the Taylor polynomial
of the product), and moves everything it drops into ``rem``:

- a product ``(p_a + e_a)(p_b + e_b)`` keeps the terms of ``p_a p_b`` of degree
  <= ``order`` and bounds the rest, plus ``|e_a| max|p_b| + |e_b| max|p_a| +
  |e_a||e_b|``;
- ``cos`` and ``sin`` of ``a0 + xbar_j``: the Lagrange remainder
  ``|xbar_j|^(k+1) / (k+1)! * max |f^(k+1)|`` on ``|xbar_j| <= h_j``, where
  ``f^(k+1)`` is a shifted cosine whose largest modulus on the interval is
  found exactly (1 if the interval holds a multiple of pi, else at an end);
- a reciprocal ``1 / (c0 (1 + q))`` with ``|q| <= q_max < 1`` on the box:
  ``sum_{j<=k} (-q)^j / c0`` and the geometric tail ``q_max^(k+1) / ((1 - q_max) |c0|)``.

A polynomial is bounded on the box by ``sum |c_e| prod h_i^(e_i)`` (the box is
centred on zero).  Floating-point rounding is not tracked: it is ~1e-16
relative, far below every remainder the certificate uses.

Without a box (``half_widths=None``) the same arithmetic builds the Taylor
polynomials alone (remainders zero, dropped terms discarded).  Pure numpy and
Python.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from funnelkit.core.polynomial import Polynomial


def max_abs_cos(phase: float, h: float) -> float:
    """``max |cos(phase + t)|`` over ``|t| <= h``: 1 where the interval holds a
    multiple of pi, else the larger end (|cos| is monotone between them)."""
    lo, hi = phase - h, phase + h
    if math.ceil(lo / math.pi) * math.pi <= hi:
        return 1.0
    return max(abs(math.cos(lo)), abs(math.cos(hi)))


@dataclass(frozen=True)
class TaylorModel:
    """``poly(xbar) + [-rem, rem]`` on the arithmetic's box."""

    poly: Polynomial
    rem: float


class TaylorArithmetic:
    """Taylor models of degree ``order`` in ``n`` deviation variables on the box
    ``|xbar_i| <= half_widths[i]`` (``None``: polynomials only, no remainders)."""

    def __init__(self, n: int, order: int, half_widths=None):
        if order < 1:
            raise ValueError(f"order: expected a Taylor order >= 1, found {order}")
        self.n, self.order = int(n), int(order)
        self.h = None if half_widths is None else np.asarray(half_widths, dtype=float)
        if self.h is not None and (self.h.shape != (n,) or np.any(self.h < 0.0)):
            raise ValueError(f"half_widths: expected {n} numbers >= 0, found {self.h.tolist()}")

    # -- bounds --------------------------------------------------------------------

    def bound(self, poly: Polynomial) -> float:
        """``max |poly|`` over the box, bounded by the sum of the terms' bounds."""
        if self.h is None:
            return 0.0
        return float(sum(abs(c) * np.prod(self.h ** np.array(e)) for e, c in poly.terms.items()))

    def magnitude(self, a: TaylorModel) -> float:
        """A bound on ``|f|`` over the box for the function ``a`` models."""
        return self.bound(a.poly) + a.rem

    # -- constructors --------------------------------------------------------------

    def constant(self, value: float) -> TaylorModel:
        return TaylorModel(Polynomial.constant(float(value), self.n), 0.0)

    def coordinate(self, index: int, centre: float) -> TaylorModel:
        """``centre + xbar[index]``, exactly."""
        poly = Polynomial.constant(float(centre), self.n) + Polynomial.variable(index, self.n)
        return TaylorModel(poly, 0.0)

    def cos_sin(self, index: int, angle: float) -> tuple[TaylorModel, TaylorModel]:
        """``cos`` and ``sin`` of ``angle + xbar[index]``."""
        k = self.order
        p = Polynomial.variable(index, self.n)
        cos_p = Polynomial.constant(0.0, self.n)
        sin_p = Polynomial.constant(0.0, self.n)
        power = Polynomial.constant(1.0, self.n)
        for j in range(k + 1):
            # d^j/dp^j cos(angle + p) = cos(angle + j pi/2)
            cos_p = cos_p + power * (math.cos(angle + j * math.pi / 2) / math.factorial(j))
            sin_p = sin_p + power * (math.sin(angle + j * math.pi / 2) / math.factorial(j))
            power = power * p
        if self.h is None:
            return TaylorModel(cos_p, 0.0), TaylorModel(sin_p, 0.0)
        h = float(self.h[index])
        lagrange = h ** (k + 1) / math.factorial(k + 1)
        shift = (k + 1) * math.pi / 2  # f^(k+1)(a0 + t) = cos(a0 + shift + t), sin = cos(. - pi/2)
        rem_cos = lagrange * max_abs_cos(angle + shift, h)
        rem_sin = lagrange * max_abs_cos(angle + shift - math.pi / 2, h)
        return TaylorModel(cos_p, rem_cos), TaylorModel(sin_p, rem_sin)

    # -- arithmetic ----------------------------------------------------------------

    def add(self, *terms: TaylorModel) -> TaylorModel:
        poly = Polynomial.constant(0.0, self.n)
        for t in terms:
            poly = poly + t.poly
        return TaylorModel(poly, sum(t.rem for t in terms))

    def scale(self, a: TaylorModel, factor: float) -> TaylorModel:
        return TaylorModel(a.poly * float(factor), abs(float(factor)) * a.rem)

    def mul(self, a: TaylorModel, b: TaylorModel, *rest: TaylorModel) -> TaylorModel:
        """The product, truncated at ``order``."""
        out = self._mul2(a, b)
        for c in rest:
            out = self._mul2(out, c)
        return out

    def _mul2(self, a: TaylorModel, b: TaylorModel) -> TaylorModel:
        kept: dict = {}
        dropped: dict = {}
        for e1, c1 in a.poly.terms.items():
            for e2, c2 in b.poly.terms.items():
                e = tuple(x + y for x, y in zip(e1, e2))
                target = kept if sum(e) <= self.order else dropped
                target[e] = target.get(e, 0.0) + c1 * c2
        poly = Polynomial(kept, self.n)
        if self.h is None:
            return TaylorModel(poly, 0.0)
        rem = (self.bound(Polynomial(dropped, self.n)) + a.rem * self.bound(b.poly)
               + b.rem * self.bound(a.poly) + a.rem * b.rem)
        return TaylorModel(poly, rem)

    def reciprocal(self, a: TaylorModel) -> TaylorModel:
        """``1 / f`` where ``f`` stays away from zero on the box (raises otherwise)."""
        c0 = a.poly.coefficient((0,) * self.n)
        if c0 == 0.0:
            raise ValueError("reciprocal: the function is zero at the expansion point")
        q = TaylorModel(a.poly * (1.0 / c0) - 1.0, a.rem / abs(c0))  # f = c0 (1 + q)
        q_max = self.magnitude(q)
        if self.h is not None and q_max >= 1.0:
            raise ValueError(f"reciprocal: the box reaches a zero of the function "
                             f"(|f / f(x0) - 1| up to {q_max:.3g}); take a smaller box")
        minus_q = self.scale(q, -1.0)
        total, power = self.constant(1.0), self.constant(1.0)
        for _ in range(self.order):
            power = self.mul(power, minus_q)
            total = self.add(total, power)
        tail = 0.0 if self.h is None else q_max ** (self.order + 1) / (1.0 - q_max)
        return TaylorModel(total.poly * (1.0 / c0), (total.rem + tail) / abs(c0))
