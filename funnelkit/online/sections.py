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

Section ``2 i + e`` is interval ``i`` with end shape ``k = i + e``.  Its data
in the funnel's own frame, relative to ``x0_i``:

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

from funnelkit.arrays import wrap_angle
from funnelkit.library import Funnel, FunnelLibrary


@dataclass(frozen=True)
class LibrarySections:
    """Swept sections of every funnel, padded to ``M`` sections (``valid``).

    Section arrays have one row per *check row* ``R = F + F^2``: row ``f < F``
    is funnel ``f`` placed exactly; row ``look_ahead(i, j) = F + i F + j`` is
    funnel ``j`` placed after ``i`` at ``i``'s nominal end, grown for the pose
    errors ``i``'s outlet allows (:func:`grown_sections`).  ``start``, ``end``,
    ``duration`` and the outlet extents are per library funnel.
    """

    names: tuple[str, ...]
    start: np.ndarray  # (F, 4) x0[0] of each funnel (per library funnel)
    end: np.ndarray  # (F, 4) x0[-1]
    duration: np.ndarray  # (F,)
    valid: np.ndarray  # (R, M) bool
    interval: np.ndarray  # (R, M) int, i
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
    outlet_shift: np.ndarray  # (F,) largest position offset inside the outlet (m)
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


def funnel_sections(funnel: Funnel) -> dict[str, np.ndarray]:
    """The swept-section arrays of one funnel (see the module docstring)."""
    N = len(funnel.t)
    x0 = funnel.x0
    delta = np.diff(x0, axis=0)
    delta[:, list(funnel.angular)] = wrap_angle(delta[:, list(funnel.angular)])
    S_inv = np.linalg.inv(funnel.S)
    W_all = funnel.rho[:, None, None] * S_inv[:, :2, :2]
    F_all = np.linalg.cholesky(funnel.S / funnel.rho[:, None, None])  # S / rho = F F'
    G_all = np.linalg.inv(np.swapaxes(F_all, 1, 2))[:, :2, :]
    intervals = np.repeat(np.arange(N - 1), 2)
    ends = intervals + np.tile([0, 1], N - 1)
    d = np.einsum("mji,mj->mi", F_all[ends], delta[intervals])
    W = W_all[ends]
    half = np.sqrt(np.diagonal(W, axis1=1, axis2=2))
    a, b = x0[intervals, :2], x0[intervals + 1, :2]
    p0 = x0[0, :2]
    semi = np.sqrt(np.linalg.eigvalsh(W)[:, -1])
    reach = np.maximum(np.linalg.norm(a - p0, axis=1), np.linalg.norm(b - p0, axis=1)) + semi
    return {
        "interval": intervals,
        "t_end": funnel.t[intervals + 1],
        "origin": a,
        "delta": delta[intervals],
        "W": W,
        "G": G_all[ends],
        "d": d,
        "Winv": np.linalg.inv(W),
        "seg_lo": np.minimum(a, b),
        "seg_hi": np.maximum(a, b),
        "half": half,
        "reach": reach,
    }


SECTION_KEYS = ("interval", "t_end", "origin", "delta", "W", "Winv", "G", "d",
                "seg_lo", "seg_hi", "half", "reach", "valid", "grow")


def _padded(per: list[dict], M: int) -> dict[str, np.ndarray]:
    F = len(per)
    out = {}
    for key, sample in per[0].items():
        array = np.zeros((F, M) + sample.shape[1:], dtype=sample.dtype)
        for f, p in enumerate(per):
            array[f, : len(p[key])] = p[key]
        out[key] = array
    # Padding: unit shapes and empty boxes, so padded sections never match.
    valid = np.zeros((F, M), dtype=bool)
    for f, p in enumerate(per):
        n = len(p["interval"])
        valid[f, :n] = True
        out["W"][f, n:] = np.eye(2)
        out["Winv"][f, n:] = np.eye(2)
        out["seg_lo"][f, n:] = np.inf
        out["seg_hi"][f, n:] = -np.inf
    out["valid"] = valid
    return out


def outlet_pose_shape(funnel: Funnel) -> np.ndarray:
    """``Sigma (3, 3)``: the outlet's pose errors ``(dx, dy, dpsi)`` (own frame) fill
    ``{e : e' Sigma^-1 e <= 1}`` (the outlet's shadow on the cyclic coordinates)."""
    return funnel.rho[-1] * np.linalg.inv(funnel.S[-1])[:3, :3]


def grown_sections(base: dict, j: int, Sigma: np.ndarray, phi: float, rotate: bool) -> dict:
    """Funnel ``j``'s sections grown for every placement its predecessor's outlet allows.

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
    ``L = [I, 0]``, ``grow = 0``.
    """
    W = base["W"][j]
    origin, delta = base["origin"][j], base["delta"][j]
    M = len(W)
    c, s = np.cos(phi), np.sin(phi)
    v = origin + 0.5 * delta[:, :2] - base["start"][j, :2]
    L = np.zeros((M, 2, 3))
    L[:, :, :2] = np.array([[c, -s], [s, c]]) if rotate else np.eye(2)
    if rotate:
        L[:, 0, 2], L[:, 1, 2] = v[:, 1], -v[:, 0]
    D = L @ Sigma @ np.swapaxes(L, 1, 2)
    trW = np.trace(W, axis1=1, axis2=2)
    trD = np.trace(D, axis1=1, axis2=2)
    with np.errstate(divide="ignore"):
        lam = np.sqrt(trW / trD)[:, None, None]
    with np.errstate(divide="ignore", invalid="ignore"):
        Wg = np.where(np.isfinite(lam), (1.0 + 1.0 / lam) * W + (1.0 + lam) * D, W)
    valid = base["valid"][j]
    Wg[~valid] = np.eye(2)
    tau = float(np.sqrt(Sigma[2, 2])) if rotate else 0.0
    a = 0.5 * np.linalg.norm(delta[:, :2], axis=1) + np.sqrt(np.linalg.eigvalsh(W)[:, -1])
    grow = tau * a + (0.5 * tau**2 + tau**3 / 6.0) * (np.linalg.norm(v, axis=1) + a)
    F2 = np.linalg.cholesky(np.linalg.inv(Wg))  # W'^-1 = F2 F2'
    G = np.zeros((M, 2, 4))
    G[:, :, :2] = np.linalg.inv(np.swapaxes(F2, 1, 2))
    d = delta.copy()
    d[:, :2] = np.einsum("mji,mj->mi", F2, delta[:, :2])
    out = {key: base[key][j].copy() for key in SECTION_KEYS}
    half = np.sqrt(np.diagonal(Wg, axis1=1, axis2=2))
    out.update(W=Wg, Winv=np.linalg.inv(Wg), G=G, d=d, half=half, grow=np.where(valid, grow, 0.0))
    return out


def library_sections(library: FunnelLibrary) -> LibrarySections:
    """Rows ``0..F-1``: each funnel placed exactly.  Row ``F + i F + j``: funnel
    ``j`` as a look-ahead after ``i``, grown by :func:`grown_sections`."""
    per = [funnel_sections(f) for f in library.funnels]
    F = len(per)
    M = max(len(p["interval"]) for p in per)
    base = _padded(per, M)
    base["grow"] = np.zeros((F, M))
    base["start"] = np.array([f.x0[0] for f in library.funnels])
    rotate = library.placement == "shift-xy-heading"
    rows = [base]
    for i, fi in enumerate(library.funnels):
        Sigma = outlet_pose_shape(fi)
        for j, fj in enumerate(library.funnels):
            phi = float(wrap_angle(fi.x0[-1, 2] - fj.x0[0, 2])) if rotate else 0.0
            grown = grown_sections(base, j, Sigma, phi, rotate)
            rows.append({key: value[None] for key, value in grown.items()})
    out = {key: np.concatenate([r[key] for r in rows]) for key in SECTION_KEYS}
    out["valid"] = np.tile(base["valid"], (1 + F, 1))
    shift = np.empty(F)
    turn = np.empty(F)
    for f, funnel in enumerate(library.funnels):
        S_inv = np.linalg.inv(funnel.S[-1])
        shift[f] = np.sqrt(funnel.rho[-1] * np.linalg.eigvalsh(S_inv[:2, :2])[-1])
        turn[f] = np.sqrt(funnel.rho[-1] * S_inv[2, 2])
    return LibrarySections(
        names=tuple(library.names),
        start=base["start"],
        end=np.array([f.x0[-1] for f in library.funnels]),
        duration=np.array([f.duration for f in library.funnels]),
        outlet_shift=shift,
        outlet_turn=turn,
        **out,
    )
