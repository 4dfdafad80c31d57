"""What every consumer derives from a stored funnel, computed once (STYLE 14).

A funnel is ``{x : (x - x0(t))' S(t) (x - x0(t)) <= rho(t)}`` in its own frame,
stored at samples ``t_k``.  The online planner (sections, the inlet test,
placement errors), the 3-D swept shadow, the offline composability check, the
plots and the API all ask the same few questions of it, and
:class:`DerivedFunnel` answers them, for every sample at once:

- the *shape* ``M_k = S_k / rho_k`` (the section is ``x' M_k x <= 1``) and its
  inverse ``rho_k S_k^-1`` (the section's spread);
- the *shadow* on coordinates ``c``: ``W_k = (rho_k S_k^-1)[c, c]``, the
  section projects onto ``{p : p' W_k^-1 p <= 1}``;
- the half-widths ``sqrt(diag(rho_k S_k^-1))`` along each coordinate;
- *interpolation* between samples (:meth:`weights`: the interval and the
  fraction, as :meth:`Funnel.interpolate` uses them) and ``V/rho`` at a state,
  whose value at ``t = 0`` is the inlet test.

Each is computed from the stored arrays with one formula (so every consumer
gets the same bits), lazily, and kept: ``funnel.derived`` is built once per
:class:`~funnelkit.library.types.Funnel`.
"""

from __future__ import annotations

import bisect
from functools import cached_property

import numpy as np


class DerivedFunnel:
    """The derived quantities of one stored funnel (see the module docstring).

    Arrays are read-only, indexed by sample first: ``(N, n, n)`` for the shapes."""

    def __init__(self, funnel):
        self.funnel = funnel

    @staticmethod
    def _frozen(array: np.ndarray) -> np.ndarray:
        array.setflags(write=False)
        return array

    @cached_property
    def S_inv(self) -> np.ndarray:
        """``S_k^-1`` ``(N, n, n)``."""
        return self._frozen(np.linalg.inv(self.funnel.S))

    @cached_property
    def shape(self) -> np.ndarray:
        """``M_k = S_k / rho_k`` ``(N, n, n)``: the section is ``xbar' M_k xbar <= 1``."""
        f = self.funnel
        return self._frozen(f.S / f.rho[:, None, None])

    @cached_property
    def shape_inv(self) -> np.ndarray:
        """``rho_k S_k^-1`` ``(N, n, n)``, the inverse of :attr:`shape`."""
        return self._frozen(self.funnel.rho[:, None, None] * self.S_inv)

    def shadow(self, coords) -> np.ndarray:
        """``W_k = (rho_k S_k^-1)[c, c]`` ``(N, d, d)`` for the coordinates ``coords``:
        section ``k`` projects onto ``{p : p' W_k^-1 p <= 1}`` there."""
        c = list(coords)
        return self.shape_inv[:, c][:, :, c]

    def half_widths(self, index: int) -> np.ndarray:
        """Half-widths ``(n,)`` of section ``index`` along each coordinate."""
        return np.sqrt(self.funnel.rho[index] * np.diag(self.S_inv[index]))

    @cached_property
    def times(self) -> list[float]:
        """The sample times as floats (a flight looks them up thousands of times a second)."""
        return [float(t) for t in self.funnel.t]

    def weights(self, t: float) -> tuple[int, float]:
        """``(i, a)``: time ``t`` (clipped to the funnel's) lies in interval ``i``,
        a fraction ``a`` of the way; a field is ``(1 - a) f_i + a f_{i+1}`` there."""
        times = self.times
        t = min(max(float(t), times[0]), times[-1])
        i = min(max(bisect.bisect_right(times, t) - 1, 0), len(times) - 2)
        return i, (t - times[i]) / (times[i + 1] - times[i])

    def ratio(self, x, t: float) -> float:
        """``V(x, t) / rho(t)`` at own-frame state ``x`` (at most 1 inside); at
        ``t = t_0`` this is the inlet test."""
        f = self.funnel
        return f.value(x, t) / float(f.interpolate("rho", t))
