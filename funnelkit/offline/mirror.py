"""Mirror images of funnels, re-certified like any other.

Where the model and the config are mirror-symmetric (the plane's left and
right turns), one side is computed and the other is its image under the
model's mirror (:meth:`Model.mirror`).  The image's certificate is the image
of the original's: with ``xbar_m = R xbar`` and ``zeta_m = R zeta``, every
Gram matrix becomes ``D G D`` (``D`` the monomials' signs under ``R``), and
each condition moves to the mirrored uncertainty vertex.  The mirrored
funnel is then re-checked from its own stored data by
:func:`interval.check_interval`, exactly as a solved one is.
"""

from __future__ import annotations

import numpy as np

from funnelkit.core.polynomial import MonomialBasis
from funnelkit.library.types import Funnel
from funnelkit.models.base import Mirror
from funnelkit.offline.interval import (
    EndPoint,
    IntervalSolution,
    check_interval,
    interval_structure,
    split_conditions,
)

#: Vertices match when they agree to this (absolute, in theta's units).
VERTEX_MATCH_TOL = 1e-9


def monomial_signs(scale: np.ndarray, degree: int) -> np.ndarray:
    """Sign of each monomial of degree <= ``degree`` under ``z -> scale * z``."""
    basis = MonomialBasis(len(scale), degree)
    return np.array([np.prod(scale ** np.array(e)) for e in basis.exponents])


def mirror_certificate(
    solution: IntervalSolution, scale: np.ndarray, order: np.ndarray
) -> IntervalSolution:
    """The image of one interval's certificate; ``order[k']`` is the original
    condition that mirrored condition ``k'`` comes from."""
    signs = {len(MonomialBasis(len(scale), d)): monomial_signs(scale, d) for d in (0, 1, 2)}

    def flip(A):
        D = signs[A.shape[0]]
        return D[:, None] * A * D[None, :]

    blocks = tuple(tuple(tuple(flip(A) for A in row[k]) for k in order) for row in solution.blocks)
    return IntervalSolution(
        status=solution.status,
        Y=scale[:, None] * solution.Y * scale[None, :],
        blocks=blocks,
        split=solution.split * monomial_signs(scale, 2)[None, :],
        solve_time_s=0.0,
    )


def condition_order(model, mirror: Mirror, eps: float) -> np.ndarray:
    """For each condition of the mirrored program, the original condition's index."""
    conditions = split_conditions(model.uncertainty_parts(eps))
    order = []
    for theta, drift, _ in conditions:
        matches = [
            k
            for k, (other, other_drift, _) in enumerate(conditions)
            if other_drift == drift
            and np.max(np.abs(mirror.theta_scale * other - theta)) <= VERTEX_MATCH_TOL
        ]
        if len(matches) != 1:
            raise ValueError("the uncertainty set is not mirror-symmetric")
        order.append(matches[0])
    return np.array(order)


def mirror_funnel(model, funnel: Funnel, name: str, config) -> Funnel:
    """The mirror image of an interval-certified funnel, re-checked.

    ``config`` is the :class:`FunnelConfig` the funnel was built with.
    """
    mirror = model.mirror()
    R = mirror.state_scale
    x0 = mirror.state_scale * funnel.x0 + mirror.state_offset
    u0 = mirror.input_scale * funnel.u0
    K = mirror.input_scale[None, :, None] * funnel.K * R[None, None, :]
    flip = R[:, None] * R[None, :]
    S = funnel.S * flip
    Sdot = funnel.Sdot * flip
    M = S / funnel.rho[:, None, None]
    delta = config.max_step_change
    st = interval_structure(model.n_states, 1.0 / (1.0 + delta) ** 2, (1.0 + delta) ** 2)
    certificates = funnel.diagnostics["certificates"]
    slack, min_eig, max_res = [], [], []
    mirrored = []
    for i, (T, solution) in enumerate(certificates):
        h = funnel.t[i + 1] - funnel.t[i]
        a = EndPoint(x0[i], u0[i], K[i])
        b = EndPoint(x0[i + 1], u0[i + 1], K[i + 1])
        eps = (
            model.interval_disturbance(M[i], st.r_out, a, b, config.taylor_order)
            if config.remainder
            else 0.0
        )
        order = condition_order(model, mirror, eps)
        T_m = T * flip
        image = mirror_certificate(solution, R, order)
        check = check_interval(
            model,
            a,
            b,
            M[i],
            M[i + 1],
            h,
            image,
            order=config.taylor_order,
            remainder=config.remainder,
            structure=st,
            T=T_m,
        )
        slack.append(check.slack)
        min_eig.append(check.min_gram_eig)
        max_res.append(check.max_residual)
        mirrored.append((T_m, image))
    diagnostics = dict(funnel.diagnostics)
    diagnostics.update(
        gram_min_eig=np.array(min_eig),
        residual=np.array(max_res),
        slack=np.array(slack),
        certificates=mirrored,
        mirror_of=funnel.name,
        seconds=0.0,
    )
    # The input demand is the original's (|u0| and |K xbar| are mirror-invariant).
    demand_ok = bool(funnel.verified) or not np.all(np.asarray(funnel.diagnostics["slack"]) >= 0)
    return Funnel(
        name=name,
        t=funnel.t,
        x0=x0,
        u0=u0,
        K=K,
        S=S,
        Sdot=Sdot,
        rho=funnel.rho,
        verified=bool(np.all(np.array(slack) >= 0)) and demand_ok,
        min_gram_eig=float(np.min(min_eig)),
        max_residual=float(np.max(max_res)),
        angular=funnel.angular,
        diagnostics=diagnostics,
    )
