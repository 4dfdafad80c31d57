"""A small sparse multivariate polynomial, enough for SOS bookkeeping.

Pure numpy and Python (the online side may import it).  A polynomial is a
mapping from exponent tuples to float coefficients.
"""

from __future__ import annotations

import itertools
from functools import lru_cache

import numpy as np


class Polynomial:
    __slots__ = ("terms", "n_vars")

    def __init__(self, terms: dict[tuple[int, ...], float], n_vars: int):
        self.terms = {e: c for e, c in terms.items() if c != 0.0}
        self.n_vars = n_vars

    # -- constructors -------------------------------------------------------
    @classmethod
    def constant(cls, value: float, n_vars: int) -> Polynomial:
        return cls({(0,) * n_vars: float(value)}, n_vars)

    @classmethod
    def variable(cls, index: int, n_vars: int) -> Polynomial:
        exponent = [0] * n_vars
        exponent[index] = 1
        return cls({tuple(exponent): 1.0}, n_vars)

    @classmethod
    def linear(cls, coefficients, n_vars: int | None = None) -> Polynomial:
        coefficients = np.asarray(coefficients, dtype=float)
        n = len(coefficients) if n_vars is None else n_vars
        terms = {}
        for k, c in enumerate(coefficients):
            e = [0] * n
            e[k] = 1
            terms[tuple(e)] = float(c)
        return cls(terms, n)

    @classmethod
    def quadratic_form(cls, M: np.ndarray) -> Polynomial:
        """``z' M z`` for a square matrix ``M``."""
        n = M.shape[0]
        terms: dict[tuple[int, ...], float] = {}
        for i in range(n):
            for j in range(n):
                e = [0] * n
                e[i] += 1
                e[j] += 1
                key = tuple(e)
                terms[key] = terms.get(key, 0.0) + float(M[i, j])
        return cls(terms, n)

    # -- arithmetic -----------------------------------------------------------
    def __add__(self, other) -> Polynomial:
        other = self._coerce(other)
        terms = dict(self.terms)
        for e, c in other.terms.items():
            terms[e] = terms.get(e, 0.0) + c
        return Polynomial(terms, self.n_vars)

    __radd__ = __add__

    def __neg__(self) -> Polynomial:
        return Polynomial({e: -c for e, c in self.terms.items()}, self.n_vars)

    def __sub__(self, other) -> Polynomial:
        return self + (-self._coerce(other))

    def __rsub__(self, other) -> Polynomial:
        return self._coerce(other) - self

    def __mul__(self, other) -> Polynomial:
        if isinstance(other, (int, float, np.floating)):
            return Polynomial({e: c * float(other) for e, c in self.terms.items()}, self.n_vars)
        other = self._coerce(other)
        terms: dict[tuple[int, ...], float] = {}
        for e1, c1 in self.terms.items():
            for e2, c2 in other.terms.items():
                key = tuple(a + b for a, b in zip(e1, e2))
                terms[key] = terms.get(key, 0.0) + c1 * c2
        return Polynomial(terms, self.n_vars)

    __rmul__ = __mul__

    def _coerce(self, other) -> Polynomial:
        if isinstance(other, Polynomial):
            if other.n_vars != self.n_vars:
                raise ValueError("polynomials in different numbers of variables")
            return other
        return Polynomial.constant(float(other), self.n_vars)

    # -- queries ----------------------------------------------------------
    @property
    def degree(self) -> int:
        return max((sum(e) for e in self.terms), default=0)

    def coefficient(self, exponent) -> float:
        return self.terms.get(tuple(exponent), 0.0)

    def __call__(self, z) -> np.ndarray:
        """Evaluate at points ``z (..., n_vars)``."""
        z = np.asarray(z, dtype=float)
        out = np.zeros(z.shape[:-1])
        for e, c in self.terms.items():
            out = out + c * np.prod(z ** np.array(e), axis=-1)
        return out

    def substitute_linear(self, T: np.ndarray) -> Polynomial:
        """``p(T z)``: the same polynomial in new variables ``z`` with ``x = T z``."""
        n_new = T.shape[1]
        images = [Polynomial.linear(T[k], n_new) for k in range(self.n_vars)]
        powers = [[Polynomial.constant(1.0, n_new)] for _ in range(self.n_vars)]
        result = Polynomial.constant(0.0, n_new)
        for e, c in self.terms.items():
            term = Polynomial.constant(c, n_new)
            for k, power in enumerate(e):
                while len(powers[k]) <= power:
                    powers[k].append(powers[k][-1] * images[k])
                if power:
                    term = term * powers[k][power]
            result = result + term
        return result

    def to_vector(self, basis: MonomialBasis) -> np.ndarray:
        vector = np.zeros(len(basis))
        for e, c in self.terms.items():
            try:
                vector[basis.index[e]] += c
            except KeyError:
                raise ValueError(f"monomial {e} is outside the basis of degree {basis.degree}")
        return vector

    def __repr__(self) -> str:
        return f"Polynomial({len(self.terms)} terms, degree {self.degree})"


class MonomialBasis:
    """All monomials of degree <= ``degree`` in ``n_vars`` variables, graded order."""

    def __init__(self, n_vars: int, degree: int):
        self.n_vars = n_vars
        self.degree = degree
        self.exponents = _exponents(n_vars, degree)
        self.index = {e: k for k, e in enumerate(self.exponents)}

    def __len__(self) -> int:
        return len(self.exponents)

    def polynomial(self, coefficients) -> Polynomial:
        return Polynomial({e: float(c) for e, c in zip(self.exponents, coefficients)}, self.n_vars)


@lru_cache(maxsize=None)
def _exponents(n_vars: int, degree: int) -> tuple[tuple[int, ...], ...]:
    out = []
    for d in range(degree + 1):
        for combo in itertools.combinations_with_replacement(range(n_vars), d):
            e = [0] * n_vars
            for k in combo:
                e[k] += 1
            out.append(tuple(e))
    return tuple(out)


@lru_cache(maxsize=None)
def gram_map(n_vars: int, half_degree: int) -> tuple[np.ndarray, np.ndarray]:
    """Sparse structure of ``m' G m`` for the monomials ``m`` of degree <= half_degree.

    Returns ``(rows, cols)``: entry ``G[a, b]`` (flattened row-major, ``a*len(m)+b``)
    contributes to coefficient ``rows[k]`` of the basis of degree ``2*half_degree``.
    """
    half = MonomialBasis(n_vars, half_degree)
    full = MonomialBasis(n_vars, 2 * half_degree)
    m = len(half)
    rows, cols = [], []
    for a, ea in enumerate(half.exponents):
        for b, eb in enumerate(half.exponents):
            rows.append(full.index[tuple(x + y for x, y in zip(ea, eb))])
            cols.append(a * m + b)
    return np.array(rows), np.array(cols)


def gram_matrix_operator(n_vars: int, half_degree: int) -> np.ndarray:
    """Dense matrix P with ``coeffs(m' G m) = P @ G.reshape(-1)``."""
    rows, cols = gram_map(n_vars, half_degree)
    m = len(MonomialBasis(n_vars, half_degree))
    full = MonomialBasis(n_vars, 2 * half_degree)
    P = np.zeros((len(full), m * m))
    P[rows, cols] = 1.0
    return P


def multiplier_operator(q: Polynomial, multiplier_degree: int, target: MonomialBasis) -> np.ndarray:
    """Matrix M with ``coeffs(L q) = M @ l`` for ``L`` of degree <= multiplier_degree."""
    basis = MonomialBasis(q.n_vars, multiplier_degree)
    M = np.zeros((len(target), len(basis)))
    for k, e in enumerate(basis.exponents):
        for eq, c in q.terms.items():
            M[target.index[tuple(a + b for a, b in zip(e, eq))], k] += c
    return M


def sos_multiplier_operator(q: Polynomial, half_degree: int, target: MonomialBasis) -> np.ndarray:
    """Matrix M with ``coeffs((m' G m) q) = M @ G.ravel()`` for ``m`` of degree <= half_degree."""
    half = MonomialBasis(q.n_vars, half_degree)
    m = len(half)
    M = np.zeros((len(target), m * m))
    for a, ea in enumerate(half.exponents):
        for b, eb in enumerate(half.exponents):
            for eq, c in q.terms.items():
                key = tuple(x + y + z for x, y, z in zip(ea, eb, eq))
                M[target.index[key], a * m + b] += c
    return M


def lift(p: Polynomial, n_vars: int, offset: int = 0) -> Polynomial:
    """The same polynomial in ``n_vars`` variables, its own placed from ``offset``."""
    terms = {}
    for e, c in p.terms.items():
        full = [0] * n_vars
        full[offset : offset + len(e)] = e
        terms[tuple(full)] = c
    return Polynomial(terms, n_vars)


def residual_gram(n_vars: int, half_degree: int, residual: np.ndarray) -> np.ndarray:
    """A symmetric ``R`` with ``m' R m`` equal to the polynomial ``residual``.

    ``residual`` holds coefficients in the basis of degree ``2 * half_degree``
    and ``m`` the monomials of degree <= ``half_degree``.  Each coefficient is
    spread evenly over the Gram entries that produce it, so ``G - R >= 0``
    (checked as ``eig_min(G) >= ||R||_2``) makes an SOS identity with residual
    ``residual`` exact, with no rounding assumption.
    """
    rows, cols = gram_map(n_vars, half_degree)
    full = len(MonomialBasis(n_vars, 2 * half_degree))
    counts = np.bincount(rows, minlength=full)
    m = len(MonomialBasis(n_vars, half_degree))
    R = np.zeros(m * m)
    R[cols] = residual[rows] / counts[rows]
    return R.reshape(m, m)


def trig_taylor(index: int, angle: float, order: int, n_vars: int) -> tuple[Polynomial, Polynomial]:
    """Taylor polynomials of ``cos(angle + p)`` and ``sin(angle + p)`` to ``order``
    in the variable ``p = z[index]`` of ``n_vars`` (the derivatives are the
    angle shifted by quarter turns).  Their joint remainder has modulus at most
    ``|p|^(order+1) / (order+1)!`` (that of ``e^{ip}``)."""
    import math

    p = Polynomial.variable(index, n_vars)
    cos_t = Polynomial.constant(0.0, n_vars)
    sin_t = Polynomial.constant(0.0, n_vars)
    power = Polynomial.constant(1.0, n_vars)
    for k in range(order + 1):
        # d^k/dp^k cos(angle + p) = cos(angle + k pi/2)
        cos_t = cos_t + power * (math.cos(angle + k * math.pi / 2) / math.factorial(k))
        sin_t = sin_t + power * (math.sin(angle + k * math.pi / 2) / math.factorial(k))
        power = power * p
    return cos_t, sin_t
