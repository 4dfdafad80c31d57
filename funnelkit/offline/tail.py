"""A trim tail after a manoeuvre (``funnel.trim_tail``): the nominal continues
in steady flight, so the closed loop has time to contract the funnel back
towards the common inlet before the next manoeuvre may start.

The tail is exact: at the manoeuvre's end state ``x_T`` and the model's
reference input (hover for the quadrotor) every non-position derivative is
zero, so ``x(t) = x_T + (t - T) f(x_T, u_ref)`` solves the dynamics (they do
not depend on the position).  The tail's knots keep the trajectory's spacing.
"""

from __future__ import annotations

import math

import numpy as np

from funnelkit.core.errors import NumericalError
from funnelkit.library.types import Trajectory

#: A state is a trim when its non-position derivatives are at most this (SI units / s).
TRIM_TOL = 1e-9


def append_trim_tail(model, trajectory: Trajectory, seconds: float) -> Trajectory:
    """``trajectory`` followed by ``seconds`` of trim flight (itself when 0);
    NumericalError when its end is not a trim at the reference input."""
    if seconds <= 0.0:
        return trajectory
    x_T, u_ref = trajectory.x[-1], np.asarray(model.input_reference(), float)
    rate = np.asarray(model.dynamics(x_T, u_ref, model.nominal_theta()), float)
    moving = np.zeros(model.n_states, bool)
    moving[list(model.position)] = True
    if np.max(np.abs(rate[~moving])) > TRIM_TOL:
        raise NumericalError(
            f"trajectory '{trajectory.name}'",
            "its end state is not a steady flight at the reference input, so no trim tail "
            "can follow it", hint="end every manoeuvre in trim, or set funnel.trim_tail: 0")
    h = float(np.max(np.diff(trajectory.t)))
    count = max(1, math.ceil(seconds / h - 1e-9))
    tau = np.arange(1, count + 1) * (seconds / count)
    t = np.concatenate([trajectory.t, trajectory.t[-1] + tau])
    x = np.vstack([trajectory.x, x_T + tau[:, None] * rate])
    u = np.vstack([trajectory.u, np.tile(u_ref, (count, 1))])
    return Trajectory(trajectory.name, t, x, u, cost=trajectory.cost,
                      max_defect=trajectory.max_defect)
