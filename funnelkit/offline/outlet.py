"""Measuring a swept funnel against the common inlet (``funnel.outlet_target``),
and capping the sweep's steps (``funnel.max_step``).

Every funnel of a translation-placed library starts from the same trim inlet
``{xbar' M_0 xbar <= 1}``, so funnel ``j`` may follow funnel ``i`` under
condition (4) exactly when ``i``'s outlet, projected over the coordinates the
placement does not move, lies in the inlet's projection.  That projection is
``{y' A y <= 1}`` with ``A`` the Schur complement ``((M_0^-1)_kk)^-1`` (``k``
the kept coordinates), and the states whose kept part lies in it form the
cylinder ``{xbar' P xbar <= 1}``, ``P = E_k' A E_k``: for centred ellipsoids,
``{xbar' M xbar <= 1}`` lies in it iff ``M >= P``.  The free shape's objective
``tr(W M^-1)`` with ``W = P + beta W_inv`` (``W_inv`` the invariant target)
measures the funnel mostly in the units of the inlet's projection, so the sweep
keeps small what composability asks for rather than the positions, which the
placement absorbs.  The objective only steers the shape: every interval's
certificate is unchanged, and composability is decided afterwards, exactly,
by :mod:`funnelkit.offline.composability`.  (A hard bound ``M(t) >= sigma(t) P``
ramping in before T was tried: Clarabel failed on it long before it bound.)

The step cap bounds the certificate's chord term: between samples the funnel's
centre follows the nominal's chord, and ``f(x0) - (x0_b - x0_a)/h`` is at most
the collocation's own mismatch plus ``h/2 max |x0''|``.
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
