"""Disturbances for the true plant: a member of the model's uncertainty set at
every instant (:class:`funnelkit.models.uncertainty.UncertaintySet`): for the
plane the speed ``v(t)`` and the wind ``w(t)``, for the quadrotor the
disturbance acceleration ``d(t)``.

Modes: ``zero`` (the nominal value), ``random`` (a smooth random process),
``right`` / ``left`` (random, with the disturbance biased to the right / left
of the direction of progress, as in the paper's Figure 4: +x / -x for the
plane flying +y, down / up for the quadrotor flying +x), ``adversarial`` (at
each instant the member that makes the current funnel's ``V`` grow fastest).
Smooth processes are sums of sinusoids with random phases and weights summing
to one, so they stay in ``[-1, 1]`` by construction; the seed fixes them.
"""

from __future__ import annotations

import math

import numpy as np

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


def right_of(progress_axis: int, dimension: int = 2, vertical_axis: int | None = None
             ) -> np.ndarray:
    """The unit vector to the right of the direction of progress: clockwise by 90
    degrees in the plane; in 3-D, ``forward x up`` (horizontal, to the right seen
    from above)."""
    forward = np.zeros(dimension)
    forward[progress_axis] = 1.0
    if dimension == 2:
        return np.array([forward[1], -forward[0]])
    up = np.zeros(3)
    up[vertical_axis] = 1.0
    return np.cross(forward, up)


class Wind:
    """``theta(t, x, flying)``: the model's uncertainty in the world frame.

    ``flying`` is ``(track, tau)``: the :class:`tracking.PlacedTrack` being
    flown and its internal time (only the adversarial mode uses it).
    """

    def __init__(self, mode: str, model, seed: int, correlation_s: float = 0.5,
                 bias: float = 0.6):
        if mode not in WIND_MODES:
            raise ValueError(f"unknown wind mode {mode!r}")
        self.mode = mode
        self.model = model
        self.set = model.uncertainty
        self.bias = bias
        rng = np.random.default_rng(seed)
        self.signals = [SmoothSignal(rng, correlation_s) for _ in range(self.set.dim)]
        if self.set.disturbance_dim == 3:  # a 3-D vector: right of progress, seen from above
            side = right_of(model.progress_axis, 3, model.vertical_axis)
        else:
            side = right_of(model.progress_axis)
        self.push = side if mode == "right" else -side if mode == "left" else None

    def theta(self, t: float, x, flying=None) -> tuple[float, ...]:
        if self.mode == "zero":
            return tuple(float(v) for v in self.set.nominal)
        if self.mode == "adversarial":
            return self._adversarial(x, flying)
        s = [signal(t) for signal in self.signals]
        return tuple(float(v) for v in self.set.from_signals(s, self.push, self.bias))

    def _adversarial(self, x, flying):
        if flying is None:
            return tuple(float(v) for v in self.set.nominal)
        track, tau = flying
        _, _, g, x_own = track.evaluate(x, tau)  # g = dV/dx in the own frame
        # d(Vdot)/dtheta in the own frame: V grows fastest at the set's maximiser.
        gain = self.model.uncertainty_gain(x_own).T @ g
        theta = self.set.maximise(gain)
        # The disturbance is a vector of the position plane: turn it into the world.
        d = self.set.disturbance_slice
        if self.set.disturbance == "disc" and not np.any(gain[d]):
            theta[d] = 0.0  # V does not depend on it here: no push (at the funnel's centre)
        elif np.any(theta[d]):
            theta[d] = track.placement.vector_to_world(theta[d])
        return tuple(float(v) for v in theta)
