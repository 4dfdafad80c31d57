"""Swept sections: the pieces a funnel is checked in, precomputed once per library.

Between samples ``t_i`` and ``t_{i+1}`` the funnel is
``X(t) = {x : (x - x0(t))' S(t) (x - x0(t)) <= rho(t)}`` with ``x0``, ``S`` and
``rho`` linear in ``t``.  Writing ``a = (t - t_i) / h`` and ``y = x - x0(t)``,

    y' S(t) y - rho(t) = (1 - a) (y' S_i y - rho_i) + a (y' S_{i+1} y - rho_{i+1}),

so ``y' S(t) y <= rho(t)`` forces one of the two terms to be ``<= 0``: the
centred section at ``t`` lies in the union of the centred end sections.  The
centre ``x0(t)`` runs along the segment ``[x0_i, x0_{i+1}]``, hence

    X(t) subset  (E_i (+) segment)  union  (E_{i+1} (+) segment)      (*)

for every ``t`` in the interval, where ``E_k = {y' S_k y <= rho_k}`` and (+) is
the Minkowski sum.  Each of the two *swept sections* on the right is convex
and is what QP (7) checks, with one extra variable ``s in [0, 1]`` for the
position of the centre on the segment.  (*) is exact set containment, so a
funnel whose swept sections miss a tree misses it at every instant, not just
at the samples.

*Merging.*  Where the funnel changes slowly (and in the finely sampled tail of
the library's time grid), a run of consecutive swept sections is covered by
one: the chord from the first origin to the last end (+) an ellipse ``W_c``
containing every member's shadow (+) a disc of radius ``grow``, the largest
distance of the members' segment ends from the chord.  Every member lies
inside, so the cover is sound; it is used only while ``W_c`` exceeds each
member's shadow by at most ``1 + MERGE_TOL`` in every direction and the chord
offset stays below ``MERGE_TOL`` times its smallest semi-axis
(:func:`merge_sections`).  A cover is checked by its position shadow
(:func:`shadow_whitening`).  Look-ahead rows (:func:`grown_sections`) are
merged with the looser ``MERGE_TOL_LOOK_AHEAD``.

A single interval ``i`` gives two sections, end shapes ``k = i`` and ``i + 1``.
Their data in the funnel's own frame, relative to ``x0_i``:

- ``delta (4,)``: ``x0_{i+1} - x0_i`` (heading difference wrapped);
- ``W (2, 2)``: ``rho_k (S_k^-1)_pp``, the position shadow of ``E_k / rho_k``
  (``V(x)/rho_k <= c`` projects onto ``{p : p' W^-1 p <= c}``);
- ``G (2, 4)`` and ``d (4,)``: the whitening ``S_k / rho_k = F F'``,
  ``w = F' y`` with ``G = (F'^-1)_pos`` and ``d = F' delta``, so QP (7) reads
  ``min |w - s d|^2`` s.t. the tree's rows ``a . (G w) <= beta``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from funnelkit.core.arrays import wrap_angle
from funnelkit.library.types import Funnel, FunnelLibrary
from funnelkit.models import model_for_library

#: Consecutive sections are merged into one cover while the cover is at most
#: 1 + MERGE_TOL times each member's shape (see :func:`merge_sections`).
MERGE_TOL = 0.1
#: The same for look-ahead rows (already grown by the outlet's pose errors).
MERGE_TOL_LOOK_AHEAD = 0.1


@dataclass(frozen=True)
class LibrarySections:
    """Swept sections of every funnel, padded to ``M`` sections (``valid``).

    Section arrays have one row per *check row* ``R = F + F^2``: row ``f < F``
    is funnel ``f`` placed exactly; row ``look_ahead(i, j) = F + i F + j`` is
    funnel ``j`` placed after ``i`` at ``i``'s nominal end, grown for the pose
    errors ``i``'s outlet allows (:func:`grown_sections`).  ``start``, ``end``,
    ``duration`` and the outlet extents are per library funnel.
    """

    #: The checks grow the trees (by ``eps``), not the funnels: see :func:`planner.largest_eps`.
    grows_trees = True

    names: tuple[str, ...]
    start: np.ndarray  # (F, 4) x0[0] of each funnel (per library funnel)
    end: np.ndarray  # (F, 4) x0[-1]
    duration: np.ndarray  # (F,)
    valid: np.ndarray  # (R, M) bool
    interval: np.ndarray  # (R, M) int, first interval i of the section
    interval_end: np.ndarray  # (R, M) int, last interval it covers
    t_end: np.ndarray  # (R, M) t_{i+1}
    origin: np.ndarray  # (R, M, 2) x0_i position
    delta: np.ndarray  # (R, M, 4)
    W: np.ndarray  # (R, M, 2, 2)
    G: np.ndarray  # (R, M, 2, 4)
    d: np.ndarray  # (R, M, 4)
    Winv: np.ndarray  # (R, M, 2, 2)
    seg_lo: np.ndarray  # (R, M, 2) bounding box of the centre segment (own frame)
    seg_hi: np.ndarray  # (R, M, 2)
    half: np.ndarray  # (R, M, 2) half-widths of E_k's shadow: box = seg -/+ half
    reach: np.ndarray  # (R, M) largest distance of a section point from the start position
    grow: np.ndarray  # (R, M) distance (m) the trees are grown by for this row
    outlet_shift: np.ndarray  # (F,) largest start error of a successor (m): outlet offset
    outlet_turn: np.ndarray  # (F,) largest heading offset inside the outlet (rad)

    def __post_init__(self):
        for name in self.__dataclass_fields__:
            value = getattr(self, name)
            if isinstance(value, np.ndarray):
                value.setflags(write=False)

    @property
    def count(self) -> int:
        return len(self.names)

    def look_ahead(self, parent, child):
        """The check row of funnel ``child`` placed after funnel ``parent``."""
        return self.count + np.asarray(parent) * self.count + np.asarray(child)


def shadow_whitening(W: np.ndarray, delta: np.ndarray, position):
    """``G (.., 2, n)`` and ``d (.., n)`` of QP (7) for a section known only by
    its position shadow ``W`` (``n`` the state dimension, ``delta (.., n)``,
    ``position`` the model's position coordinates): the pseudo shape ``S/rho =
    blockdiag(W^-1, I)`` has exactly that shadow, and its free non-position
    coordinates drop out."""
    pos = list(position)
    F2 = np.linalg.cholesky(np.linalg.inv(W))  # W^-1 = F2 F2'
    G = np.zeros(W.shape[:-2] + (len(pos), np.shape(delta)[-1]))
    G[..., pos] = np.linalg.inv(np.swapaxes(F2, -1, -2))
    d = np.array(delta, dtype=float, copy=True)
    d[..., pos] = np.einsum("...ji,...j->...i", F2, d[..., pos])
    return G, d


def _gen_eig_max(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """Largest eigenvalue of ``A^-1 B`` for SPD 2x2 ``A``, symmetric ``B`` (broadcast)."""
    detA = A[..., 0, 0] * A[..., 1, 1] - A[..., 0, 1] ** 2
    detB = B[..., 0, 0] * B[..., 1, 1] - B[..., 0, 1] ** 2
    tr = (
        A[..., 0, 0] * B[..., 1, 1]
        + A[..., 1, 1] * B[..., 0, 0]
        - 2.0 * A[..., 0, 1] * B[..., 0, 1]
    )
    return (tr + np.sqrt(np.maximum(tr * tr - 4.0 * detA * detB, 0.0))) / (2.0 * detA)


def _cover(W: np.ndarray, points: np.ndarray):
    """Cover of swept sections with shapes ``W (g, 2, 2)`` whose segment endpoints,
    in order, are ``points``: ``(W_c, inflation, off)`` with ``W_c = alpha W_ref``
    containing every ``W_k`` (``W_ref`` the largest), ``inflation`` the most
    ``W_c`` exceeds a member in any direction, ``off`` the largest distance of
    the points from the chord ``points[0] -> points[-1]``."""
    ref = W[np.argmax(W[:, 0, 0] + W[:, 1, 1])]
    cover = float(np.max(_gen_eig_max(ref, W))) * ref
    inflation = float(np.sqrt(np.max(_gen_eig_max(W, cover))))
    chord = points[-1] - points[0]
    length2 = float(chord @ chord)
    rel = points - points[0]
    s = np.clip(rel @ chord / length2, 0.0, 1.0) if length2 > 0 else np.zeros(len(points))
    off = float(np.max(np.linalg.norm(rel - s[:, None] * chord, axis=1)))
    return cover, inflation, off


def raw_sections(funnel: Funnel, position) -> dict[str, np.ndarray]:
    """The two swept sections of every interval, with QP (7) in the full state
    (``position``: the model's position coordinates)."""
    pos = list(position)
    N = len(funnel.t)
    x0 = funnel.x0
    delta = np.diff(x0, axis=0)
    delta[:, list(funnel.angular)] = wrap_angle(delta[:, list(funnel.angular)])
    W_all = funnel.derived.shadow(pos)
    F_all = np.linalg.cholesky(funnel.derived.shape)  # S / rho = F F'
    G_all = np.linalg.inv(np.swapaxes(F_all, 1, 2))[:, pos, :]
    intervals = np.repeat(np.arange(N - 1), 2)
    ends = intervals + np.tile([0, 1], N - 1)
    return {
        "interval": intervals,
        "interval_end": intervals,
        "t_end": funnel.t[intervals + 1],
        "origin": x0[intervals][:, pos],
        "delta": delta[intervals],
        "W": W_all[ends],
        "G": G_all[ends],
        "d": np.einsum("mji,mj->mi", F_all[ends], delta[intervals]),
        "grow": np.zeros(len(intervals)),
    }


def merge_sections(sec: dict, position, tol: float = MERGE_TOL) -> dict:
    """Greedily cover runs of consecutive sections by one section each (sound: see
    the module docstring) while the cover's inflation is at most ``1 + tol`` and
    its chord offset at most ``tol`` times its smallest semi-axis (``position``:
    the model's position coordinates)."""
    pos = list(position)
    W, origin, delta, grow = sec["W"], sec["origin"], sec["delta"], sec["grow"]
    ends = origin + delta[:, pos]
    M = len(W)
    out = {key: [] for key in sec}
    i = 0
    while i < M:
        j, best = i + 1, None
        while j < M:
            points = np.concatenate([origin[i : j + 1, None], ends[i : j + 1, None]], axis=1)
            cover, inflation, off = _cover(W[i : j + 1], points.reshape(-1, len(pos)))
            extra = off + float(np.max(grow[i : j + 1]))
            if inflation > 1.0 + tol or extra > tol * np.sqrt(np.linalg.eigvalsh(cover)[0]):
                break
            best = (cover, extra, j)
            j += 1
        if best is None:  # a single section: keep it as it is
            for key in sec:
                out[key].append(sec[key][i])
            i += 1
            continue
        cover, extra, j = best
        chord = np.zeros(delta.shape[-1])
        chord[pos] = ends[j] - origin[i]
        G, d = shadow_whitening(cover, chord, pos)
        for key, value in (
            ("interval", sec["interval"][i]),
            ("interval_end", sec["interval_end"][j]),
            ("t_end", sec["t_end"][j]),
            ("origin", origin[i]),
            ("delta", chord),
            ("W", cover),
            ("G", G),
            ("d", d),
            ("grow", extra),
        ):
            out[key].append(value)
        i = j + 1
    return {key: np.array(value) for key, value in out.items()}


def finish_sections(sec: dict, start: np.ndarray, position) -> dict:
    """Add the derived arrays: ``Winv``, segment box, half-widths, reach
    (``position``: the model's position coordinates)."""
    pos = list(position)
    W = sec["W"]
    a = sec["origin"]
    b = a + sec["delta"][:, pos]
    semi = np.sqrt(np.linalg.eigvalsh(W)[:, -1])
    p0 = start[pos]
    reach = np.maximum(np.linalg.norm(a - p0, axis=1), np.linalg.norm(b - p0, axis=1))
    return dict(
        sec,
        Winv=np.linalg.inv(W),
        seg_lo=np.minimum(a, b),
        seg_hi=np.maximum(a, b),
        half=np.sqrt(np.diagonal(W, axis1=1, axis2=2)),
        reach=reach + semi + sec["grow"],
    )


SECTION_KEYS = (
    "interval",
    "interval_end",
    "t_end",
    "origin",
    "delta",
    "W",
    "Winv",
    "G",
    "d",
    "seg_lo",
    "seg_hi",
    "half",
    "reach",
    "valid",
    "grow",
)


def _padded(per: list[dict], M: int) -> dict[str, np.ndarray]:
    F = len(per)
    out = {}
    for key in SECTION_KEYS:
        if key == "valid":
            continue
        sample = per[0][key]
        array = np.zeros((F, M) + sample.shape[1:], dtype=sample.dtype)
        for f, p in enumerate(per):
            array[f, : len(p[key])] = p[key]
        out[key] = array
    # Padding: unit shapes and empty boxes, so padded sections never match.
    valid = np.zeros((F, M), dtype=bool)
    for f, p in enumerate(per):
        n = len(p["interval"])
        valid[f, :n] = True
        out["W"][f, n:] = np.eye(out["W"].shape[-1])
        out["Winv"][f, n:] = np.eye(out["W"].shape[-1])
        out["seg_lo"][f, n:] = np.inf
        out["seg_hi"][f, n:] = -np.inf
    out["valid"] = valid
    return out


def outlet_pose_shape(funnel: Funnel, heading: int | None, position) -> np.ndarray:
    """``Sigma (3, 3)``: the outlet's pose errors ``(dx, dy, dpsi)`` (own frame) fill
    ``{e : e' Sigma^-1 e <= 1}`` (the outlet's shadow on the position coordinates
    ``position`` and the heading ``heading``; without a heading, the last row and
    column are zero)."""
    pos = list(position)
    S_inv = funnel.derived.shape_inv[-1]
    if heading is None:
        Sigma = np.zeros((len(pos) + 1, len(pos) + 1))
        Sigma[: len(pos), : len(pos)] = S_inv[np.ix_(pos, pos)]
        return Sigma
    index = [*pos, heading]
    return S_inv[np.ix_(index, index)]


def grown_sections(
    sec: dict, start: np.ndarray, Sigma: np.ndarray, phi: float, rotate: bool, position
) -> dict:
    """A funnel's sections ``sec`` grown for every placement its predecessor's outlet allows.

    The predecessor ends at pose error ``e = (e_p, e_psi)`` with ``e' Sigma^-1 e <= 1``;
    ``j`` is placed there, which moves its own-frame point ``q`` (``v = q - start``) by

        R(phi) e_p + (R(-e_psi) - I) v  =  [R(phi), perp(v)] e  +  r,
        |r| <= (e_psi^2 / 2 + |e_psi|^3 / 6) |v|,          perp(v) = (v_y, -v_x),

    ``phi`` the fixed turn between the two own frames.  Over a section, ``v`` is
    its centre ``v_c`` up to ``a`` (half the segment plus the largest semi-axis),
    which adds ``|e_psi| a``.  So every placement's section lies in the nominal
    section (+) ellipse ``D = L Sigma L'`` (``L = [R(phi), perp(v_c)]``) (+)
    disc(``grow``); the ellipse sum is covered by ``(1 + 1/l) W + (1 + l) D``
    (``l = sqrt(tr W / tr D)``, the trace-optimal outer ellipse), and ``grow``
    is added to the trees.  With placement ``shift-xy`` nothing rotates:
    ``L = [I, 0]``, ``grow = 0``.  ``position``: the model's position coordinates.
    """
    pos = list(position)
    W, origin, delta = sec["W"], sec["origin"], sec["delta"]
    M = len(W)
    c, s = np.cos(phi), np.sin(phi)
    v = origin + 0.5 * delta[:, pos] - start[pos]
    p = len(pos)  # the planar pose errors: p position rows, then the heading
    L = np.zeros((M, p, p + 1))
    L[:, :, :p] = np.array([[c, -s], [s, c]]) if rotate else np.eye(p)
    if rotate:
        L[:, 0, p], L[:, 1, p] = v[:, 1], -v[:, 0]
    D = L @ Sigma @ np.swapaxes(L, 1, 2)
    trW = np.trace(W, axis1=1, axis2=2)
    trD = np.trace(D, axis1=1, axis2=2)
    with np.errstate(divide="ignore", invalid="ignore"):
        lam = np.sqrt(trW / trD)[:, None, None]
        Wg = np.where(np.isfinite(lam), (1.0 + 1.0 / lam) * W + (1.0 + lam) * D, W)
    tau = float(np.sqrt(Sigma[2, 2])) if rotate else 0.0
    a = 0.5 * np.linalg.norm(delta[:, pos], axis=1) + np.sqrt(np.linalg.eigvalsh(W)[:, -1])
    a = a + sec["grow"]
    grow = tau * a + (0.5 * tau**2 + tau**3 / 6.0) * (np.linalg.norm(v, axis=1) + a)
    G, d = shadow_whitening(Wg, delta, pos)
    return dict(sec, W=Wg, G=G, d=d, grow=sec["grow"] + grow)


#: QP (7) is posed in this many whitened coordinates (the plane's state dimension).
QP_DIM = 4


def reduce_whitening(G: np.ndarray, d: np.ndarray, k: int = QP_DIM):
    """``G (.., 2, n)``, ``d (.., n)`` of QP (7) in at most ``k >= 3`` coordinates.

    QP (7) is ``min |w - s d|^2`` subject to rows on ``G w``.  Write ``w = Q a +
    w_perp`` with ``Q`` an orthonormal basis of the span of ``G``'s rows and
    ``d`` (dimension <= 3): ``G w_perp = 0`` and ``|w - s d|^2 = |a - s Q'd|^2 +
    |w_perp|^2``, so the optimum has ``w_perp = 0`` and the QP in ``(G Q, Q'd)``
    has the same value, exactly.  States of dimension <= k are left as they are.
    """
    p, n = G.shape[-2:]
    if n <= k:
        return G, d
    flat_G = G.reshape(-1, p, n)
    flat_d = d.reshape(-1, n)
    out_G = np.zeros((len(flat_G), p, k))
    out_d = np.zeros((len(flat_d), k))
    for i, (g, v) in enumerate(zip(flat_G, flat_d)):
        Q, R = np.linalg.qr(np.column_stack([g.T, v]))  # (n, 3)
        out_G[i, :, :3] = g @ Q
        out_d[i, :3] = Q.T @ v
    return out_G.reshape(G.shape[:-1] + (k,)), out_d.reshape(d.shape[:-1] + (k,))


def library_sections(
    library: FunnelLibrary,
    tol: float = MERGE_TOL,
    tol_look_ahead: float = MERGE_TOL_LOOK_AHEAD,
    start_error=None,
) -> LibrarySections:
    """Rows ``0..F-1``: each funnel placed exactly.  Row ``F + i F + j``: funnel
    ``j`` as a look-ahead after ``i``, grown by :func:`grown_sections` for the
    start errors ``Sigma`` of ``j``: by default ``i``'s outlet pose errors
    (:func:`outlet_pose_shape`; ``j`` placed at the actual end pose), else
    ``start_error(i, j)`` (a translation-only placement off the end pose,
    :mod:`funnels`)."""
    model = model_for_library(library)
    heading, position = model.heading_index, list(model.position)
    if len(position) != 2:
        raise ValueError(f"the planar QP (7) check needs a 2-D workspace; the {model.name} "
                         f"model's is {len(position)}-D (use the swept-shadow check)")
    block, p = np.ix_(position, position), len(position)
    funnels = library.funnels
    F = len(funnels)
    merged = [merge_sections(raw_sections(f, position), position, tol) for f in funnels]
    per = [finish_sections(m, f.x0[0], position) for m, f in zip(merged, funnels)]
    rotate = library.placement == "shift-xy-heading" and heading is not None
    shift = np.empty(F)
    turn = np.empty(F)
    for i, fi in enumerate(funnels):
        S_inv = fi.derived.S_inv[-1]
        turn[i] = np.sqrt(fi.rho[-1] * S_inv[heading, heading]) if rotate else 0.0
        if start_error is None:  # every successor starts at the actual end pose
            outlet = outlet_pose_shape(fi, heading if rotate else None, position)
            sigmas = [outlet] * F
            shift[i] = np.sqrt(fi.rho[-1] * np.linalg.eigvalsh(S_inv[block])[-1])
        else:  # pose errors: the position rows first, then the heading
            sigmas = [start_error(i, j) for j in range(F)]
            shift[i] = max(float(np.sqrt(np.linalg.eigvalsh(Sg[:p, :p])[-1])) for Sg in sigmas)
        for j, (fj, Sigma) in enumerate(zip(funnels, sigmas)):
            phi = float(wrap_angle(fi.x0[-1, heading] - fj.x0[0, heading])) if rotate else 0.0
            grown = grown_sections(merged[j], fj.x0[0], Sigma, phi, rotate, position)
            per.append(finish_sections(merge_sections(grown, position, tol_look_ahead),
                                       fj.x0[0], position))
    out = _padded(per, max(len(p["interval"]) for p in per))
    out["G"], out["d"] = reduce_whitening(out["G"], out["d"])
    return LibrarySections(
        names=tuple(library.names),
        start=np.array([f.x0[0] for f in funnels]),
        end=np.array([f.x0[-1] for f in funnels]),
        duration=np.array([f.duration for f in funnels]),
        outlet_shift=shift,
        outlet_turn=turn,
        **out,
    )
