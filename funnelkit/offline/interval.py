"""One interval of the forward sweep, certified for the whole interval, not
only at its samples.

Between samples ``t_a`` and ``t_b = t_a + h`` the library stores everything
linearly interpolated: the shape ``M(t)`` (the funnel is ``xbar' M xbar <= 1``),
the centre ``x0(t)``, the input ``u0(t)`` and the gain ``K(t)``.  With
``tau = (t - t_a)/h`` the invariance condition is

    C(tau, xbar) = xbar' Mdot xbar + 2 xbar' M(tau) g(tau, xbar, theta) <= 0
    whenever xbar' M(tau) xbar = 1,

where ``g`` is the deviation dynamics (the true closed loop minus the chord
velocity of the stored centre).  In the scaled variable ``zeta`` with
``xbar = T zeta``, ``T = M_a^(-1/2)``, the next shape is ``Y = T M_b T``.

* ``g`` is affine in ``tau`` up to a small disturbance: the Taylor parts at the
  two ends interpolate it, and the model bounds what is left (the Taylor
  remainder and the interpolation error of the nonlinear terms); that bound
  joins the disturbance set (:meth:`Model.interval_disturbance`).
* Then ``C`` is quadratic in ``tau`` and its Bernstein coefficients
  ``B_0, B_1, B_2`` are affine in ``Y``.  ``C <= 0`` on ``[0, 1]`` if all three
  are ``<= 0``.
* The level sets of every ``M(tau)`` lie in the shell
  ``r_in <= |zeta|^2 <= r_out`` when ``Y`` is bounded by ``1/r_out <= Y <= 1/r_in``
  (and so is ``Y_a = I``).  Each ``B_j <= 0`` is required on that shell, by
  Putinar's certificate ``-B_j = m'Gm + s_1 (|zeta|^2 - r_in) + s_2 (r_out - |zeta|^2)``
  with SOS ``m'Gm, s_1, s_2``.

So every step is one convex SDP in ``Y``.  Its objective is the next shape:
``shape = "free"`` minimises ``tr(W M_b^-1)`` (a weighted sum of squared
half-widths); ``shape = "riccati"`` fixes ``M_b = mu S_b`` to the Riccati shape
and maximises ``mu``.  The input limits enter as LMIs on ``Y``.

Assembly (:func:`build_interval`) is pure numpy, :class:`IntervalSolver` is
the one cvxpy/Clarabel adapter, and :func:`check_interval` re-derives every
polynomial from the stored data and proves the returned certificate exactly
(``eig_min(G) >= ||R||_2`` for the coefficient residual ``R``).
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from funnelkit.core.polynomial import (
    MonomialBasis,
    Polynomial,
    residual_gram,
    sos_multiplier_operator,
)
from funnelkit.offline.closed_loop import input_terms, scaling_matrix
from funnelkit.offline.sos import clarabel_status, solve_with_attempts

#: The solver keeps the shape bounds this much (relative) inside the shell.
SHELL_SAFETY = 1e-6
#: Smallest accepted (Gram eigenvalue - residual bound), as in :mod:`sos`.
CERTIFICATE_TOL = 0.0
N_BERNSTEIN = 3


#: Certificate kinds: (half-degree of the Gram basis, half-degree of the shell
#: multipliers).  "full" proves a quartic, "low" a quadratic (the plane's
#: disturbance conditions, which are linear in zeta plus the split's lambda).
KINDS = {"full": (2, 1), "low": (1, 0)}
#: The split polynomial lambda has this degree.
SPLIT_DEGREE = 2


@dataclass(frozen=True)
class CertificateKind:
    """``coeffs(m'Gm + s_in (|z|^2 - r_in) + s_out (r_out - |z|^2))`` as operators."""

    half_degree: int
    P: np.ndarray  # coeffs(m' G m) = P @ vec(G)
    S_in: np.ndarray
    S_out: np.ndarray
    rows: np.ndarray  # the coefficients this kind can produce (degree <= 2 half_degree)

    @property
    def sizes(self) -> tuple[int, int]:
        return int(round(np.sqrt(self.P.shape[1]))), int(round(np.sqrt(self.S_in.shape[1])))


@dataclass(frozen=True)
class IntervalStructure:
    """Solver-independent operators for ``n`` variables and a shell."""

    n: int
    r_in: float
    r_out: float
    kinds: dict  # name -> CertificateKind
    Oq: np.ndarray  # coeffs(z' Y z) = Oq @ vec(Y)
    shifts: tuple  # shifts[a] @ coeffs(p, degree 3) = coeffs(z_a p, degree 4)
    split_embed: np.ndarray  # coeffs(lambda, degree 4) = split_embed @ coeffs(lambda, degree 2)

    @property
    def n_coeff(self) -> int:
        return self.Oq.shape[0]


@lru_cache(maxsize=None)
def interval_structure(n: int, r_in: float, r_out: float) -> IntervalStructure:
    full = MonomialBasis(n, 4)
    low = MonomialBasis(n, 3)
    sphere = Polynomial.quadratic_form(np.eye(n))
    Oq = np.zeros((len(full), n * n))
    shifts = []
    for a in range(n):
        shift = np.zeros((len(full), len(low)))
        for k, e in enumerate(low.exponents):
            up = list(e)
            up[a] += 1
            shift[full.index[tuple(up)], k] = 1.0
        shifts.append(shift)
        for b in range(n):
            e = [0] * n
            e[a] += 1
            e[b] += 1
            Oq[full.index[tuple(e)], a * n + b] = 1.0
    one = Polynomial.constant(1.0, n)
    kinds = {}
    for name, (gram_half, mult_half) in KINDS.items():
        kinds[name] = CertificateKind(
            half_degree=gram_half,
            P=sos_multiplier_operator(one, gram_half, full),
            S_in=sos_multiplier_operator(sphere - r_in, mult_half, full),
            S_out=sos_multiplier_operator(r_out - sphere, mult_half, full),
            rows=np.arange(len(MonomialBasis(n, 2 * gram_half))),
        )
    n_split = len(MonomialBasis(n, SPLIT_DEGREE))
    return IntervalStructure(
        n=n,
        r_in=r_in,
        r_out=r_out,
        kinds=kinds,
        Oq=Oq,
        shifts=tuple(shifts),
        split_embed=np.eye(len(full))[:, :n_split],
    )


@dataclass(frozen=True)
class EndPoint:
    """The stored data at one end of an interval (funnel frame, SI units)."""

    x0: np.ndarray  # (n,)
    u0: np.ndarray  # (m,)
    K: np.ndarray  # (m, n)


def deviation_operator(
    model, end: EndPoint, x0dot, T, theta, order, st: IntervalStructure, drift: bool = True
):
    """``Og`` with ``coeffs(zeta' W g(T zeta; theta)) = Og @ vec(W)`` at one end.

    ``g = f(x0 + xbar, u0 - K xbar, theta) - x0dot`` is the Taylor model of the
    deviation dynamics about ``end.x0``, in ``zeta`` (``xbar = T zeta``).
    With ``drift=False`` only the uncertain part ``G(x0 + xbar) theta`` is kept.
    """
    n = st.n
    low = MonomialBasis(n, 3)
    parts = model.taylor_parts(end.x0, order)
    F, G = parts.F, parts.G
    if drift:
        inputs, constant = input_terms(parts.B, end.u0, end.K, T, n, split=True)
        constant = constant - x0dot
    columns = []
    for c in range(n):
        poly = Polynomial.constant(0.0, n)
        if drift:
            poly = F[c].substitute_linear(T) + inputs[c]
            poly = poly + float(constant[c])
        for m, value in enumerate(theta):
            if G[c][m].terms:
                poly = poly + G[c][m].substitute_linear(T) * float(value)
        columns.append(poly.to_vector(low))
    Og = np.zeros((st.n_coeff, n * n))
    for a in range(n):
        for c in range(n):
            Og[:, a * n + c] = st.shifts[a] @ columns[c]
    return Og


def bernstein_values(st, Og_a, Og_b, y_a, y_b, w_a, w_b, h, with_drift=True) -> np.ndarray:
    """Coefficients (3, n_coeff) of ``B_0, B_1, B_2`` for known shapes.

    ``C(tau) = zeta'(Y_b - Y_a)zeta/h + 2 zeta' [(1-tau) W_a + tau W_b]
    [(1-tau) g_a + tau g_b]`` in the Bernstein basis ``(1-tau)^2, 2 tau (1-tau), tau^2``.
    """
    drift = st.Oq @ (y_b - y_a) / h if with_drift else 0.0
    return np.stack(
        [
            drift + 2.0 * Og_a @ w_a,
            drift + Og_b @ w_a + Og_a @ w_b,
            drift + 2.0 * Og_b @ w_b,
        ]
    )


def split_conditions(parts) -> list[tuple[np.ndarray, bool, float]]:
    """The SOS conditions for an uncertainty set that is a Minkowski sum.

    With ``Theta = P_1 + P_2`` (vertices of each part), ``C(theta)`` is affine,
    so ``C <= 0`` on ``Theta`` follows from ``C_drift + C(p) - lambda <= 0``
    for the vertices ``p`` of ``P_1`` and ``C(q) + lambda <= 0`` for those of
    ``P_2``, with one free polynomial ``lambda`` per Bernstein coefficient:
    ``|P_1| + |P_2|`` conditions instead of ``|P_1| |P_2|``.  Returns
    ``(theta, with_drift, sign of lambda)`` per condition.
    """
    if len(parts) == 1:
        return [(np.asarray(t, float), True, 0.0) for t in parts[0]]
    if len(parts) != 2:
        raise ValueError("expected one or two uncertainty parts")
    first = [(np.asarray(t, float), True, -1.0) for t in parts[0]]
    return first + [(np.asarray(t, float), False, 1.0) for t in parts[1]]


def condition_kind(L: np.ndarray, c: np.ndarray, sign: float, st: IntervalStructure) -> str:
    """ "low" when the condition's polynomial (with lambda) has degree <= 2."""
    rows = st.kinds["low"].rows
    high = np.ones(st.n_coeff, bool)
    high[rows] = False
    if np.any(L[:, high, :]) or np.any(c[:, high]):
        return "full"
    return "low" if sign else "full"


@dataclass(frozen=True)
class IntervalProgram:
    """The data of one interval: ``B_jk(Y) = L[j, k] @ vec(Y) + c[j, k]``."""

    structure: IntervalStructure
    L: np.ndarray  # (3, k, n_coeff, n*n)
    c: np.ndarray  # (3, k, n_coeff)
    T: np.ndarray  # xbar = T zeta, T = M_a^(-1/2)
    h: float
    margin: float
    target: np.ndarray  # free: C with T W T = C C'; riccati: T S_b T
    limit_rows: np.ndarray  # (r, n): the limited rows in zeta (K_b T, non-cyclic unit rows T)
    limit_room: np.ndarray  # (r,): the largest half-width each row may take at t_b
    eps: float  # disturbance added for the Taylor remainder and interpolation
    signs: np.ndarray  # each condition's sign of lambda (0: no split)
    kinds: tuple  # each condition's certificate kind


def build_interval(
    model,
    a: EndPoint,
    b: EndPoint,
    M_a: np.ndarray,
    h: float,
    *,
    order: int,
    remainder: bool,
    structure: IntervalStructure,
    margin: float,
    target: np.ndarray,
    limit_rows: np.ndarray,
    limit_room: np.ndarray,
    shape: str = "free",
) -> IntervalProgram:
    """Assemble the SDP data of the interval ``[t_a, t_a + h]`` (pure numpy).

    ``target`` is the world-frame weight ``W`` of the free shape's objective,
    or the Riccati ``S_b`` that the riccati shape scales.  Each row ``k`` of
    ``limit_rows`` bounds the next funnel's extent: ``max |k xbar| <=
    limit_room`` over ``xbar' M_b xbar <= 1`` (the inputs' ``K_b`` rows, and
    the non-cyclic coordinates that the next funnel's inlet must contain).
    """
    st = structure
    n = st.n
    T = scaling_matrix(M_a, 1.0)
    T_inv = np.linalg.inv(T)
    x0dot = (b.x0 - a.x0) / h
    eps = model.interval_disturbance(M_a, st.r_out, a, b, order) if remainder else 0.0
    conditions = split_conditions(model.uncertainty_parts(eps))
    y_a = (T @ M_a @ T).ravel()
    w_a = (T @ M_a).ravel()
    compose = np.kron(np.eye(n), T_inv.T)  # vec(Y T^-1) = compose @ vec(Y)
    L = np.empty((N_BERNSTEIN, len(conditions), st.n_coeff, n * n))
    c = np.empty((N_BERNSTEIN, len(conditions), st.n_coeff))
    for k, (theta, with_drift, _) in enumerate(conditions):
        Og_a = deviation_operator(model, a, x0dot, T, theta, order, st, with_drift)
        Og_b = deviation_operator(model, b, x0dot, T, theta, order, st, with_drift)
        # The shape's own rate (zeta'(Y - I)zeta / h) belongs to the drift part.
        drift = st.Oq / h if with_drift else np.zeros_like(st.Oq)
        base = -st.Oq @ y_a / h if with_drift else np.zeros(st.n_coeff)
        L[0, k], c[0, k] = drift, base + 2.0 * Og_a @ w_a
        L[1, k], c[1, k] = drift + Og_a @ compose, base + Og_b @ w_a
        L[2, k], c[2, k] = drift + 2.0 * Og_b @ compose, base
    if shape == "free":
        target = np.linalg.cholesky(T @ target @ T + 1e-12 * np.eye(n))
    else:
        target = T @ target @ T
    return IntervalProgram(
        structure=st,
        L=L,
        c=c,
        T=T,
        h=float(h),
        margin=float(margin),
        target=target,
        limit_rows=np.asarray(limit_rows, float) @ T,
        limit_room=np.asarray(limit_room, dtype=float),
        eps=float(eps),
        signs=np.array([sign for _, _, sign in conditions]),
        kinds=tuple(
            condition_kind(L[:, k], c[:, k], sign, st) for k, (_, _, sign) in enumerate(conditions)
        ),
    )


@dataclass(frozen=True)
class IntervalSolution:
    """A solve's shape and certificate; ``blocks[j][k] = (G, s_in, s_out)`` for
    Bernstein coefficient ``j`` and condition ``k`` (sizes by the condition's kind)."""

    status: str
    Y: np.ndarray  # (n, n) next shape in zeta
    blocks: tuple
    split: np.ndarray  # (3, n_split): lambda of each Bernstein coefficient (degree 2)
    solve_time_s: float

    @property
    def found(self) -> bool:
        return self.status in ("optimal", "optimal_inaccurate") and self.Y.size > 0


class IntervalSolver:
    """cvxpy + Clarabel adapter, compiled once per size and shape, then re-solved.

    Every number that changes between intervals is a cvxpy Parameter, so a
    re-solve skips canonicalisation.
    """

    def __init__(self, st: IntervalStructure, signs, kinds, n_inputs: int, shape: str):
        import cvxpy as cp

        n = st.n
        k_count = len(signs)
        self.st, self.shape, self.k_count, self.kinds = st, shape, k_count, kinds
        self.Y = cp.Variable((n, n), symmetric=True)
        y = cp.vec(self.Y, order="C")
        self.lam = cp.Variable((3, st.split_embed.shape[1]))
        self.L = [[None] * k_count for _ in range(3)]
        self.c = [[None] * k_count for _ in range(3)]
        self.H = [[None] * k_count for _ in range(3)]
        self.rows = cp.Parameter((n_inputs, n))
        self.room2 = cp.Parameter(n_inputs, nonneg=True)
        self.margin = cp.Parameter(nonneg=True)
        lo = (1.0 + SHELL_SAFETY) / st.r_out
        hi = (1.0 - SHELL_SAFETY) / st.r_in
        constraints = [self.Y >> lo * np.eye(n), self.Y << hi * np.eye(n)]
        for j in range(3):
            for k in range(k_count):
                kind = st.kinds[kinds[k]]
                rows = kind.rows
                mg, ms = kind.sizes
                H = (
                    cp.Variable((mg, mg), PSD=True),
                    cp.Variable((ms, ms), PSD=True),
                    cp.Variable((ms, ms), PSD=True),
                )
                self.H[j][k] = H
                self.L[j][k] = cp.Parameter((len(rows), n * n))
                self.c[j][k] = cp.Parameter(len(rows))
                gram = (
                    kind.P[rows] @ cp.vec(H[0], order="C")
                    + kind.S_in[rows] @ cp.vec(H[1], order="C")
                    + kind.S_out[rows] @ cp.vec(H[2], order="C")
                )
                identity = (
                    kind.P[rows] @ np.eye(mg).ravel()
                    + kind.S_in[rows] @ np.eye(ms).ravel()
                    + kind.S_out[rows] @ np.eye(ms).ravel()
                )
                # -B = m'Gm + s_in (|z|^2 - r_in) + s_out (r_out - |z|^2), each = H + margin I
                B = self.L[j][k] @ y + self.c[j][k]
                if signs[k]:
                    B = B + float(signs[k]) * (st.split_embed[rows] @ self.lam[j])
                constraints.append(gram + self.margin * identity + B == 0)
        for r in range(n_inputs):
            row = cp.reshape(self.rows[r], (1, n), order="C")
            room = cp.reshape(self.room2[r], (1, 1), order="C")
            constraints.append(cp.bmat([[self.Y, row.T], [row, room]]) >> 0)
        if shape == "free":
            self.C = cp.Parameter((n, n))
            self.Z = cp.Variable((n, n), symmetric=True)
            constraints.append(cp.bmat([[self.Y, self.C], [self.C.T, self.Z]]) >> 0)
            objective = cp.Minimize(cp.trace(self.Z))
        else:
            self.S_b = cp.Parameter((n, n), symmetric=True)
            self.mu = cp.Variable(nonneg=True)
            constraints.append(self.Y == self.mu * self.S_b)
            objective = cp.Maximize(self.mu)
        self.problem = cp.Problem(objective, constraints)

    def solve(self, program: IntervalProgram) -> IntervalSolution:
        for j in range(3):
            for k in range(self.k_count):
                rows = self.st.kinds[self.kinds[k]].rows
                self.L[j][k].value = program.L[j, k][rows]
                self.c[j][k].value = program.c[j, k][rows]
        self.rows.value = program.limit_rows
        self.room2.value = np.square(np.maximum(program.limit_room, 0.0))
        self.margin.value = program.margin
        if self.shape == "free":
            self.C.value = program.target
        else:
            self.S_b.value = 0.5 * (program.target + program.target.T)
        start = time.perf_counter()
        return solve_with_attempts(
            lambda settings: self._attempt(program, settings, start),
            lambda solution: check_interval_solution(program, solution).verified,
        )

    def _attempt(self, program, settings, start) -> IntervalSolution:
        status = clarabel_status(self.problem, settings)
        elapsed = time.perf_counter() - start
        if status not in ("optimal", "optimal_inaccurate") or self.Y.value is None:
            return IntervalSolution(status, np.zeros((0,)), (), np.zeros((0,)), elapsed)
        mgn = program.margin

        def value(H):
            return H.value + mgn * np.eye(H.shape[0])

        blocks = tuple(
            tuple(tuple(value(H) for H in self.H[j][k]) for k in range(self.k_count))
            for j in range(3)
        )
        Y = 0.5 * (self.Y.value + self.Y.value.T)
        return IntervalSolution(status, Y, blocks, np.array(self.lam.value), elapsed)


_SOLVERS: dict[tuple, IntervalSolver] = {}


def solve_interval(program: IntervalProgram, shape: str) -> IntervalSolution:
    st = program.structure
    signs = tuple(float(v) for v in program.signs)
    key = (st.n, st.r_in, st.r_out, signs, program.kinds, program.limit_rows.shape[0], shape)
    if key not in _SOLVERS:
        _SOLVERS[key] = IntervalSolver(st, signs, program.kinds, program.limit_rows.shape[0], shape)
    return _SOLVERS[key].solve(program)


def block_slack(st: IntervalStructure, value: np.ndarray, block) -> tuple[float, float, float]:
    """``(eig_min(G), max |residual|, proof slack)`` of ``-value = certificate``.

    The slack is ``min(eig_min(G) - ||R||_2, eig_min(s_in), eig_min(s_out))``
    (``R`` the residual's Gram matrix, see :func:`residual_gram`); ``>= 0`` proves
    ``value <= 0`` on the shell.  A residual the kind cannot absorb (degree too
    high) gives ``-inf``.
    """
    G, s_in, s_out = (0.5 * (A + A.T) for A in block)
    kind = next(k for k in st.kinds.values() if k.sizes == (G.shape[0], s_in.shape[0]))
    residual = -value - kind.P @ G.ravel() - kind.S_in @ s_in.ravel() - kind.S_out @ s_out.ravel()
    eig = float(np.linalg.eigvalsh(G)[0])
    rows = kind.rows
    outside = np.delete(residual, rows)
    if np.any(outside != 0.0):
        return eig, float(np.max(np.abs(residual))), -np.inf
    bound = float(np.linalg.norm(residual_gram(st.n, kind.half_degree, residual[rows]), 2))
    mult = min(float(np.linalg.eigvalsh(s_in)[0]), float(np.linalg.eigvalsh(s_out)[0]))
    return eig, float(np.max(np.abs(residual))), min(eig - bound, mult)


@dataclass(frozen=True)
class IntervalCheck:
    """What a certificate proves, re-derived from the stored data in numpy."""

    min_gram_eig: float
    max_residual: float
    slack: float  # min over conditions of eig_min(G) - ||R||_2 (and of multiplier eigs)
    shell_ok: bool  # both ends' level sets lie in the shell
    verified: bool


def check_interval(
    model,
    a: EndPoint,
    b: EndPoint,
    M_a: np.ndarray,
    M_b: np.ndarray,
    h: float,
    certificate: IntervalSolution,
    *,
    order: int,
    remainder: bool,
    structure: IntervalStructure,
    T: np.ndarray | None = None,
) -> IntervalCheck:
    """Prove ``C <= 0`` on the whole interval from the stored shapes and data.

    Every polynomial is rebuilt here from ``a, b, M_a, M_b`` (not taken from
    the solve), with the shape ``Y_b = T M_b T`` of the stored ``M_b``.
    """
    st = structure
    T = scaling_matrix(M_a, 1.0) if T is None else T
    x0dot = (b.x0 - a.x0) / h
    eps = model.interval_disturbance(M_a, st.r_out, a, b, order) if remainder else 0.0
    conditions = split_conditions(model.uncertainty_parts(eps))
    Y_a, Y_b = T @ M_a @ T, T @ M_b @ T
    shell_ok = True
    for Y in (Y_a, Y_b):
        eig = np.linalg.eigvalsh(0.5 * (Y + Y.T))
        shell_ok &= bool(eig[0] >= 1.0 / st.r_out and eig[-1] <= 1.0 / st.r_in)
    y_a, y_b = Y_a.ravel(), Y_b.ravel()
    w_a, w_b = (T @ M_a).ravel(), (T @ M_b).ravel()
    min_eig, max_res, slack = np.inf, 0.0, np.inf
    if len(certificate.blocks) != N_BERNSTEIN or any(
        len(row) != len(conditions) for row in certificate.blocks
    ):
        return IntervalCheck(np.nan, np.nan, -np.inf, shell_ok, False)
    embed = st.split_embed
    for k, (theta, with_drift, sign) in enumerate(conditions):
        Og_a = deviation_operator(model, a, x0dot, T, theta, order, st, with_drift)
        Og_b = deviation_operator(model, b, x0dot, T, theta, order, st, with_drift)
        values = bernstein_values(st, Og_a, Og_b, y_a, y_b, w_a, w_b, h, with_drift)
        for j in range(N_BERNSTEIN):
            value = values[j] + sign * (embed @ certificate.split[j]) if sign else values[j]
            eig, res, proof = block_slack(st, value, certificate.blocks[j][k])
            min_eig = min(min_eig, eig)
            max_res = max(max_res, res)
            slack = min(slack, proof)
    verified = bool(np.isfinite(slack) and slack >= CERTIFICATE_TOL and shell_ok)
    return IntervalCheck(min_eig, max_res, slack, shell_ok, verified)


def check_interval_solution(program: IntervalProgram, solution: IntervalSolution) -> IntervalCheck:
    """A quick check of a solve against its own program (to accept inaccurate solves)."""
    st = program.structure
    y = solution.Y.ravel()
    slack, min_eig, max_res = np.inf, np.inf, 0.0
    for j in range(N_BERNSTEIN):
        for k in range(program.L.shape[1]):
            value = program.L[j, k] @ y + program.c[j, k]
            if program.signs[k]:
                value = value + program.signs[k] * (st.split_embed @ solution.split[j])
            eig, res, proof = block_slack(st, value, solution.blocks[j][k])
            min_eig, max_res, slack = min(min_eig, eig), max(max_res, res), min(slack, proof)
    return IntervalCheck(min_eig, max_res, slack, True, bool(slack >= CERTIFICATE_TOL))
