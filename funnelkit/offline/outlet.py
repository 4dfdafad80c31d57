"""Bending a swept funnel's outlet into the common inlet (``funnel.outlet_fit``),
and capping the sweep's steps (``funnel.max_step``).

Every funnel of a translation-placed library starts from the same trim inlet
``{xbar' M_0 xbar <= 1}``, so funnel ``j`` may follow funnel ``i`` under
condition (4) exactly when ``i``'s outlet, projected over the coordinates the
placement does not move, lies in the inlet's projection.  That projection is
``{y' A y <= 1}`` with ``A`` the Schur complement
``((M_0^-1)_kk)^-1`` (``k`` the kept coordinates), and the set of full states
whose kept part lies in it is the cylinder ``{xbar' P xbar <= 1}``,
``P = E_k' A E_k``.  For centred ellipsoids ``{xbar' M xbar <= 1}`` lies in that
cylinder if and only if ``M >= P`` (both are quadratic forms; ``P`` is PSD),
so the condition is one linear matrix inequality on the last shape.  The sweep
imposes ``M(t_b) >= sigma(t_b) P / fit^2`` with ``sigma`` rising linearly
from 0 to 1 over the last ``outlet_ramp`` seconds, so that the shape is bent
over many intervals, each within the step shell.  Nothing of the certificate
changes: the bound is one more constraint on the shape the program may pick,
and the library's composability is decided afterwards, exactly, by
:mod:`funnelkit.offline.composability`.
"""

from __future__ import annotations

import math

import numpy as np

from funnelkit.offline.sweep import _step_length


def inlet_cylinder(M_0: np.ndarray, keep: np.ndarray) -> np.ndarray:
    """``P`` with ``{xbar' P xbar <= 1}`` the states whose ``keep`` part lies in
    the projection of ``{xbar' M_0 xbar <= 1}`` onto ``keep``."""
    keep = np.asarray(keep, bool)
    A = np.linalg.inv(np.linalg.inv(M_0)[np.ix_(keep, keep)])
    P = np.zeros_like(M_0, dtype=float)
    P[np.ix_(keep, keep)] = 0.5 * (A + A.T)
    return P


def outlet_floor(P: np.ndarray, fit: float, ramp: float, t_b: float, t_end: float):
    """The bound ``M(t_b) >= floor`` at ``t_b`` (None before the ramp starts)."""
    sigma = (t_b - (t_end - ramp)) / ramp
    if sigma <= 0.0:
        return None
    return min(sigma, 1.0) / fit**2 * P


def capped_step(t_a: float, h_next: float, knots: np.ndarray, max_step: float | None) -> float:
    """The sweep's next step (:func:`funnelkit.offline.sweep._step_length`), at
    most ``max_step`` long: a step that would exceed it, by running to the next
    knot, is cut into equal pieces."""
    if max_step is None:
        return _step_length(t_a, h_next, knots)
    h = _step_length(t_a, min(h_next, max_step), knots)
    if h > max_step:
        h = h / math.ceil(h / max_step * (1.0 - 1e-12))
    return h
