"""The one place the core geometry calls OSQP (:mod:`funnelkit.core.swept_qp`).

One solver per problem size ``(K faces, d coordinates)`` is set up once with the
fixed sparsity of :func:`funnelkit.core.swept_qp.pattern`; every QP after is
``update`` and ``solve``.  A solve that does not converge is not an error: its
multipliers still certify a (weaker) bound.
"""

from __future__ import annotations

import numpy as np

from funnelkit.core.swept_qp import SweptQP, pattern

#: Tolerances of each QP: they decide how tight the certificate is, never whether
#: it is sound.  (Polishing stays off: OSQP 1.x prints its notice to stdout.)
OSQP_EPS = 1e-7
OSQP_MAX_ITER = 4000


class OsqpSweptSolver:
    """Solve :class:`SweptQP` instances with one cached OSQP set-up per size."""

    def __init__(self):
        self._solvers = {}
        self.solves = 0

    def _solver(self, K: int, d: int):
        solver = self._solvers.get((K, d))
        if solver is None:
            import osqp

            P, A = pattern(K, d)
            solver = osqp.OSQP()
            solver.setup(
                P, np.zeros(d + 1), A, np.full(K + 1, -1.0), np.ones(K + 1),
                verbose=False, polishing=False, scaling=0, warm_starting=False,
                eps_abs=OSQP_EPS, eps_rel=OSQP_EPS, max_iter=OSQP_MAX_ITER, rho=1.0,
                adaptive_rho=True, check_termination=5,
            )
            self._solvers[(K, d)] = solver
        return solver

    def solve(self, qp: SweptQP):
        """``(y, objective, status)``; ``objective`` is ``|w - s dw|^2`` (uncertified)."""
        solver = self._solver(*qp.size)
        solver.update(Px=qp.Px, Ax=qp.Ax, l=qp.l, u=qp.u)
        result = solver.solve(raise_error=False)
        self.solves += 1
        status = str(result.info.status)
        # An infeasible polytope's certificate is a valid set of multipliers too: it
        # aggregates the faces into an empty half-space (value infinite).
        cert = getattr(result, "prim_inf_cert", None) if "infeasible" in status else None
        y = np.array(result.y if cert is None else cert, dtype=float, copy=True)
        if y.shape != (len(qp.l),) or not np.all(np.isfinite(y)):
            y = np.zeros(len(qp.l))
        objective = result.info.obj_val
        return y, float(objective) if objective is not None else np.nan, status
