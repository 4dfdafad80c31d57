"""Interval second-order jets: rigorous bounds on Hessians over a box.

A :class:`Jet` holds intervals for a function's value, gradient and Hessian
with respect to ``N`` variables, each known only to lie in a box.  Arithmetic
on jets is interval arithmetic with the chain rule, so a model's own
``dynamics(x, u, theta, ops)`` (written once for numpy and CasADi) evaluated
on jets with ``ops = INTERVAL_OPS`` returns, for each state derivative,
an interval that contains every second derivative over the whole box.  That
is what :mod:`funnelkit.offline.remainder` needs to bound what a linear model
leaves out, without a hand-written bound per model.

Rounding: every primitive result is widened outward by one ulp (two for the
libm functions ``sin``, ``cos``, ``sqrt``), so the intervals contain the exact
values, not only the floating-point ones.
"""

from __future__ import annotations

import math

import numpy as np

_INF = np.inf


def _out(lo, hi, ulps: int = 1):
    for _ in range(ulps):
        lo, hi = np.nextafter(lo, -_INF), np.nextafter(hi, _INF)
    return lo, hi


def _zero(lo, hi):
    return (lo == 0.0) & (hi == 0.0)


def _mul(alo, ahi, blo, bhi):
    """Interval product (broadcasting), outward rounded; a product with an exact
    zero is exactly zero (so structural zeros stay zero)."""
    p = np.stack(np.broadcast_arrays(alo * blo, alo * bhi, ahi * blo, ahi * bhi))
    lo, hi = _out(p.min(axis=0), p.max(axis=0))
    exact = _zero(alo, ahi) | _zero(blo, bhi)
    return np.where(exact, 0.0, lo), np.where(exact, 0.0, hi)


def _add(alo, ahi, blo, bhi):
    """Interval sum, outward rounded; adding an exact zero is exact."""
    lo, hi = _out(alo + blo, ahi + bhi)
    a_zero, b_zero = _zero(alo, ahi), _zero(blo, bhi)
    lo = np.where(a_zero, blo, np.where(b_zero, alo, lo))
    hi = np.where(a_zero, bhi, np.where(b_zero, ahi, hi))
    return lo, hi


def _sin_range(lo: float, hi: float) -> tuple[float, float]:
    """The range of ``sin`` on ``[lo, hi]``."""
    if not (math.isfinite(lo) and math.isfinite(hi)) or hi - lo >= 2.0 * math.pi:
        return -1.0, 1.0
    a, b = math.sin(lo), math.sin(hi)
    low, high = min(a, b), max(a, b)
    # A maximum at pi/2 + 2 k pi, a minimum at -pi/2 + 2 k pi, inside the interval
    # (tested on an interval widened by the rounding of the shift, so never missed).
    def holds(peak):
        k_lo = math.ceil((lo - peak) / (2 * math.pi) - 1e-12)
        return k_lo <= math.floor((hi - peak) / (2 * math.pi) + 1e-12)

    if holds(math.pi / 2):
        high = 1.0
    if holds(-math.pi / 2):
        low = -1.0
    low, high = _out(low, high, 2)
    return max(low, -1.0), min(high, 1.0)


def _cos_range(lo: float, hi: float) -> tuple[float, float]:
    # The shift by pi/2 is itself rounded; widen the argument by an ulp first.
    lo, hi = _out(lo + math.pi / 2, hi + math.pi / 2, 2)
    return _sin_range(float(lo), float(hi))


class Jet:
    """Intervals ``[v]``, ``[g] (N,)``, ``[H] (N, N)`` of a function over a box."""

    __slots__ = ("vlo", "vhi", "glo", "ghi", "Hlo", "Hhi")
    __array_priority__ = 1000  # numpy scalars defer to the jet's operators

    def __init__(self, vlo, vhi, glo, ghi, Hlo, Hhi):
        self.vlo, self.vhi = float(vlo), float(vhi)
        self.glo, self.ghi, self.Hlo, self.Hhi = glo, ghi, Hlo, Hhi

    @classmethod
    def variable(cls, index: int, lo: float, hi: float, n_vars: int) -> "Jet":
        g = np.zeros(n_vars)
        g[index] = 1.0
        H = np.zeros((n_vars, n_vars))
        return cls(lo, hi, g, g.copy(), H, H.copy())

    @property
    def n_vars(self) -> int:
        return self.glo.shape[0]

    def _constant(self, value: float) -> "Jet":
        z, Z = np.zeros(self.n_vars), np.zeros((self.n_vars, self.n_vars))
        return Jet(value, value, z, z.copy(), Z, Z.copy())

    def _coerce(self, other) -> "Jet":
        if isinstance(other, Jet):
            return other
        return self._constant(float(other))

    def __add__(self, other):
        o = self._coerce(other)
        v = _add(self.vlo, self.vhi, o.vlo, o.vhi)
        g = _add(self.glo, self.ghi, o.glo, o.ghi)
        H = _add(self.Hlo, self.Hhi, o.Hlo, o.Hhi)
        return Jet(*v, *g, *H)

    __radd__ = __add__

    def __neg__(self):
        return Jet(-self.vhi, -self.vlo, -self.ghi, -self.glo, -self.Hhi, -self.Hlo)

    def __sub__(self, other):
        return self + (-self._coerce(other))

    def __rsub__(self, other):
        return self._coerce(other) + (-self)

    def __mul__(self, other):
        if not isinstance(other, Jet):
            c = float(other)
            v = _mul(self.vlo, self.vhi, c, c)
            g = _mul(self.glo, self.ghi, c, c)
            H = _mul(self.Hlo, self.Hhi, c, c)
            return Jet(*v, *g, *H)
        a, b = self, other
        v = _mul(a.vlo, a.vhi, b.vlo, b.vhi)
        g = _add(*_mul(a.vlo, a.vhi, b.glo, b.ghi), *_mul(b.vlo, b.vhi, a.glo, a.ghi))
        H = _add(*_mul(a.vlo, a.vhi, b.Hlo, b.Hhi), *_mul(b.vlo, b.vhi, a.Hlo, a.Hhi))
        cross = _mul(a.glo[:, None], a.ghi[:, None], b.glo[None, :], b.ghi[None, :])
        cross = _add(*cross, cross[0].T, cross[1].T)
        H = _add(*H, *cross)
        return Jet(*v, *g, *H)

    __rmul__ = __mul__

    def _apply(self, f, d1, d2) -> "Jet":
        """``phi(self)`` for ``phi`` with value, first and second derivative ranges
        ``f, d1, d2`` (intervals) over ``[v]``: the chain rule on intervals."""
        g = _mul(d1[0], d1[1], self.glo, self.ghi)
        outer = _mul(self.glo[:, None], self.ghi[:, None], self.glo[None, :], self.ghi[None, :])
        H = _add(*_mul(d1[0], d1[1], self.Hlo, self.Hhi), *_mul(d2[0], d2[1], *outer))
        return Jet(f[0], f[1], *g, *H)

    def __truediv__(self, other):
        if isinstance(other, Jet):
            return self * other.reciprocal()
        return self * (1.0 / float(other))

    def __rtruediv__(self, other):
        return self.reciprocal() * float(other)

    def reciprocal(self) -> "Jet":
        lo, hi = self.vlo, self.vhi
        if lo <= 0.0 <= hi:
            raise ZeroDivisionError(f"division by an interval that holds 0: [{lo:g}, {hi:g}]")
        f = _out(min(1 / lo, 1 / hi), max(1 / lo, 1 / hi))
        inv2 = _mul(*f, *f)
        inv3 = _mul(*inv2, *f)
        return self._apply(f, (-inv2[1], -inv2[0]), _out(2 * inv3[0], 2 * inv3[1]))

    def __pow__(self, k: int):
        if int(k) != k or k < 0:
            raise ValueError("jets take non-negative integer powers only")
        out = self._constant(1.0)
        for _ in range(int(k)):
            out = out * self
        return out

    def sin(self) -> "Jet":
        s, c = _sin_range(self.vlo, self.vhi), _cos_range(self.vlo, self.vhi)
        return self._apply(s, c, (-s[1], -s[0]))

    def cos(self) -> "Jet":
        s, c = _sin_range(self.vlo, self.vhi), _cos_range(self.vlo, self.vhi)
        return self._apply(c, (-s[1], -s[0]), (-c[1], -c[0]))

    def sqrt(self) -> "Jet":
        lo, hi = self.vlo, self.vhi
        if lo <= 0.0:
            raise ValueError(f"sqrt of an interval that reaches 0: [{lo:g}, {hi:g}]")
        r = _out(math.sqrt(lo), math.sqrt(hi), 2)
        d1 = _out(0.5 / r[1], 0.5 / r[0])
        cube = _mul(*_mul(*r, *r), *r)
        d2 = _out(-0.25 / cube[0], -0.25 / cube[1])
        return self._apply(r, d1, d2)

    def tan(self) -> "Jet":
        return self.sin() / self.cos()

    def hessian_abs(self) -> np.ndarray:
        """Elementwise ``max |H_jk|`` over the box."""
        return np.maximum(np.abs(self.Hlo), np.abs(self.Hhi))

    def gradient_mid(self) -> np.ndarray:
        return 0.5 * (self.glo + self.ghi)

    def gradient_radius(self) -> np.ndarray:
        return 0.5 * (self.ghi - self.glo)


class _IntervalOps:
    """The ``ops`` a model's ``dynamics`` is written against, for jets (and floats)."""

    @staticmethod
    def _unary(name, x):
        if isinstance(x, Jet):
            return getattr(x, name)()
        return getattr(math, name)(float(x))

    def sin(self, x):
        return self._unary("sin", x)

    def cos(self, x):
        return self._unary("cos", x)

    def tan(self, x):
        return self._unary("tan", x)

    def sqrt(self, x):
        return self._unary("sqrt", x)


INTERVAL_OPS = _IntervalOps()


def box_jets(lo: np.ndarray, hi: np.ndarray) -> list[Jet]:
    """One jet per coordinate of the box ``[lo, hi]``."""
    n = len(lo)
    return [Jet.variable(k, float(lo[k]), float(hi[k]), n) for k in range(n)]


def as_jet(value, n_vars: int) -> Jet:
    """A row of a model's dynamics that came out as a plain number (a constant)."""
    if isinstance(value, Jet):
        return value
    z, Z = np.zeros(n_vars), np.zeros((n_vars, n_vars))
    return Jet(float(value), float(value), z, z.copy(), Z, Z.copy())
