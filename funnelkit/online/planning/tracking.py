"""One placed funnel evaluated along a flight, fast: the simulation asks for
``V/rho``, the control and ``dV/dx`` thousands of times per second of flight.
The interpolation weights are the funnel's own
(:meth:`~funnelkit.library.types.derived.DerivedFunnel.weights`, as
:meth:`Funnel.interpolate` uses them; heading difference wrapped), one lookup
per call."""

from __future__ import annotations

import math

import numpy as np

from funnelkit.library.types import Funnel
from funnelkit.online.planning.placement import Placement


class PlacedTrack:
    """Funnel ``funnel`` placed by ``placement`` (states in the world frame)."""

    def __init__(self, funnel: Funnel, placement: Placement):
        self.funnel = funnel
        self.placement = placement
        self.weights = funnel.derived.weights
        self.angular = [k for k, a in enumerate(funnel.angular) if a]
        # The own frame turns by -sense * turn (the plane's +turn).
        angle = -placement.sense * placement.turn
        self.cos, self.sin = math.cos(angle), math.sin(angle)
        self.vectors = placement.vectors if placement.turn != 0.0 else ()
        # The coordinates beyond the turned pair only shift (a 3-D workspace's vertical).
        self.shift = [(k, placement.start[k] - placement.position[k])
                      for k in range(2, len(placement.start))]

    def own(self, x) -> np.ndarray:
        """World state -> own frame (see :mod:`placement`)."""
        p = self.placement
        rx, ry = x[0] - p.position[0], x[1] - p.position[1]
        out = np.array(x, dtype=float)
        out[0] = self.cos * rx - self.sin * ry + p.start[0]
        out[1] = self.sin * rx + self.cos * ry + p.start[1]
        for k, offset in self.shift:
            out[k] = x[k] + offset
        if p.heading is not None:
            out[p.heading] = x[p.heading] - p.turn
        for i, j in self.vectors:
            out[i] = self.cos * x[i] - self.sin * x[j]
            out[j] = self.sin * x[i] + self.cos * x[j]
        return out

    def evaluate(self, x, tau: float):
        """``(V/rho, u, dV/dx (own frame), own state)`` at world state ``x``, time ``tau``."""
        f = self.funnel
        i, a = self.weights(tau)
        b = 1.0 - a
        own = self.own(x)
        xbar = own - (b * f.x0[i] + a * f.x0[i + 1])
        for k in self.angular:
            xbar[k] = math.remainder(xbar[k], 2.0 * math.pi)
        S = b * f.S[i] + a * f.S[i + 1]
        Sx = S @ xbar
        rho = b * f.rho[i] + a * f.rho[i + 1]
        u = (b * f.u0[i] + a * f.u0[i + 1]) - (b * f.K[i] + a * f.K[i + 1]) @ xbar
        return float(xbar @ Sx) / float(rho), u, 2.0 * Sx, own
