"""Sequential composability (section 4.2): which funnels may follow which.

Condition (5): every state of funnel i's outlet must lie in funnel j's inlet
once j is placed at that state's pose, i.e. shifted along the cyclic
coordinates.  After the shift the state's cyclic deviation is zero, so (5)
says: the projection of the outlet onto the non-cyclic coordinates lies in the
slice of the inlet at zero cyclic deviation.  Both are ellipsoids, and the
containment is decided exactly by the S-lemma (:func:`ellipsoid_contains`).

Condition (4), the paper's necessary and sufficient one, asks instead for
the projection of the outlet inside the *projection* of the inlet: some
shifted deviation puts the state in the inlet.  For ellipsoids it is exact
and convex too (:func:`composable_projection`), and the online stage then
places the next funnel at the shift that minimises ``V`` (a linear function
of the non-shifted deviation; :mod:`funnelkit.online.planning.funnels`).
``composability.inlet_set`` says which the library uses.

With a placement that turns the state (``shift-xyz-yaw``: translation in x, y,
z plus a turn about the vertical axis that turns the velocity too), the turn
of a successor is fixed, not optimised: funnel j is placed at funnel i's
*nominal* end pose (its yaw and position), the outlet of i is expressed in j's
frame by the inverse turn, and the inlet test is the projection over
translations (:func:`composable_turned`); the yaw deviation of the outlet is
the inlet's to hold.  Online, a successor is placed so
(:meth:`FunnelGeometry.place_after`).

For comparison, :func:`composable_fixed` asks for the whole outlet inside the
inlet placed at i's nominal end pose (no shift to the actual state).
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import minimize_scalar

from funnelkit.core.arrays import wrap_angle
from funnelkit.library.types import Funnel

#: Containment is accepted when the S-lemma matrix has eigenvalue >= -tol.
CONTAINMENT_TOL = 1e-10



def ellipsoid_contains(A_outer, c_outer, A_inner, c_inner) -> tuple[bool, float]:
    """Is ``{(z-c_in)' A_in (z-c_in) <= 1}`` inside ``{(z-c_out)' A_out (z-c_out) <= 1}``?

    S-lemma (lossless for one quadratic constraint): containment iff some
    ``tau >= 0`` makes ``M(tau) = tau M_in - M_out >= 0`` with ``M`` the
    homogenised quadratics ``1 - q(z)``... written in coordinates centred at
    ``c_in``.  ``lambda_min(M(tau))`` is concave in tau and tau lies in [0, 1],
    so a bounded scalar search finds its maximum.  Returns (contained, margin).
    """
    A_outer = np.atleast_2d(A_outer)
    A_inner = np.atleast_2d(A_inner)
    d = np.atleast_1d(np.asarray(c_inner, float) - np.asarray(c_outer, float))
    n = len(d)
    # In coordinates y = z - c_in: inner 1 - y'A_in y >= 0, outer 1 - (y+d)'A_out(y+d) >= 0.
    M_in = np.zeros((n + 1, n + 1))
    M_in[:n, :n] = A_inner
    M_in[n, n] = -1.0
    M_out = np.zeros((n + 1, n + 1))
    M_out[:n, :n] = A_outer
    M_out[:n, n] = M_out[n, :n] = A_outer @ d
    M_out[n, n] = d @ A_outer @ d - 1.0
    # Outer contains inner iff (1 - q_out) - tau (1 - q_in) >= 0 for all y, i.e.
    # tau M_in - M_out >= 0 in the homogenised form [y; 1].

    def neg_eig(tau):
        return -np.linalg.eigvalsh(tau * M_in - M_out)[0]

    result = minimize_scalar(
        neg_eig, bounds=(0.0, 1.0), method="bounded", options={"xatol": 1e-12, "maxiter": 500}
    )
    margin = float(-result.fun)
    # Guard the ends of the interval, which the bounded search never evaluates.
    margin = max(margin, -neg_eig(0.0), -neg_eig(1.0))
    return margin >= -CONTAINMENT_TOL, margin


def _projection(funnel: Funnel, k: int, keep) -> tuple[np.ndarray, np.ndarray]:
    """Shape ``A`` and centre of sample ``k``'s ellipsoid projected onto ``keep``."""
    keep = np.asarray(keep, bool)
    S_inv = funnel.derived.S_inv[k]
    return np.linalg.inv(S_inv[np.ix_(keep, keep)]) / funnel.rho[k], funnel.x0[k][keep]


def outlet_projection(funnel: Funnel, keep) -> tuple[np.ndarray, np.ndarray]:
    """Shape ``A`` and centre of the outlet projected onto coordinates ``keep``."""
    return _projection(funnel, -1, keep)


def inlet_slice(funnel: Funnel, keep) -> tuple[np.ndarray, np.ndarray]:
    """Shape and centre of the inlet sliced at zero deviation outside ``keep``."""
    keep = np.asarray(keep, bool)
    A = funnel.derived.shape[0][np.ix_(keep, keep)]
    return A, funnel.x0[0][keep]


def inlet_projection(funnel: Funnel, keep) -> tuple[np.ndarray, np.ndarray]:
    """Shape and centre of the inlet projected onto coordinates ``keep``: the
    Schur complement of the shifted block, ``min`` of ``V(x, 0)`` over the others."""
    return _projection(funnel, 0, keep)


def composable_pair(f_i: Funnel, f_j: Funnel, placement: str, model,
                    inlet=inlet_slice) -> tuple[bool, float]:
    """Condition (5) for funnel j after funnel i under a placement rule; ``model``
    says which coordinates the placement shifts (:meth:`Model.shifted_coordinates`).
    With ``inlet=inlet_projection``, condition (4)."""
    keep = ~model.shifted_coordinates(placement)
    A_out, c_out = outlet_projection(f_i, keep)
    A_in, c_in = inlet(f_j, keep)
    angular = np.asarray(f_i.angular)[keep]
    d = np.where(angular, wrap_angle(c_out - c_in), c_out - c_in)
    return ellipsoid_contains(A_in, np.zeros_like(d), A_out, d)


def composable_projection(f_i: Funnel, f_j: Funnel, placement: str, model) -> tuple[bool, float]:
    """Condition (4): the outlet's projection inside the inlet's projection."""
    return composable_pair(f_i, f_j, placement, model, inlet=inlet_projection)


def turned_outlet(f_i: Funnel, f_j: Funnel, model) -> tuple[np.ndarray, np.ndarray]:
    """Funnel i's outlet in the frame of funnel j placed at i's nominal end pose:
    shape ``A`` and the deviation ``c - x0_j(0)`` of its centre (angles wrapped;
    the position's deviation is zero, the placement's translation takes it)."""
    h = model.heading_index
    delta = float(wrap_angle(f_i.x0[-1][h] - f_j.x0[0][h]))
    P = model.turn_matrix(delta)
    A = P.T @ f_i.derived.shape[-1] @ P
    d = P.T @ f_i.x0[-1] - f_j.x0[0]
    d[h] -= delta
    d = np.where(f_i.angular, wrap_angle(d), d)
    d[list(model.position)] = 0.0
    return 0.5 * (A + A.T), d


def composable_turned(f_i: Funnel, f_j: Funnel, placement: str, model) -> tuple[bool, float]:
    """Condition (4) under a turning placement (module docstring): the projection
    of i's outlet, turned into j's frame, inside the projection of j's inlet,
    both onto the coordinates other than the position."""
    keep = np.ones(model.n_states, dtype=bool)
    keep[list(model.position)] = False
    A, d = turned_outlet(f_i, f_j, model)
    A_out = np.linalg.inv(np.linalg.inv(A)[np.ix_(keep, keep)])
    A_in, _ = inlet_projection(f_j, keep)
    return ellipsoid_contains(A_in, np.zeros(int(keep.sum())), A_out, d[keep])


#: The rule of each ``composability.inlet_set``.
RULES = {"slice": composable_pair, "projection": composable_projection}


def composability_rule(inlet_set: str, placement: str):
    """The containment test of a library's relation: :data:`RULES`, or
    :func:`composable_turned` for a placement that turns the state."""
    from funnelkit.core.choices import YAW_PLACEMENTS

    if placement in YAW_PLACEMENTS:
        if inlet_set != "projection":
            raise ValueError(f"placement {placement!r} needs inlet_set projection")
        return composable_turned
    return RULES[inlet_set]


def heading_rotation(delta: float, n: int = 4, position=(0, 1)) -> np.ndarray:
    """Deviation map of a placement that turns the heading (state ``heading``) by
    ``delta``: the position plane turns with it.

    For the plane, increasing psi by delta turns the velocity (-cos psi, sin psi)
    clockwise by delta, so positions rotate by -delta in the usual sense.
    """
    c, s = np.cos(delta), np.sin(delta)
    R = np.eye(n)
    i, j = position
    R[np.ix_((i, j), (i, j))] = [[c, s], [-s, c]]
    return R


def composable_fixed(f_i: Funnel, f_j: Funnel, placement: str, model) -> tuple[bool, float]:
    """The whole outlet of i inside j's inlet placed at i's nominal end pose."""
    cyclic = model.shifted_coordinates(placement)
    h = model.heading_index
    n = len(cyclic)
    if placement in ("shift-xyz-yaw",):
        R = model.turn_matrix(float(wrap_angle(f_i.x0[-1][h] - f_j.x0[0][h])))
    elif h is not None and cyclic[h]:
        R = heading_rotation(float(f_i.x0[-1][h] - f_j.x0[0][h]), n, model.position)
    else:
        R = np.eye(n)
    S_in = R @ f_j.S[0] @ R.T / f_j.rho[0]
    centre_in = R @ f_j.x0[0] if placement == "shift-xyz-yaw" else f_j.x0[0].copy()
    centre_in[cyclic] = f_i.x0[-1][cyclic]
    d = f_i.x0[-1] - centre_in
    d = np.where(f_i.angular, wrap_angle(d), d)
    A_out = f_i.derived.shape[-1]
    return ellipsoid_contains(S_in, np.zeros_like(d), A_out, d)


def composability_matrix(funnels, placement: str, model, rule=composable_pair, progress=None):
    """Boolean matrix ``C[i, j]`` (j may follow i) and the containment margins."""
    F = len(funnels)
    C = np.zeros((F, F), dtype=bool)
    margins = np.zeros((F, F))
    for i, f_i in enumerate(funnels):
        for j, f_j in enumerate(funnels):
            C[i, j], margins[i, j] = rule(f_i, f_j, placement, model)
        if progress is not None:
            progress(i + 1)
    return C, margins
