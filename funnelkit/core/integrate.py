"""The classical fourth-order Runge-Kutta step, shared by the flight's plant
(:mod:`funnelkit.online.simulation.simulate`, one state as a list of floats) and
the Monte Carlo check (:mod:`funnelkit.offline.verify`, a batch of states as an
array).  One formula for both, in one operation order, so a state integrated
either way gets the same bits."""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

#: ``f(x, stage)``: the derivative at state ``x`` and stage time ``stage`` half
#: steps after the step's start (0, 1 or 2).
Derivative = Callable[[object, int], object]


def _moved(x, scale: float, k):
    """``x + scale * k``, elementwise."""
    if isinstance(x, np.ndarray):
        return x + scale * k
    return [a + scale * b for a, b in zip(x, k)]


def rk4_step(f: Derivative, x: np.ndarray | Sequence[float], h: float):
    """``x`` advanced by one RK4 step of ``h`` seconds of ``x' = f(x, stage)``.

    ``x`` is an array (any shape ``f`` accepts; the result is an array) or a
    sequence of floats (the result is a list, computed with Python floats: the
    fast path for one small state)."""
    half = 0.5 * h
    k1 = f(x, 0)
    k2 = f(_moved(x, half, k1), 1)
    k3 = f(_moved(x, half, k2), 1)
    k4 = f(_moved(x, h, k3), 2)
    sixth = h / 6.0
    if isinstance(x, np.ndarray):
        return x + sixth * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    return [a + sixth * (b + 2.0 * c + 2.0 * d + e) for a, b, c, d, e in zip(x, k1, k2, k3, k4)]
