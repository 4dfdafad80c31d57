"""The swept-shadow check of many translated funnels at once: the verdicts of
:meth:`~funnelkit.online.planning.swept_shadow.SweptShadowChecker.check`,
placement by placement, with the cheap conservative bounds vectorised over
every section x obstacle pair of a batch, and the exact test only for the
pairs they leave undecided.

Each stage proves a pair clear, proves a collision, or passes the pair on;
none guesses:

1. *Walls*: the closed form, exact (:func:`~funnelkit.core.swept_qp.halfspace_value`),
   every section x wall of the batch in one expression.
2. *Boxes*: a section's box (segment ``+-`` the shape's half-widths, scaled by
   ``sqrt(cap)`` when a margin is asked) contains its swept ellipsoid (grown to
   the cap); an obstacle's box contains the obstacle.  Boxes that miss prove the
   pair's value ``>= 1`` (``>= cap``).
3. *Faces*: every face of an obstacle is a half-space that contains it, and the
   least value over a half-space has a closed form: the largest over the faces
   is a certified lower bound.  A pair with bound ``>= 1`` (``>= cap``) is clear.
4. *Witnesses* (:meth:`BatchSweptChecker._witness`): a point of the obstacle
   whose value is ``< 1`` proves a collision: the centre segment meeting the
   obstacle, a vertex, a face's nearest point lying in the obstacle, then
   Frank-Wolfe steps over the hull of the vertices (:func:`_descend`), whose
   iterates are points of the obstacle and whose gradients give supporting
   half-spaces of the hull: a half-space's closed form ``>= 1`` proves the
   pair clear (not used when a margin is asked).
5. *Warm certificates*: the face multipliers of the QP that last certified a
   pair (:class:`CertificateCache`, keyed by funnel, section and obstacle) are
   tried on the new placement: any multipliers ``y >= 0`` aggregate the faces
   into one valid half-space (:func:`~funnelkit.core.swept_qp.aggregated_value`),
   wherever the obstacle is, so a bound ``>= 1`` proves the pair clear.
6. *Exact*: :func:`~funnelkit.core.ellipsoid.touch_value` (segment test, vertex
   upper bound, the QP with its dual certificate), pairs in order of their face
   bound, lowest first; nothing more of a placement is examined once one pair
   collides.

Stages 2 and 4 use the obstacle's vertices: a bounded :class:`HPolytope`
carries its hull's vertices, and the obstacle is their hull.  Placements
translate only (as in :mod:`swept_checker`).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from funnelkit.core.ellipsoid import touch_value
from funnelkit.core.swept_qp import aggregated_value, halfspace_closed_form, halfspace_value

#: Warm certificates kept per checker (a replan needs a few hundred).
CERTIFICATE_CACHE_SIZE = 20_000
#: Frank-Wolfe steps of the collision witness (stage 3b).
FRANK_WOLFE_STEPS = 16
#: Concatenated sections kept per checker, by the batch's funnels.
SECTION_CACHE_SIZE = 256


@dataclass(frozen=True)
class BatchVerdicts:
    """Per placement (``(Q,)`` arrays), as :class:`SweptVerdict`: ``clear``, the
    certified ``margin`` (capped; 0 when not clear), the worst pair's
    ``obstacle`` (index into the list given), ``wall`` and ``section`` (-1: none)."""

    clear: np.ndarray
    margin: np.ndarray
    obstacle: np.ndarray
    wall: np.ndarray
    section: np.ndarray


@dataclass(frozen=True)
class ObstacleArrays:
    """Known obstacles as arrays (world frame): boxes ``lo``, ``hi (O, d)``; faces
    ``A (O, K, d)``, ``b (O, K)``, padded with rows ``0 . p <= 1`` that bind
    nothing (their closed-form value is 0, below every real face's); vertices
    ``V (O, V, d)``, padded with copies of the first."""

    lo: np.ndarray
    hi: np.ndarray
    A: np.ndarray
    b: np.ndarray
    V: np.ndarray

    @classmethod
    def of(cls, polytopes, d: int) -> ObstacleArrays:
        O = len(polytopes)
        K = max((len(p.b) for p in polytopes), default=1)
        n = max((len(p.vertices) for p in polytopes), default=1)
        A, b, V = np.zeros((O, K, d)), np.ones((O, K)), np.zeros((O, n, d))
        for o, p in enumerate(polytopes):
            A[o, : len(p.b)], b[o, : len(p.b)] = p.A, p.b
            V[o] = p.vertices[np.minimum(np.arange(n), len(p.vertices) - 1)]
        return cls(V.min(axis=1), V.max(axis=1), A, b, V)

    def take(self, keep) -> ObstacleArrays:
        return ObstacleArrays(self.lo[keep], self.hi[keep], self.A[keep], self.b[keep],
                              self.V[keep])


class CertificateCache:
    """Face multipliers that certified a pair ``(key, section, obstacle id)``, in
    insertion order, the oldest dropped beyond :data:`CERTIFICATE_CACHE_SIZE`."""

    def __init__(self, size: int = CERTIFICATE_CACHE_SIZE):
        self.size = size
        self._y = {}

    def get(self, pair):
        return self._y.get(pair)

    def put(self, pair, weights) -> None:
        self._y.pop(pair, None)
        self._y[pair] = weights
        if len(self._y) > self.size:
            del self._y[next(iter(self._y))]


@dataclass(frozen=True)
class _Sections:
    """The sections of a batch's funnels, concatenated, in their own frames
    (``owner``: the placement; ``local``: the section's index in its funnel)."""

    owner: np.ndarray
    local: np.ndarray
    interval: np.ndarray
    origin: np.ndarray
    delta: np.ndarray
    W: np.ndarray
    W_inv: np.ndarray
    half: np.ndarray
    #: The walls' terms that placement does not change (``along``, ``spread``), by walls.
    wall_terms: dict = field(default_factory=dict, compare=False, repr=False)

    def walls_of(self, walls: np.ndarray):
        """``(along, spread) (S, W)`` of ``walls (W, d + 1)``: translation moves only
        the offsets."""
        key = id(walls)
        known = self.wall_terms.get(key)
        if known is None or known[0] is not walls:
            n = walls[:, :-1]
            known = (walls, self.delta @ n.T, np.einsum("kd,sde,ke->sk", n, self.W, n))
            self.wall_terms.clear()
            self.wall_terms[key] = known
        return known[1], known[2]

    @classmethod
    def of(cls, shadows) -> _Sections:
        sizes = [len(s) for s in shadows]
        W = np.concatenate([s.W for s in shadows])
        return cls(np.repeat(np.arange(len(shadows)), sizes),
                   np.concatenate([np.arange(m) for m in sizes]),
                   np.concatenate([s.interval for s in shadows]),
                   np.concatenate([s.origin for s in shadows]),
                   np.concatenate([s.delta for s in shadows]), W,
                   np.concatenate([s.W_inv for s in shadows]),
                   np.sqrt(np.diagonal(W, axis1=1, axis2=2)))


@dataclass
class _Stacked:
    """:class:`_Sections` placed: ``origin`` in the world frame, ``active`` the rows
    from each placement's first interval on."""

    sections: _Sections
    origin: np.ndarray
    active: np.ndarray

    def __getattr__(self, name):
        return getattr(self.sections, name)


@dataclass(frozen=True)
class _Faces:
    """The faces of pairs ``(section, obstacle)``, relative to the section's origin:
    ``A (P, K, d)``, offsets ``beta``, ``along = a . delta``, ``Wa = W a`` and
    ``spread = a' W a``."""

    A: np.ndarray
    beta: np.ndarray
    along: np.ndarray
    Wa: np.ndarray
    spread: np.ndarray

    @classmethod
    def of(cls, arrays: ObstacleArrays, stack: _Stacked, s, o) -> _Faces:
        A = arrays.A[o]
        beta = arrays.b[o] - np.einsum("pkd,pd->pk", A, stack.origin[s])
        Wa = A @ stack.W[s]  # W symmetric: rows are (W a_k)'
        return cls(A, beta, np.einsum("pkd,pd->pk", A, stack.delta[s]), Wa,
                   np.einsum("pkd,pkd->pk", A, Wa))

    def take(self, keep) -> _Faces:
        return _Faces(self.A[keep], self.beta[keep], self.along[keep], self.Wa[keep],
                      self.spread[keep])


class BatchSweptChecker:
    """Translated :class:`SweptShadows` against obstacles and walls, many at once
    (module docstring).  ``stats`` counts as :class:`SweptStats` does."""

    def __init__(self, solver, stats):
        self.solver = solver
        self.stats = stats
        self.certificates = CertificateCache()
        self.warm_hits = 0
        self.witness_hits = 0
        self.fw_clears = 0
        self._sections = {}

    def _stack(self, shadows, keys, translation, first_interval) -> _Stacked:
        """The batch's sections, their concatenation cached by the funnels' keys."""
        key = None if keys is None else tuple(keys)
        sections = self._sections.get(key) if key is not None else None
        if sections is None:
            sections = _Sections.of(shadows)
            if key is not None:
                if len(self._sections) >= SECTION_CACHE_SIZE:
                    del self._sections[next(iter(self._sections))]
                self._sections[key] = sections
        origin = sections.origin + translation[sections.owner]
        return _Stacked(sections, origin, sections.interval >= first_interval[sections.owner])

    def check(self, shadows, translation, first_interval, obstacles, arrays: ObstacleArrays,
              walls, margin_cap: float | None = None, keys=None, ids=None) -> BatchVerdicts:
        """Verdicts for ``shadows[q]`` moved by ``translation[q] (d,)`` (own -> world),
        its intervals before ``first_interval[q]`` left out; ``obstacles``: the
        polytopes (world frame) with their ``arrays``; ``walls (W, d + 1)``.
        ``keys[q]`` and ``ids[o]`` name the funnel and obstacle for the warm
        certificates (none kept when not given)."""
        start = time.perf_counter()
        Q = len(shadows)
        translation = np.asarray(translation, dtype=float).reshape(Q, -1)
        state = _Worsts(Q, math.inf if margin_cap is None else float(margin_cap))
        if Q == 0:
            return state.verdicts()
        stack = self._stack(shadows, keys, translation, np.asarray(first_interval, int))
        if len(walls):
            self._walls(stack, np.asarray(walls, dtype=float), state)
        pairs = self._candidates(stack, arrays, state, margin_cap is not None)
        if pairs is not None:
            self._exact(stack, shadows, translation, obstacles, arrays, pairs, state,
                        margin_cap, keys, ids)
        self.stats.seconds += time.perf_counter() - start
        return state.verdicts()

    def _walls(self, stack: _Stacked, walls: np.ndarray, state: _Worsts) -> None:
        d = stack.origin.shape[1]
        beta = walls[None, :, d] - stack.origin @ walls[:, :d].T  # (S, W)
        along, spread = stack.sections.walls_of(walls)
        values = halfspace_closed_form(along, beta, spread)
        values = np.where(stack.active[:, None], values, np.inf)
        best = np.argmin(values, axis=1)
        least = values[np.arange(len(best)), best]
        # Each placement's least row: rows are grouped by placement, in order.
        order = np.lexsort((least, stack.owner))
        first = order[np.searchsorted(stack.owner[order], np.arange(state.count))]
        state.update_all(least[first], wall=best[first], section=stack.local[first])

    def _candidates(self, stack: _Stacked, arrays: ObstacleArrays, state: _Worsts,
                    want_margin: bool):
        """Stages 2 and 3: the undecided pairs ``(section, obstacle, face bound)``,
        or None."""
        if not len(arrays.lo):
            return None
        scale = math.sqrt(max(state.cap, 1.0)) if want_margin else 1.0
        seg_lo = np.minimum(stack.origin, stack.origin + stack.delta)
        seg_hi = np.maximum(stack.origin, stack.origin + stack.delta)
        lo, hi = seg_lo - scale * stack.half, seg_hi + scale * stack.half
        live = stack.active & state.clear[stack.owner]
        meets = np.all((lo[:, None] <= arrays.hi[None]) & (hi[:, None] >= arrays.lo[None]),
                       axis=2) & live[:, None]
        s, o = np.nonzero(meets)
        self.stats.candidates += len(s)
        if not len(s):
            return None
        faces = _Faces.of(arrays, stack, s, o)
        lower = halfspace_closed_form(faces.along, faces.beta, faces.spread).max(axis=1)
        undecided = np.flatnonzero(lower < (state.cap if want_margin else 1.0))
        if not len(undecided):
            return None
        s, o, lower, faces = s[undecided], o[undecided], lower[undecided], faces.take(undecided)
        cleared = self._witness(stack, arrays, s, o, faces, state,
                                prove_clear=not want_margin)
        keep = state.clear[stack.owner[s]] & ~cleared
        s, o, lower = s[keep], o[keep], lower[keep]
        order = np.lexsort((lower, stack.owner[s]))
        return s[order], o[order], lower[order]

    def _witness(self, stack: _Stacked, arrays: ObstacleArrays, s, o, faces: _Faces,
                 state: _Worsts, prove_clear: bool = True) -> np.ndarray:
        """Stage 3b: collisions proved by a point of the obstacle inside the swept
        ellipsoid, for the undecided pairs at once, cheapest test first and only
        for placements not yet proved to collide: the centre segment meeting the
        obstacle; a vertex; a face's nearest point (the minimiser of its closed
        form) when it lies in the obstacle; Frank-Wolfe steps over the vertices'
        hull.  Each point lies in the obstacle and its value is exact, so a value
        ``< 1`` is a hit, never a guess.  The Frank-Wolfe steps also bound the
        value from below (:func:`_descend`): the pairs so proved clear are
        returned (a mask over the pairs given), when ``prove_clear``."""
        cleared = np.zeros(len(s), dtype=bool)
        A, beta, along = faces.A, faces.beta, faces.along
        origin, delta = stack.origin[s], stack.delta[s]
        idx = self._mark_hits(_segment_meets(along, beta), s, o, stack, state)
        if not len(idx):
            return cleared
        W_inv = stack.W_inv[s[idx]]
        vertices = arrays.V[o[idx]] - origin[idx][:, None]  # (P, V, d)
        values = _point_values(vertices, W_inv, delta[idx])
        best = vertices[np.arange(len(idx)), np.argmin(values, axis=1)]
        keep = self._mark_hits(values.min(axis=1) < 1.0, s[idx], o[idx], stack, state)
        idx, W_inv, vertices, best = idx[keep], W_inv[keep], vertices[keep], best[keep]
        if not len(idx):
            return cleared
        points = _face_points(faces.take(idx), delta[idx])
        inside = np.all(np.einsum("pjd,pkd->pkj", A[idx], points) <= beta[idx][:, None, :],
                        axis=2)
        values = np.where(inside, _point_values(points, W_inv, delta[idx]), np.inf)
        keep = self._mark_hits(values.min(axis=1) < 1.0, s[idx], o[idx], stack, state)
        idx = idx[keep]
        if len(idx):
            hit, clear = _descend(best[keep], vertices[keep], W_inv[keep], stack.W[s[idx]],
                                  delta[idx])
            self._mark_hits(hit, s[idx], o[idx], stack, state)
            if prove_clear:
                cleared[idx[clear & ~hit]] = True
                self.fw_clears += int(np.sum(clear & ~hit))
        return cleared

    def _mark_hits(self, hit, s, o, stack: _Stacked, state: _Worsts) -> np.ndarray:
        """Record the pairs ``hit``; the indices of the other pairs whose placement
        is still clear."""
        for p in np.flatnonzero(hit):
            q = int(stack.owner[s[p]])
            if state.clear[q]:
                self.witness_hits += 1
                state.update(q, 0.0, obstacle=int(o[p]), section=int(stack.local[s[p]]))
        return np.flatnonzero(~hit & state.clear[stack.owner[s]])

    def _exact(self, stack, shadows, translation, obstacles, arrays, pairs, state, margin_cap,
               keys, ids) -> None:
        """Stages 4 and 5, pair by pair, lowest face bound first per placement."""
        want_margin = margin_cap is not None
        threshold = None if want_margin else 1.0
        for s, o, lower in zip(*pairs):
            q = int(stack.owner[s])
            if not state.clear[q] or lower >= min(state.margin[q], state.cap if want_margin
                                                  else 1.0):
                continue
            m, sh = int(stack.local[s]), shadows[q]
            pair = None if keys is None or ids is None else (keys[q], m, int(ids[o]))
            if not want_margin and pair is not None and self._warm(pair, sh, m, translation[q],
                                                                  obstacles[o]):
                continue
            result = touch_value(sh.W[m], stack.origin[s], sh.delta[m], obstacles[o],
                                 self.solver, threshold=threshold, W_inv=sh.W_inv[m],
                                 whitened=(sh.G[m], sh.dw[m]))
            self.stats.qps += int(result.qp)
            if pair is not None and result.lower >= 1.0 and result.weights is not None:
                self.certificates.put(pair, result.weights)
            state.update(q, result.lower, obstacle=int(o), section=m)

    def _warm(self, pair, sh, m: int, t, polytope) -> bool:
        """Stage 4: whether the multipliers stored for ``pair`` still prove it clear."""
        weights = self.certificates.get(pair)
        if weights is None or len(weights) != len(polytope.b):
            return False
        # The obstacle in the funnel's frame, relative to the section's origin.
        beta = polytope.b - polytope.A @ (t + sh.origin[m])
        value = aggregated_value(weights, polytope.A, beta, sh.W[m], sh.delta[m])
        if value >= 1.0:
            self.warm_hits += 1
            return True
        return False


def _point_values(points, W_inv, delta) -> np.ndarray:
    """``min_s (p - s delta)' W^-1 (p - s delta)`` over ``s in [0, 1]`` of points
    ``(P, V, d)`` relative to their section's origin (``W_inv (P, d, d)``,
    ``delta (P, d)``): the exact value at each point
    (:func:`~funnelkit.core.swept_qp.point_values`, vectorised)."""
    Wd = np.einsum("pde,pe->pd", W_inv, delta)
    dWd = np.einsum("pd,pd->p", delta, Wd)
    safe = np.where(dWd > 0.0, dWd, 1.0)
    s = np.where(dWd[:, None] > 0.0, np.einsum("pvd,pd->pv", points, Wd) / safe[:, None], 0.0)
    s = np.clip(s, 0.0, 1.0)
    r = points - s[..., None] * delta[:, None]
    return np.einsum("pvd,pde,pve->pv", r, W_inv, r)


def _face_points(faces: _Faces, delta) -> np.ndarray:
    """Each face's nearest point to the swept ellipsoid (the minimiser of
    :func:`~funnelkit.core.swept_qp.halfspace_value`), relative to the section's
    origin: the segment's end nearest the face, pulled along ``W a`` onto it."""
    end = np.where(faces.along < 0.0, 1.0, 0.0)
    gap = np.maximum(end * faces.along - faces.beta, 0.0)
    spread = faces.spread
    pull = np.where(spread > 0.0, gap / np.where(spread > 0.0, spread, 1.0), 0.0)
    return end[..., None] * delta[:, None] - pull[..., None] * faces.Wa


def _descend(p, vertices, W_inv, W, delta, steps: int = FRANK_WOLFE_STEPS):
    """Frank-Wolfe steps from ``p (P, d)`` over the hull of ``vertices (P, V, d)``
    (the obstacle), minimising ``f(p) = min_s (p - s delta)' W^-1 (p - s delta)``;
    per pair ``(hit, clear)``.

    *Hit*: every iterate is a convex combination of the vertices, so it lies in
    the obstacle, and ``r' W^-1 r`` at any ``s`` is at least its value: ``< 1``
    proves a collision.  *Clear*: with ``g = W^-1 r`` at an iterate, the obstacle
    lies in the half-space ``{x : g . x >= min_v g . v}`` (a linear function's
    least value over a hull is at a vertex), and the least value over that
    half-space has the closed form of :func:`halfspace_value`: ``>= 1`` proves
    the pair clear.  Both bounds hold at every step; the steps only tighten them."""
    P = len(p)
    hit, clear = np.zeros(P, dtype=bool), np.zeros(P, dtype=bool)
    Wd = np.einsum("pde,pe->pd", W_inv, delta)
    dWd = np.einsum("pd,pd->p", delta, Wd)
    inv = np.where(dWd > 0.0, 1.0 / np.where(dWd > 0.0, dWd, 1.0), 0.0)
    rows = np.arange(P)
    for _ in range(steps):
        s = np.clip(np.einsum("pd,pd->p", p, Wd) * inv, 0.0, 1.0)
        r = p - s[:, None] * delta
        g = np.einsum("pde,pe->pd", W_inv, r)
        hit |= np.einsum("pd,pd->p", r, g) < 1.0
        support = np.einsum("pvd,pd->pv", vertices, g)
        pick = np.argmin(support, axis=1)
        floor = support[rows, pick]
        clear |= halfspace_value(-g, -floor, W, delta) >= 1.0
        if np.all(hit | clear):
            break
        step = vertices[rows, pick] - p
        curve = np.einsum("pd,pd->p", step, np.einsum("pde,pe->pd", W_inv, step))
        slope = np.einsum("pd,pd->p", step, g)
        gamma = np.clip(-slope / np.where(curve > 0.0, curve, np.inf), 0.0, 1.0)
        p = p + gamma[:, None] * step
    return hit, clear


def _segment_meets(along, beta) -> np.ndarray:
    """Per pair, whether the centre segment ``s delta``, ``s in [0, 1]``, meets
    ``{A p <= beta}`` (``along = A delta``; Cyrus-Beck clipping, vectorised as
    :func:`funnelkit.core.ellipsoid._segment_meets`)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = beta / along
    hi = np.min(np.where(along > 0.0, ratio, 1.0), axis=1, initial=1.0)
    lo = np.max(np.where(along < 0.0, ratio, 0.0), axis=1, initial=0.0)
    empty = np.any((along == 0.0) & (beta < 0.0), axis=1)
    return (lo <= hi) & ~empty


class _Worsts:
    """Per placement, the running least value and the pair that set it."""

    def __init__(self, count: int, cap: float):
        self.count = count
        self.cap = cap
        self.margin = np.full(count, cap)
        self.clear = np.ones(count, dtype=bool)
        self.pair = np.full((count, 3), -1)

    def update(self, q: int, value: float, obstacle: int = -1, wall: int = -1,
               section: int = -1) -> None:
        if value < 1.0:
            self.clear[q] = False
            self.pair[q] = (obstacle, wall, section)
        elif value < self.margin[q]:
            self.margin[q] = value
            self.pair[q] = (obstacle, wall, section)

    def update_all(self, values, wall, section) -> None:
        """:meth:`update` of every placement with its wall value (vectorised)."""
        hit = values < 1.0
        lower = ~hit & (values < self.margin)
        self.clear &= ~hit
        self.margin = np.where(lower, values, self.margin)
        set_ = hit | lower
        self.pair[set_] = np.column_stack([np.full(len(values), -1), wall, section])[set_]

    def verdicts(self) -> BatchVerdicts:
        margin = np.where(self.clear, self.margin, 0.0)
        return BatchVerdicts(self.clear.copy(), margin, self.pair[:, 0].copy(),
                             self.pair[:, 1].copy(), self.pair[:, 2].copy())
