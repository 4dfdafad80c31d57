"""A placed funnel's position shadow, swept over every whole interval between
samples and inflated by the body's radius, against convex obstacles and walls:
the collision check of any dimension (2-D and 3-D alike; STYLE 15).

*Containment (any dimension).*  Between samples ``t_i`` and ``t_{i+1}`` the
library's funnel is ``X(t) = {x : (x - x0(t))' S(t) (x - x0(t)) <= rho(t)}``
with ``x0``, ``S`` and ``rho`` linear in ``t`` (:mod:`sections` (*)): with
``a = (t - t_i) / h`` and ``y = x - x0(t)``,

    y' S(t) y - rho(t) = (1 - a) (y' S_i y - rho_i) + a (y' S_{i+1} y - rho_{i+1}),

so a point of ``X(t)`` has one of the two terms ``<= 0``, and

    X(t)  subset  (E_i (+) L_i)  union  (E_{i+1} (+) L_i),    L_i = [0, x0_{i+1} - x0_i] + x0_i,

for every ``t`` in the interval (``E_k = {y' S_k y <= rho_k}``).  Nothing here
depends on the dimension.  Projection onto the position coordinates ``p`` is
linear, so it commutes with the union and the Minkowski sum: the shadow of
``X(t)`` lies in the union of the two *swept shadows* ``D_k (+) L_i^p`` with
``D_k = {e : e' W_k^-1 e <= 1}``, ``W_k = rho_k (S_k^-1)_pp``
(:meth:`funnelkit.core.Ellipsoid.projection`).  The body, a ball of radius
``r`` about the position, occupies ``shadow (+) ball(r)``; ``D_k (+) ball(r)``
lies in the ellipsoid of ``W_k^r = (1 + 1/l) W_k + (1 + l) r^2 I``
(:func:`funnelkit.core.ellipsoid.inflate_shape`, exact for ``r = 0``).  So the
body misses an obstacle at every instant of the interval when both swept
ellipsoids ``{c + s delta + e : e' (W_k^r)^-1 e <= 1, s in [0, 1]}`` miss it,
which is the value of :func:`funnelkit.core.ellipsoid.touch_value` being ``>= 1``.

*Placement* is a :class:`~funnelkit.core.RigidMotion` own frame -> world; the
obstacles are moved into the funnel's own frame (its inverse), never the
funnel's shapes.

*Deciding each pair* is exact or conservative, never a guess: a section whose
bounding box misses the obstacle's is clear (the box contains the swept
ellipsoid); each face's half-space gives a closed-form lower bound; a centre
segment meeting the obstacle is a hit; the vertices give an upper bound
(a hit when it is below 1); else the QP of :mod:`funnelkit.core.swept_qp` with
OSQP, whose dual certifies the lower bound.  A pair is clear only when the
certified lower bound is ``>= 1``.  Walls (half-spaces) take the closed form,
which is exact.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from funnelkit.core.ellipsoid import inflate_shape, touch_value
from funnelkit.core.osqp_adapter import OsqpSweptSolver
from funnelkit.core.polytope import HPolytope
from funnelkit.core.rigid import RigidMotion
from funnelkit.core.swept_qp import halfspace_value, whitening


@dataclass(frozen=True)
class SweptShadows:
    """The swept shadows of one funnel, two per interval (own frame, metres):
    section ``m`` covers interval ``interval[m]`` with centre ``origin + s delta``
    and shape ``W`` (inflated by ``body_radius``); ``lo``/``hi`` bound it."""

    interval: np.ndarray  # (M,)
    origin: np.ndarray  # (M, d)
    delta: np.ndarray  # (M, d)
    W: np.ndarray  # (M, d, d)
    lo: np.ndarray  # (M, d)
    hi: np.ndarray  # (M, d)
    body_radius: float = 0.0
    W_inv: np.ndarray = field(init=False, repr=False, compare=False)
    G: np.ndarray = field(init=False, repr=False, compare=False)  # QP whitening, per section
    dw: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        G, dw = whitening(self.W, self.delta)
        for name, value in (("W_inv", np.linalg.inv(self.W)), ("G", G), ("dw", dw)):
            object.__setattr__(self, name, value)
        for name in ("interval", "origin", "delta", "W", "lo", "hi", "W_inv", "G", "dw"):
            getattr(self, name).setflags(write=False)

    @classmethod
    def from_arrays(cls, x0, S, rho, position, body_radius: float = 0.0) -> SweptShadows:
        """From the stored samples ``x0 (N, n)``, ``S (N, n, n)``, ``rho (N,)``;
        ``position``: the state indices of the workspace's coordinates."""
        S, rho = (np.asarray(a, dtype=float) for a in (S, rho))
        p = list(position)
        shadow = rho[:, None, None] * np.linalg.inv(S)[:, p][:, :, p]  # (N, d, d)
        return cls.from_shadows(x0, shadow, position, body_radius)

    @classmethod
    def from_shadows(cls, x0, shadow, position, body_radius: float = 0.0) -> SweptShadows:
        """From the samples ``x0 (N, n)`` and the sections' position shadows
        ``rho S^-1 (N, d, d)`` (:meth:`DerivedFunnel.shadow`)."""
        x0 = np.asarray(x0, dtype=float)
        p = list(position)
        shadow = inflate_shape(0.5 * (shadow + np.swapaxes(shadow, 1, 2)), body_radius)
        N = len(shadow)
        intervals = np.repeat(np.arange(N - 1), 2)
        ends = intervals + np.tile([0, 1], N - 1)
        origin = x0[intervals][:, p]
        delta = (x0[intervals + 1] - x0[intervals])[:, p]
        W = shadow[ends]
        half = np.sqrt(np.diagonal(W, axis1=1, axis2=2))
        lo = np.minimum(origin, origin + delta) - half
        hi = np.maximum(origin, origin + delta) + half
        return cls(intervals, origin, delta, W, lo, hi, float(body_radius))

    @classmethod
    def from_funnel(cls, funnel, position, body_radius: float = 0.0) -> SweptShadows:
        """A library :class:`~funnelkit.library.types.Funnel`'s (positions are never angular)."""
        return cls.from_shadows(funnel.x0, funnel.derived.shadow(position), position,
                                body_radius)

    def turned(self, R: np.ndarray) -> SweptShadows:
        """These shadows turned by the rotation ``R (d, d)`` about the own origin
        (exact: segments and ellipsoids turn with the frame, and the body ball's
        inflation is a function of ``W`` and ``I``, so it turns with them too)."""
        R = np.asarray(R, dtype=float)
        origin, delta = self.origin @ R.T, self.delta @ R.T
        W = R @ self.W @ R.T
        W = 0.5 * (W + np.swapaxes(W, 1, 2))
        half = np.sqrt(np.diagonal(W, axis1=1, axis2=2))
        lo = np.minimum(origin, origin + delta) - half
        hi = np.maximum(origin, origin + delta) + half
        return SweptShadows(self.interval.copy(), origin, delta, W, lo, hi, self.body_radius)

    @property
    def dimension(self) -> int:
        return self.origin.shape[1]

    def __len__(self) -> int:
        return len(self.interval)


@dataclass(frozen=True)
class SweptVerdict:
    """``clear``: certified to miss every obstacle and wall.  ``margin``: a certified
    lower bound on the least value over sections, obstacles and walls (capped;
    0 when not clear).  The worst pair: ``obstacle`` (its index in the list
    given) or ``wall``, and ``section`` (-1 when none)."""

    clear: bool
    margin: float
    obstacle: int = -1
    wall: int = -1
    section: int = -1


@dataclass
class SweptStats:
    pairs: int = 0
    candidates: int = 0
    qps: int = 0
    seconds: float = 0.0


def walls_array(walls) -> np.ndarray:
    """Walls as ``(W, d + 1)`` rows ``(n, b)`` of ``{p : n . p <= b}``, from an array or
    from half-space :class:`HPolytope` objects."""
    if isinstance(walls, np.ndarray):
        return walls.reshape(len(walls), -1) if len(walls) else np.zeros((0, 0))
    rows = [np.concatenate([w.A[0], w.b]) for w in walls]
    return np.array(rows) if rows else np.zeros((0, 0))


class SweptShadowChecker:
    """Checks placed funnels (their :class:`SweptShadows`) against obstacles and walls."""

    def __init__(self, solver: OsqpSweptSolver | None = None):
        self.solver = solver or OsqpSweptSolver()
        self.stats = SweptStats()

    def check(self, shadows: SweptShadows, motion: RigidMotion, obstacles, walls=(),
              margin_cap: float | None = None, first_interval: int = 0) -> SweptVerdict:
        """The verdict for ``shadows`` placed by ``motion`` (own -> world); the
        intervals before ``first_interval`` are not checked."""
        start = time.perf_counter()
        want_margin = margin_cap is not None
        cap = math.inf if margin_cap is None else float(margin_cap)
        active = shadows.interval >= first_interval
        state = _Worst(cap)
        own = motion.inverse()
        wall_rows = walls_array(walls)
        if len(wall_rows) and np.any(active):
            self._walls(shadows, own, wall_rows, active, state)
        scale = math.sqrt(max(cap, 1.0)) if want_margin else 1.0
        # Boxes scaled about each section's segment by sqrt(cap): a miss means value >= cap.
        seg_lo = np.minimum(shadows.origin, shadows.origin + shadows.delta)
        seg_hi = np.maximum(shadows.origin, shadows.origin + shadows.delta)
        half = np.sqrt(np.diagonal(shadows.W, axis1=1, axis2=2))
        lo, hi = seg_lo - scale * half, seg_hi + scale * half
        active_lo, active_hi = lo[active], hi[active]
        if not len(active_lo):
            return state.verdict()
        whole_center = 0.5 * (active_lo.min(axis=0) + active_hi.max(axis=0))
        whole_radius = float(np.linalg.norm(active_hi.max(axis=0) - whole_center))
        for index, world in enumerate(obstacles):
            if not state.clear:
                break
            gap = np.linalg.norm(own.apply(world.center) - whole_center) - world.radius
            if gap > whole_radius:  # the bounding spheres miss
                continue
            self.stats.pairs += 1
            corners = own.apply(world.vertices)
            box_lo, box_hi = corners.min(axis=0), corners.max(axis=0)
            cand = np.flatnonzero(active & np.all((lo <= box_hi) & (hi >= box_lo), axis=1))
            self.stats.candidates += len(cand)
            if not len(cand):
                continue
            poly = world.transformed(own)
            beta = poly.b[None, :] - shadows.origin[cand] @ poly.A.T  # (C, K)
            faces = halfspace_value(poly.A[None], beta, shadows.W[cand][:, None],
                                    shadows.delta[cand][:, None])
            lower = faces.max(axis=1)
            for c in np.argsort(lower, kind="stable"):
                if not state.clear or lower[c] >= min(state.margin, cap if want_margin else 1.0):
                    continue
                m = cand[c]
                result = touch_value(shadows.W[m], shadows.origin[m], shadows.delta[m], poly,
                                     self.solver, threshold=None if want_margin else 1.0,
                                     W_inv=shadows.W_inv[m],
                                     whitened=(shadows.G[m], shadows.dw[m]))
                self.stats.qps += int(result.qp)
                state.update(result.lower, obstacle=index, section=int(m))
        self.stats.seconds += time.perf_counter() - start
        return state.verdict()

    def _walls(self, shadows, own, wall_rows, active, state):
        d = shadows.dimension
        normals, offsets = own.apply_halfspaces(wall_rows[:, :d], wall_rows[:, d])
        beta = offsets[None, :] - shadows.origin @ normals.T  # (M, W)
        values = halfspace_value(normals[None], beta, shadows.W[:, None], shadows.delta[:, None])
        values = np.where(active[:, None], values, np.inf)
        m, k = np.unravel_index(np.argmin(values), values.shape)
        state.update(float(values[m, k]), wall=int(k), section=int(m))


class _Worst:
    """The running least value and the pair that set it."""

    def __init__(self, cap: float):
        self.margin = cap
        self.clear = True
        self.pair = (-1, -1, -1)

    def update(self, value: float, obstacle: int = -1, wall: int = -1, section: int = -1):
        if value < 1.0:
            self.clear = False
            self.pair = (obstacle, wall, section)
        elif value < self.margin:
            self.margin = value
            self.pair = (obstacle, wall, section)

    def verdict(self) -> SweptVerdict:
        obstacle, wall, section = self.pair
        return SweptVerdict(self.clear, self.margin if self.clear else 0.0, obstacle, wall,
                            section)


def obstacles_of_polygons(polygons) -> list[HPolytope]:
    """2-D trees (vertex arrays) as polytopes."""
    return [HPolytope.from_vertices(v) for v in polygons]
