"""The shared RK4 step: fourth order against closed forms, and the same bits
for a state given as a list of floats (the flight) or as an array (Monte Carlo)."""

from __future__ import annotations

import math

import numpy as np

from funnelkit.core.integrate import rk4_step

#: One RK4 step of x' = x from 1 has the error of the 4th-order Taylor polynomial.
TAYLOR_TOL = 1e-15


def test_one_step_of_exponential_growth_is_the_fourth_order_taylor_polynomial():
    for h in (0.1, 0.01):
        (x,) = rk4_step(lambda x, _stage: x, [1.0], h)
        assert abs(x - sum(h**k / math.factorial(k) for k in range(5))) < TAYLOR_TOL


def test_the_error_falls_as_the_fourth_power_of_the_step():
    """x' = -t x (stage times from the stage index), x(0) = 1: x(1) = exp(-1/2)."""
    errors = []
    for steps in (10, 20, 40):
        h, x = 1.0 / steps, np.array([1.0])
        for k in range(steps):
            x = rk4_step(lambda y, stage, k=k, h=h: -(k + stage / 2) * h * y, x, h)
        errors.append(abs(float(x[0]) - math.exp(-0.5)))
    for coarse, fine in zip(errors, errors[1:]):
        assert 14.0 < coarse / fine < 18.0


def test_a_list_and_an_array_give_the_same_bits():
    rng = np.random.default_rng(0)
    A = rng.normal(size=(4, 4))
    x = rng.normal(size=4)

    def f_list(y, stage):
        return [math.sin(v) + stage * float(a @ y) for v, a in zip(y, A)]

    def f_array(y, stage):
        return np.array([math.sin(v) + stage * float(a @ np.asarray(y)) for v, a in zip(y, A)])

    from_list = np.array(rk4_step(f_list, [float(v) for v in x], 0.03))
    from_array = rk4_step(f_array, x.copy(), 0.03)
    assert np.array_equal(from_list, from_array)
