"""One interval of the forward sweep, certified by one small LMI per
Bernstein coefficient (``funnel.certificate: quadratic``).

The funnel is ``xbar' M(tau) xbar <= 1`` with ``M`` linear on the interval, as
for the interval certificate (:mod:`funnelkit.offline.interval`), and in
``zeta = T^-1 xbar``, ``T = M_a^(-1/2)``, the next shape is ``Y = T M_b T``.
The deviation dynamics are the interpolated linearisation plus two bounded
signals (:mod:`funnelkit.offline.remainder`):

    g = (1 - tau)(c_a + A_a xbar) + tau (c_b + A_b xbar) + E d + w,
    |d| <= radius,  |w_i| <= w_bound_i  on the region |zeta|^2 <= r_out.

Then ``C(tau) = xbar' Mdot xbar + 2 xbar' M(tau) g`` is quadratic in ``tau``
and in ``v = (1, zeta, d~, w~)`` (``d = radius d~``, ``w = diag(w_bound) w~``).
Each of its three Bernstein coefficients is a quadratic form ``v' Q_j(Y) v``,
affine in ``Y``, and ``Q_j <= 0`` on the shell ``r_in <= |zeta|^2 <= r_out``
for all ``|d~| <= 1``, ``|w~_i| <= 1`` follows (S-procedure) from

    F_j = -Q_j - l_in S_in - l_out S_out - mu S_d - sum_i nu_i S_wi >= 0,

with scalar multipliers ``l_in, l_out, mu, nu_i >= 0`` and ``v' S v >= 0``
the constraints.  ``F_j`` is ``(1 + n + p + k)``-square, ``k`` the rows
with a remainder: 22 for the 12-state quadrotor (its 6 kinematic rows are
exact).  The level sets of the whole interval lie in the shell when
``1/r_out <= Y <= 1/r_in``, which the program imposes, so the remainder's
region is known before the solve and nothing needs iterating.

Assembly (:func:`build_quadratic_interval`) is numpy, :class:`QuadraticSolver`
the cvxpy/Clarabel adapter (compiled once per size, then re-solved), and
:func:`check_quadratic_interval` re-derives the linear model, the remainder
bound and every ``F_j`` from the stored data (``x0``, ``u0``, ``K`` at both
ends, the stored ``M_a`` and ``M_b``) with the solve's multipliers only, and
proves ``eig_min(F_j) >= CHECK_TOL * ||F_j||``.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from funnelkit.offline.closed_loop import scaling_matrix
from funnelkit.offline.remainder import IntervalLinearModel, interval_linear_model
from funnelkit.offline.sos import clarabel_status

#: The solver keeps the shape bounds this much (relative) inside the shell.
SHELL_SAFETY = 1e-6
#: ``eig_min(F) >= CHECK_TOL ||F||_F`` proves ``F`` PSD despite the rounding of
#: the eigenvalue computation and of the data (n eps ||F|| << 1e-10 ||F||).
CHECK_TOL = 1e-10
N_BERNSTEIN = 3
#: The solver keeps every F_j at least ``MARGIN_RATE * h`` inside the PSD cone
#: (F is h times the condition; 1e-6 absolute left Clarabel's answers short of
#: it at h = 0.03 s, and a fixed margin dominated the shortest steps).
MARGIN_RATE = 3e-4  # 1/s
#: Clarabel's equilibration made these small LMIs "almost solved" (the ratio of
#: the shell terms to the h-scaled dynamics); without it they solve cleanly.
CLARABEL_SETTINGS = ({"equilibrate_enable": False}, {})


@dataclass(frozen=True)
class QuadraticProgram:
    """The data of one interval, in ``zeta`` and multiplied by ``h``."""

    n: int
    p: int
    r_in: float
    r_out: float
    T: np.ndarray
    h: float
    hA_a: np.ndarray  # h T^-1 A_a T
    hA_b: np.ndarray
    hc_a: np.ndarray  # h T^-1 c_a
    hc_b: np.ndarray
    hE: np.ndarray  # h T^-1 E radius
    hW: np.ndarray  # h T^-1 diag(w_bound), the columns of remainder_rows
    linear: IntervalLinearModel
    margin: float
    target: np.ndarray  # free: C with T W T = C C'; riccati: T S_b T
    limit_rows: np.ndarray  # (r, n), in zeta
    limit_room: np.ndarray  # (r,)

    @property
    def eps(self) -> float:
        """The largest remainder bound (the diagnostics' ``remainder``)."""
        return float(np.max(self.linear.w_bound))


def scaled_data(linear: IntervalLinearModel, T: np.ndarray, h: float):
    """``h T^-1 (A_a T, A_b T, c_a, c_b, E radius, diag(w))``."""
    T_inv = np.linalg.inv(T)
    return (
        h * T_inv @ linear.A_a @ T,
        h * T_inv @ linear.A_b @ T,
        h * T_inv @ linear.c_a,
        h * T_inv @ linear.c_b,
        h * linear.radius * T_inv @ linear.E,
        h * T_inv[:, remainder_rows(linear)] * linear.w_bound[remainder_rows(linear)],
    )


def remainder_rows(linear: IntervalLinearModel) -> np.ndarray:
    """The rows whose remainder bound is not exactly zero: only they need a
    multiplier (the quadrotor's kinematic rows are exact)."""
    return np.flatnonzero(linear.w_bound > 0.0)


def region(M_a: np.ndarray, r_out: float, T: np.ndarray | None = None) -> np.ndarray:
    """``R`` with ``{|zeta|^2 <= r_out} = {xbar' R^-1 xbar <= 1}``, ``xbar = T zeta``."""
    T = scaling_matrix(M_a, 1.0) if T is None else T
    return r_out * T @ T.T


def build_quadratic_interval(
    model,
    a,
    b,
    M_a: np.ndarray,
    h: float,
    *,
    r_in: float,
    r_out: float,
    margin: float,
    target: np.ndarray,
    limit_rows: np.ndarray,
    limit_room: np.ndarray,
    shape: str = "free",
) -> QuadraticProgram:
    """Assemble the LMI data of ``[t_a, t_a + h]`` (pure numpy); ``a``, ``b``:
    :class:`funnelkit.offline.interval.EndPoint`; the rest as
    :func:`funnelkit.offline.interval.build_interval`."""
    T = scaling_matrix(M_a, 1.0)
    linear = interval_linear_model(model, a, b, h, region(M_a, r_out, T))
    hA_a, hA_b, hc_a, hc_b, hE, hW = scaled_data(linear, T, h)
    n = model.n_states
    if shape == "free":
        target = np.linalg.cholesky(T @ target @ T + 1e-12 * np.eye(n))
    else:
        target = T @ target @ T
    return QuadraticProgram(
        n=n, p=linear.E.shape[1], r_in=float(r_in), r_out=float(r_out), T=T, h=float(h),
        hA_a=hA_a, hA_b=hA_b, hc_a=hc_a, hc_b=hc_b, hE=hE, hW=hW, linear=linear,
        margin=MARGIN_RATE * float(h), target=target,
        limit_rows=np.asarray(limit_rows, float) @ T,
        limit_room=np.asarray(limit_room, float),
    )


@dataclass(frozen=True)
class QuadraticSolution:
    """A solve's shape and multipliers: ``multipliers[j] = (l_in, l_out, mu, nu_1..nu_k)``
    (``nu`` for the :func:`remainder_rows`)."""

    status: str
    Y: np.ndarray
    multipliers: np.ndarray  # (3, 3 + n)
    solve_time_s: float

    @property
    def found(self) -> bool:
        return self.status in ("optimal", "optimal_inaccurate") and self.Y.size > 0


def bernstein_forms(Y_a, Y_b, hA_a, hA_b, hc_a, hc_b, hE, hW) -> list[tuple]:
    """``(zz, z1, zd, zw)`` of ``h B_j = v' Q_j v`` for known shapes (numpy).

    ``h C(tau) = zeta'(Y_b - Y_a) zeta + 2 h zeta' Y(tau) [g-hat(tau) + E-hat d~ + W-hat w~]``
    with ``Y(tau) = (1 - tau) Y_a + tau Y_b``, in the basis ``(1-tau)^2, 2 tau (1-tau), tau^2``.
    """

    def sym(X):
        return 0.5 * (X + X.T)

    drift = Y_b - Y_a
    return [
        (drift + 2.0 * sym(Y_a @ hA_a), Y_a @ hc_a, Y_a @ hE, Y_a @ hW),
        (drift + sym(Y_b @ hA_a) + sym(Y_a @ hA_b), 0.5 * (Y_b @ hc_a + Y_a @ hc_b),
         0.5 * (Y_a + Y_b) @ hE, 0.5 * (Y_a + Y_b) @ hW),
        (drift + 2.0 * sym(Y_b @ hA_b), Y_b @ hc_b, Y_b @ hE, Y_b @ hW),
    ]


def certificate_matrix(form, multipliers, r_in: float, r_out: float) -> np.ndarray:
    """``F = -Q - l_in S_in - l_out S_out - mu S_d - sum nu_i S_wi`` (numpy)."""
    zz, z1, zd, zw = form
    n, p, k = zz.shape[0], zd.shape[1], zw.shape[1]
    l_in, l_out, mu = multipliers[:3]
    nu = np.asarray(multipliers[3:], float)
    if nu.shape != (k,):
        raise ValueError(f"expected {k} remainder multipliers, found {nu.shape}")
    N = 1 + n + p + k
    F = np.zeros((N, N))
    z, d, w = slice(1, 1 + n), slice(1 + n, 1 + n + p), slice(1 + n + p, N)
    F[0, 0] = l_in * r_in - l_out * r_out - mu - nu.sum()
    F[0, z] = F[z, 0] = -z1
    F[z, z] = -zz - (l_in - l_out) * np.eye(n)
    F[z, d], F[d, z] = -zd, -zd.T
    F[z, w], F[w, z] = -zw, -zw.T
    F[d, d] = mu * np.eye(p)
    F[w, w] = np.diag(nu)
    return 0.5 * (F + F.T)


class QuadraticSolver:
    """cvxpy + Clarabel adapter; every number that changes is a Parameter."""

    def __init__(self, n: int, p: int, k: int, n_rows: int, r_in: float, r_out: float,
                 shape: str):
        import cvxpy as cp

        self.shape = shape
        self.Y = cp.Variable((n, n), symmetric=True)
        self.mult = cp.Variable((N_BERNSTEIN, 3 + k), nonneg=True)
        par = {name: cp.Parameter(dims) for name, dims in (
            ("hA_a", (n, n)), ("hA_b", (n, n)), ("hc_a", (n, 1)), ("hc_b", (n, 1)),
            ("hE", (n, p)), ("hW", (n, k)))}
        self.par = par
        self.margin = cp.Parameter(nonneg=True)
        self.rows = cp.Parameter((n_rows, n))
        self.room2 = cp.Parameter(n_rows, nonneg=True)
        Y, eye = self.Y, np.eye(n)

        def sym(X):
            return 0.5 * (X + X.T)

        drift = Y - eye
        forms = [
            (drift + 2.0 * sym(par["hA_a"]), par["hc_a"], par["hE"], par["hW"]),
            (drift + sym(Y @ par["hA_a"]) + sym(par["hA_b"]),
             0.5 * (Y @ par["hc_a"] + par["hc_b"]), 0.5 * (par["hE"] + Y @ par["hE"]),
             0.5 * (par["hW"] + Y @ par["hW"])),
            (drift + 2.0 * sym(Y @ par["hA_b"]), Y @ par["hc_b"], Y @ par["hE"], Y @ par["hW"]),
        ]
        lo, hi = (1.0 + SHELL_SAFETY) / r_out, (1.0 - SHELL_SAFETY) / r_in
        constraints = [Y >> lo * eye, Y << hi * eye]
        N = 1 + n + p + k
        for j, (zz, z1, zd, zw) in enumerate(forms):
            l_in, l_out, mu, nu = (self.mult[j, 0], self.mult[j, 1], self.mult[j, 2],
                                   self.mult[j, 3:])
            corner = cp.reshape(l_in * r_in - l_out * r_out - mu - cp.sum(nu), (1, 1),
                                order="C")
            F = cp.bmat([
                [corner, -z1.T, np.zeros((1, p)), np.zeros((1, k))],
                [-z1, -zz - (l_in - l_out) * eye, -zd, -zw],
                [np.zeros((p, 1)), -zd.T, mu * np.eye(p), np.zeros((p, k))],
                [np.zeros((k, 1)), -zw.T, np.zeros((k, p)), cp.diag(nu)],
            ])
            constraints.append(sym(F) - self.margin * np.eye(N) >> 0)
        for r in range(n_rows):
            row = cp.reshape(self.rows[r], (1, n), order="C")
            room = cp.reshape(self.room2[r], (1, 1), order="C")
            constraints.append(cp.bmat([[Y, row.T], [row, room]]) >> 0)
        if shape == "free":
            self.C = cp.Parameter((n, n))
            self.Z = cp.Variable((n, n), symmetric=True)
            constraints.append(cp.bmat([[Y, self.C], [self.C.T, self.Z]]) >> 0)
            objective = cp.Minimize(cp.trace(self.Z))
        else:
            self.S_b = cp.Parameter((n, n), symmetric=True)
            self.mu = cp.Variable(nonneg=True)
            constraints.append(Y == self.mu * self.S_b)
            objective = cp.Maximize(self.mu)
        self.problem = cp.Problem(objective, constraints)

    def solve(self, program: QuadraticProgram) -> QuadraticSolution:
        for name, value in (("hA_a", program.hA_a), ("hA_b", program.hA_b),
                            ("hc_a", program.hc_a[:, None]), ("hc_b", program.hc_b[:, None]),
                            ("hE", program.hE), ("hW", program.hW)):
            self.par[name].value = value
        self.margin.value = program.margin
        self.rows.value = program.limit_rows
        self.room2.value = np.square(np.maximum(program.limit_room, 0.0))
        if self.shape == "free":
            self.C.value = program.target
        else:
            self.S_b.value = 0.5 * (program.target + program.target.T)
        start = time.perf_counter()
        for settings in CLARABEL_SETTINGS:
            status = clarabel_status(self.problem, settings)
            if status == "optimal":
                break
        elapsed = time.perf_counter() - start
        if status not in ("optimal", "optimal_inaccurate") or self.Y.value is None:
            return QuadraticSolution(status, np.zeros((0,)), np.zeros((0,)), elapsed)
        Y = 0.5 * (self.Y.value + self.Y.value.T)
        return QuadraticSolution(status, Y, np.maximum(np.array(self.mult.value), 0.0), elapsed)


_SOLVERS: dict[tuple, QuadraticSolver] = {}


def solve_quadratic_interval(program: QuadraticProgram, shape: str) -> QuadraticSolution:
    key = (program.n, program.p, program.hW.shape[1], program.limit_rows.shape[0], program.r_in,
           program.r_out, shape)
    if key not in _SOLVERS:
        _SOLVERS[key] = QuadraticSolver(*key)
    return _SOLVERS[key].solve(program)


@dataclass(frozen=True)
class QuadraticCheck:
    """What a certificate proves, re-derived from the stored data in numpy."""

    min_eig: float  # min over j of eig_min(F_j)
    tolerance: float  # max over j of CHECK_TOL ||F_j||_F
    slack: float  # min over j of eig_min(F_j) - CHECK_TOL ||F_j||_F
    shell_ok: bool  # both ends' level sets lie in the shell
    remainder: float  # the largest remainder bound, recomputed
    verified: bool


def check_quadratic_interval(
    model, a, b, M_a, M_b, h: float, multipliers: np.ndarray, *, r_in: float, r_out: float,
) -> QuadraticCheck:
    """Prove ``C <= 0`` on the whole interval from the stored shapes and data.

    Nothing of the solve is used but its scalar multipliers: the linear model
    and the remainder bound are recomputed here from ``a, b, M_a`` and the
    forms from the stored ``M_b`` (``Y_b = T M_b T``, ``Y_a = T M_a T``).
    """
    multipliers = np.asarray(multipliers, float)
    T = scaling_matrix(M_a, 1.0)
    Y_a, Y_b = T @ M_a @ T, T @ M_b @ T
    shell_ok = True
    for Y in (Y_a, Y_b):
        eig = np.linalg.eigvalsh(0.5 * (Y + Y.T))
        shell_ok &= bool(eig[0] >= 1.0 / r_out and eig[-1] <= 1.0 / r_in)
    linear = interval_linear_model(model, a, b, h, region(M_a, r_out, T))
    data = scaled_data(linear, T, h)
    k = len(remainder_rows(linear))
    if multipliers.shape != (N_BERNSTEIN, 3 + k) or np.any(multipliers < 0.0):
        return QuadraticCheck(np.nan, np.nan, -np.inf, shell_ok, float(np.max(linear.w_bound)),
                              False)
    min_eig, tol_max, slack = np.inf, 0.0, np.inf
    for form, mult in zip(bernstein_forms(Y_a, Y_b, *data), multipliers):
        F = certificate_matrix(form, mult, r_in, r_out)
        eig = float(np.linalg.eigvalsh(F)[0])
        tol = CHECK_TOL * float(np.linalg.norm(F))
        min_eig, tol_max, slack = min(min_eig, eig), max(tol_max, tol), min(slack, eig - tol)
    verified = bool(np.isfinite(slack) and slack >= 0.0 and shell_ok)
    return QuadraticCheck(min_eig, tol_max, slack, shell_ok, float(np.max(linear.w_bound)),
                          verified)
