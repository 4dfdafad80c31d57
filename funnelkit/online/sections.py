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
    """Swept sections of every funnel, padded to ``M`` sections (``valid``)."""

    names: tuple[str, ...]
    start: np.ndarray  # (F, 4) x0[0] of each funnel
    end: np.ndarray  # (F, 4) x0[-1]
    duration: np.ndarray  # (F,)
    valid: np.ndarray  # (F, M) bool
    interval: np.ndarray  # (F, M) int, i
    t_end: np.ndarray  # (F, M) t_{i+1}
    origin: np.ndarray  # (F, M, 2) x0_i position
    delta: np.ndarray  # (F, M, 4)
    W: np.ndarray  # (F, M, 2, 2)
    G: np.ndarray  # (F, M, 2, 4)
    d: np.ndarray  # (F, M, 4)
    Winv: np.ndarray  # (F, M, 2, 2)
    seg_lo: np.ndarray  # (F, M, 2) bounding box of the centre segment (own frame)
    seg_hi: np.ndarray  # (F, M, 2)
    half: np.ndarray  # (F, M, 2) half-widths of E_k's shadow: box = seg -/+ half
    reach: np.ndarray  # (F, M) largest distance of a section point from the start position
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


def library_sections(library: FunnelLibrary) -> LibrarySections:
    per = [funnel_sections(f) for f in library.funnels]
    F = len(per)
    M = max(len(p["interval"]) for p in per)
    out = {}
    for key, sample in per[0].items():
        shape = (F, M) + sample.shape[1:]
        array = np.zeros(shape, dtype=sample.dtype)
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
    shift = np.empty(F)
    turn = np.empty(F)
    for f, funnel in enumerate(library.funnels):
        S_inv = np.linalg.inv(funnel.S[-1])
        shift[f] = np.sqrt(funnel.rho[-1] * np.linalg.eigvalsh(S_inv[:2, :2])[-1])
        turn[f] = np.sqrt(funnel.rho[-1] * S_inv[2, 2])
    return LibrarySections(
        names=tuple(library.names),
        start=np.array([f.x0[0] for f in library.funnels]),
        end=np.array([f.x0[-1] for f in library.funnels]),
        duration=np.array([f.duration for f in library.funnels]),
        valid=valid,
        outlet_shift=shift,
        outlet_turn=turn,
        **out,
    )
