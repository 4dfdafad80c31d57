"""The one place that calls OSQP.

One solver per polygon size ``K`` is set up once with the fixed sparsity of
:func:`funnelkit.online.planning.qp.pattern`; every QP of a replan is then
``update(Px, Ax, l, u)`` and ``solve()``, which refactors a 5-variable KKT
system instead of redoing the set-up.  A solve that does not converge is not an
error: its multipliers still certify a (weaker) bound, see :mod:`qp`.
"""

from __future__ import annotations

import numpy as np

from funnelkit.online.planning.qp import SectionQP, pattern

#: Tolerances of each QP.  The verdict is certified from the multipliers, so
#: these decide only how tight the certificate is, never its soundness.
#: (Polishing stays off: OSQP 1.x prints its polish notice to stdout.)
OSQP_EPS = 1e-6
OSQP_RHO = 1.0
OSQP_MAX_ITER = 4000


class OsqpSectionSolver:
    """Solve :class:`SectionQP` instances with one cached OSQP set-up per ``K``."""

    def __init__(self):
        self._solvers = {}
        self.solves = 0

    def _solver(self, K: int):
        solver = self._solvers.get(K)
        if solver is None:
            import osqp

            P, A = pattern(K)
            solver = osqp.OSQP()
            solver.setup(
                P,
                np.zeros(5),
                A,
                np.full(K + 1, -1.0),
                np.ones(K + 1),
                verbose=False,
                polishing=False,
                scaling=0,
                warm_starting=False,
                eps_abs=OSQP_EPS,
                eps_rel=OSQP_EPS,
                max_iter=OSQP_MAX_ITER,
                rho=OSQP_RHO,
                adaptive_rho=True,
                check_termination=5,
            )
            self._solvers[K] = solver
        return solver

    def prepare(self, sizes) -> None:
        """Set up the solvers for polygons of ``sizes`` edges ahead of time."""
        for K in sizes:
            self._solver(int(K))

    def solve(self, qp: SectionQP):
        """Return ``(y, objective, status, iterations)``; ``objective`` is ``|w - s d|^2``."""
        K = len(qp.row_scale)
        solver = self._solver(K)
        solver.update(Px=qp.Px, Ax=qp.Ax, l=qp.l, u=qp.u)
        result = solver.solve(raise_error=False)
        self.solves += 1
        info = result.info
        # OSQP minimises 1/2 z'Pz, P = 2 [[I, -d], [-d', |d|^2]]: the objective is |w - s d|^2.
        return np.array(result.y, copy=True), float(info.obj_val), str(info.status), int(info.iter)


#: Iterations of a small dense QP (:class:`DenseQpSolver`); one that stops short
#: is reported as not solved.
SMALL_QP_MAX_ITER = 2000


class DenseQpSolver:
    """``min 1/2 z'Pz + q'z`` s.t. ``lower <= A z <= upper`` for ``k`` variables and
    at most ``rows`` constraints, dense: one OSQP set-up per ``(k, rows)`` (unused
    rows are free), then ``update`` and ``solve`` (cold, with a fixed ``rho``: a
    solve does not depend on the ones before it).  Used by :mod:`shift`, whose
    answers are re-checked exactly, so a loose or failed solve costs a candidate,
    never soundness."""

    def __init__(self, rows: int):
        self.rows = rows
        self._solvers = {}

    def _solver(self, k: int):
        solver = self._solvers.get(k)
        if solver is None:
            import osqp
            from scipy import sparse

            solver = osqp.OSQP()
            solver.setup(
                sparse.csc_matrix(np.triu(np.ones((k, k)))), np.zeros(k),
                sparse.csc_matrix(np.ones((self.rows, k))),
                np.full(self.rows, -np.inf), np.full(self.rows, np.inf),
                verbose=False, polishing=False, warm_starting=False, adaptive_rho=False,
                rho=OSQP_RHO,
                eps_abs=OSQP_EPS, eps_rel=OSQP_EPS, max_iter=SMALL_QP_MAX_ITER,
            )
            self._solvers[k] = solver
        return solver

    def solve(self, P: np.ndarray, q: np.ndarray, A: np.ndarray, lower: np.ndarray,
              upper: np.ndarray):
        """``(z, solved)``; ``A`` may have at most ``rows`` rows."""
        k, m = len(q), len(A)
        if m > self.rows:
            raise ValueError(f"expected at most {self.rows} rows, found {m}")
        full = np.zeros((self.rows, k))
        full[:m] = A
        lo, hi = np.full(self.rows, -np.inf), np.full(self.rows, np.inf)
        lo[:m], hi[:m] = lower, upper
        solver = self._solver(k)
        Pu = np.triu(P)
        solver.update(Px=Pu.T[np.triu(np.ones((k, k), bool)).T], q=np.asarray(q, float),
                      Ax=full.flatten(order="F"), l=lo, u=hi)
        result = solver.solve(raise_error=False)
        solved = str(result.info.status) == "solved" and result.x is not None
        return (np.array(result.x, copy=True) if solved else np.zeros(k)), solved
