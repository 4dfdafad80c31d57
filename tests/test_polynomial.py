"""funnelkit.core.polynomial against numpy evaluation at random points.

Evaluation is first checked on polynomials written out by hand; after that,
every operation (sums, products, substitution, lifting, the Gram and
multiplier operators, the residual's Gram matrix) is checked by evaluating
both sides at random points.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from funnelkit.core.polynomial import (
    MonomialBasis,
    Polynomial,
    gram_matrix_operator,
    lift,
    multiplier_operator,
    residual_gram,
    sos_multiplier_operator,
)

#: Evaluations of the same polynomial by two routes agree to rounding (relative).
EVAL_RTOL = 1e-11
POINTS = 25
SEEDS = range(6)


def random_polynomial(rng, n_vars: int, degree: int, terms: int = 8) -> Polynomial:
    exponents = MonomialBasis(n_vars, degree).exponents
    chosen = rng.choice(len(exponents), size=min(terms, len(exponents)), replace=False)
    return Polynomial({exponents[k]: float(rng.normal()) for k in chosen}, n_vars)


def monomials(basis: MonomialBasis, z: np.ndarray) -> np.ndarray:
    """``m(z)`` (points, len(basis)) evaluated directly from the exponents."""
    return np.stack([np.prod(z ** np.array(e), axis=-1) for e in basis.exponents], axis=-1)


def close(a, b):
    np.testing.assert_allclose(a, b, rtol=EVAL_RTOL, atol=EVAL_RTOL * (1 + np.max(np.abs(b))))


def test_evaluation_of_polynomials_written_by_hand():
    x, y, z = (Polynomial.variable(k, 3) for k in range(3))
    p = 3.0 + 2.0 * x - y * y * z + 0.5 * x * x * x
    points = np.random.default_rng(0).normal(size=(POINTS, 3))
    X, Y, Z = points.T
    close(p(points), 3.0 + 2.0 * X - Y**2 * Z + 0.5 * X**3)
    assert p.degree == 3
    assert p.coefficient((0, 2, 1)) == -1.0 and p.coefficient((1, 1, 0)) == 0.0
    assert p(points.reshape(5, 5, 3)).shape == (5, 5)  # batched over leading axes
    close(Polynomial.constant(-1.5, 3)(points), np.full(POINTS, -1.5))


@pytest.mark.parametrize("seed", SEEDS)
def test_linear_and_quadratic_constructors(seed):
    rng = np.random.default_rng(seed)
    n = 4
    z = rng.normal(size=(POINTS, n))
    c = rng.normal(size=3)
    close(Polynomial.linear(c, n)(z), z[:, :3] @ c)  # fewer coefficients than variables
    M = rng.normal(size=(n, n))  # not symmetric: z'Mz uses only its symmetric part
    close(Polynomial.quadratic_form(M)(z), np.einsum("ki,ij,kj->k", z, M, z))


@pytest.mark.parametrize("seed", SEEDS)
def test_sums_differences_and_products(seed):
    rng = np.random.default_rng(seed)
    n = 3
    p, q = random_polynomial(rng, n, 3), random_polynomial(rng, n, 2)
    z = rng.normal(size=(POINTS, n))
    P, Q = p(z), q(z)
    close((p + q)(z), P + Q)
    close((p - q)(z), P - Q)
    close((-p)(z), -P)
    close((p * q)(z), P * Q)
    close((q * q * q)(z), Q**3)
    close((2.5 * p + 1.0)(z), 2.5 * P + 1.0)
    close((1.0 - p)(z), 1.0 - P)
    close((p * np.float64(-0.5))(z), -0.5 * P)
    assert (p * q).degree <= p.degree + q.degree
    assert not (p - p).terms  # zero coefficients are dropped


def test_polynomials_in_different_variables_do_not_mix():
    with pytest.raises(ValueError):
        Polynomial.variable(0, 2) + Polynomial.variable(0, 3)


@pytest.mark.parametrize("seed", SEEDS)
def test_linear_substitution(seed):
    """``p.substitute_linear(T)(w) = p(T w)``, also for a non-square ``T``."""
    rng = np.random.default_rng(seed)
    p = random_polynomial(rng, 4, 4, terms=12)
    for n_new in (4, 2, 5):
        T = rng.normal(size=(4, n_new))
        w = rng.normal(size=(POINTS, n_new))
        close(p.substitute_linear(T)(w), p(w @ T.T))


@pytest.mark.parametrize("seed", SEEDS)
def test_lift_places_the_variables(seed):
    rng = np.random.default_rng(seed)
    p = random_polynomial(rng, 2, 3)
    z = rng.normal(size=(POINTS, 5))
    close(lift(p, 5, offset=2)(z), p(z[:, 2:4]))


@pytest.mark.parametrize("n, degree", [(1, 3), (2, 2), (3, 4), (4, 4)])
def test_monomial_basis(n, degree):
    basis = MonomialBasis(n, degree)
    assert len(basis) == math.comb(n + degree, degree)
    assert len(set(basis.exponents)) == len(basis)
    degrees = [sum(e) for e in basis.exponents]
    assert degrees == sorted(degrees) and max(degrees) == degree  # graded
    assert all(basis.index[e] == k for k, e in enumerate(basis.exponents))
    rng = np.random.default_rng(n)
    c = rng.normal(size=len(basis))
    z = rng.normal(size=(POINTS, n))
    poly = basis.polynomial(c)
    close(poly(z), monomials(basis, z) @ c)
    np.testing.assert_array_equal(poly.to_vector(basis), c)


def test_to_vector_refuses_a_monomial_outside_the_basis():
    x = Polynomial.variable(0, 2)
    with pytest.raises(ValueError, match="outside the basis"):
        (x * x * x).to_vector(MonomialBasis(2, 2))


@pytest.mark.parametrize("n, half", [(2, 1), (3, 2), (4, 1)])
def test_gram_operator_gives_the_coefficients_of_mGm(n, half):
    rng = np.random.default_rng(10 + n)
    low, full = MonomialBasis(n, half), MonomialBasis(n, 2 * half)
    G = rng.normal(size=(len(low), len(low)))
    z = rng.normal(size=(POINTS, n))
    m = monomials(low, z)
    coeffs = gram_matrix_operator(n, half) @ G.ravel()
    close(full.polynomial(coeffs)(z), np.einsum("ka,ab,kb->k", m, G, m))


@pytest.mark.parametrize("seed", SEEDS)
def test_multiplier_operators(seed):
    rng = np.random.default_rng(seed)
    n = 3
    q = random_polynomial(rng, n, 2)
    z = rng.normal(size=(POINTS, n))
    target = MonomialBasis(n, 4)
    # coeffs(L q) for a multiplier L of degree <= 2 given by its coefficients.
    l_basis = MonomialBasis(n, 2)
    coefficients = rng.normal(size=len(l_basis))
    product = target.polynomial(multiplier_operator(q, 2, target) @ coefficients)
    close(product(z), l_basis.polynomial(coefficients)(z) * q(z))
    # coeffs((m'Gm) q) for m of degree <= 1.
    half = MonomialBasis(n, 1)
    G = rng.normal(size=(len(half), len(half)))
    m = monomials(half, z)
    product = target.polynomial(sos_multiplier_operator(q, 1, target) @ G.ravel())
    close(product(z), np.einsum("ka,ab,kb->k", m, G, m) * q(z))


@pytest.mark.parametrize("n, half", [(2, 1), (3, 2), (4, 2)])
def test_residual_gram_reproduces_the_residual(n, half):
    """``m' R m`` is the residual polynomial and ``R`` is symmetric, which is what
    the certificate check's ``eig_min(G) >= ||R||_2`` needs."""
    rng = np.random.default_rng(20 + n)
    full, low = MonomialBasis(n, 2 * half), MonomialBasis(n, half)
    residual = rng.normal(size=len(full))
    R = residual_gram(n, half, residual)
    np.testing.assert_array_equal(R, R.T)
    z = rng.normal(size=(POINTS, n))
    m = monomials(low, z)
    close(np.einsum("ka,ab,kb->k", m, R, m), full.polynomial(residual)(z))
