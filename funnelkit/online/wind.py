"""Disturbances for the true plant: speed ``v(t)`` and wind ``w(t)`` inside the
library's bounds (``v in [v_min, v_max]``; wind in the disc of radius
``max(|wind_min|, |wind_max|)`` or in ``[wind_min, wind_max] x {0}``).

Modes: ``zero`` (nominal speed, no wind), ``random`` (a smooth random process),
``right`` / ``left`` (random, biased towards +x / -x, as in the paper's
Figure 4), ``adversarial`` (at each instant the bounded speed and wind that
make the current funnel's ``V`` grow fastest).  Smooth processes are sums of
sinusoids with random phases and weights summing to one, so they stay in
``[-1, 1]`` by construction; the seed fixes them.
"""

from __future__ import annotations

import math

import numpy as np

from funnelkit.models import UncertaintyBounds

WIND_MODES = ("zero", "random", "right", "left", "adversarial")
#: Sinusoids per smooth random signal.
COMPONENTS = 6


class SmoothSignal:
    """``sum_j a_j sin(omega_j t + phi_j)`` with ``sum_j |a_j| = 1``: smooth, in [-1, 1]."""

    def __init__(self, rng: np.random.Generator, correlation_s: float):
        a = rng.uniform(0.2, 1.0, COMPONENTS)
        self.a = a / a.sum()
        self.omega = 2.0 * math.pi * rng.uniform(0.05, 1.0, COMPONENTS) / correlation_s
        self.phi = rng.uniform(0.0, 2.0 * math.pi, COMPONENTS)

    def __call__(self, t: float) -> float:
        return float(np.dot(self.a, np.sin(self.omega * t + self.phi)))


class Wind:
    """``theta(t, x, flying) -> (v, w_x, w_y)`` in the world frame.

    ``flying`` is ``(track, tau)``: the :class:`tracking.PlacedTrack` being
    flown and its internal time (only the adversarial mode uses it).
    """

    def __init__(
        self,
        mode: str,
        bounds: UncertaintyBounds,
        seed: int,
        correlation_s: float = 0.5,
        bias: float = 0.6,
    ):
        if mode not in WIND_MODES:
            raise ValueError(f"unknown wind mode {mode!r}")
        self.mode = mode
        self.bounds = bounds
        self.bias = bias
        rng = np.random.default_rng(seed)
        self.signals = [SmoothSignal(rng, correlation_s) for _ in range(3)]

    def theta(self, t: float, x, flying=None) -> tuple[float, float, float]:
        b = self.bounds
        if self.mode == "zero":
            return b.v_nominal, 0.0, 0.0
        if self.mode == "adversarial":
            return self._adversarial(x, flying)
        s_v, s_1, s_2 = (signal(t) for signal in self.signals)
        v = 0.5 * (b.v_min + b.v_max) + 0.5 * (b.v_max - b.v_min) * s_v
        if self.mode == "random":
            if b.wind_set == "disc":  # (s_1, s_2) / sqrt(2) lies in the unit disc
                return v, b.wind_radius * s_1 / math.sqrt(2.0), b.wind_radius * s_2 / math.sqrt(2.0)
            return v, 0.5 * (b.wind_min + b.wind_max) + 0.5 * (b.wind_max - b.wind_min) * s_1, 0.0
        side = 1.0 if self.mode == "right" else -1.0
        push = self.bias + (1.0 - self.bias) * s_1  # in [2 bias - 1, 1]
        if b.wind_set == "disc":  # |w| <= |w_x| + (radius - |w_x|) = radius
            wx = side * b.wind_radius * push
            return v, wx, (b.wind_radius - abs(wx)) * s_2
        edge = b.wind_max if side > 0 else b.wind_min
        return v, edge * push, 0.0

    def _adversarial(self, x, flying):
        b = self.bounds
        if flying is None:
            return b.v_nominal, 0.0, 0.0
        track, tau = flying
        _, _, g, x_own = track.evaluate(x, tau)  # g = dV/dx in the own frame
        psi = x_own[2]
        # d(Vdot)/dv and d(Vdot)/dw (world wind): V grows fastest at the extremes.
        g_v = -g[0] * math.cos(psi) + g[1] * math.sin(psi)
        g_w = track.placement.vector_to_world(g[:2])
        v = b.v_max if g_v > 0 else b.v_min
        if b.wind_set == "disc":
            norm = math.hypot(g_w[0], g_w[1])
            if norm == 0.0:
                return v, 0.0, 0.0
            return v, b.wind_radius * g_w[0] / norm, b.wind_radius * g_w[1] / norm
        return v, (b.wind_max if g_w[0] > 0 else b.wind_min), 0.0
