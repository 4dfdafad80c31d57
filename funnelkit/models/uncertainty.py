"""Uncertainty sets as objects: what the certificate, Monte Carlo and the
simulated wind all need to know about ``theta``, in one place.

``theta = (p_1, ..., p_k, d_a, d_b[, d_c])``: ``k`` scalar parameters, each in
an interval (the plane's speed), followed by a disturbance vector ``d`` in
the position space (the plane's wind velocity, the quadrotors' disturbance
acceleration): a 2-vector in a disc or, for the paper's cross-wind, in an
interval of the first axis, or a 3-vector in a ball (``disturbance_dim``).
The dynamics are affine in ``theta``:
``xdot = F(x, u) + G(x) theta`` (:meth:`funnelkit.models.base.Model.uncertainty_gain`).

A set answers:

- ``parts(extra)``: the polytope the certificate uses, as a Minkowski sum of
  vertex arrays; ``extra`` enlarges the disturbance by a bound (the Taylor
  remainder), whose direction is unknown, so it is added as a disc or ball
  (or a box for the interval set);
- ``vertices(extra)``: the same polytope's vertices;
- ``contains(theta)``: membership of the *true* set (disc or ball, not polytope);
- ``maximise(gain)``: the member maximising ``gain . theta`` (Monte Carlo's
  worst case and the adversarial wind);
- ``extremes(rng, count)``: random extreme members;
- ``from_signals(s, push)``: a member from signals in ``[-1, 1]`` (the
  simulated wind), optionally pushed along a unit direction of ``d``'s space.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

#: The 2-D disturbance sets (the plane's ``wind_set`` choices).
DISTURBANCE_SETS = ("disc", "x-interval")
#: The 3-D set: ``|d| <= radius`` in three dimensions.
BALL = "ball"
#: Circumscribing polyhedra of the ball by vertex count: ``(vertices, inradius)``
#: with every face at distance ``inradius`` from the centre.  The ball of
#: radius ``R`` lies in ``R / inradius * vertices``, whose vertices are
#: ``circumradius / inradius`` times ``R`` from the centre (sqrt(3) = 1.73 for the
#: octahedron and the cube, 1.258 for the icosahedron and the dodecahedron).
_GOLDEN = (1.0 + math.sqrt(5.0)) / 2.0


def _cyclic(points) -> list:
    """Each point and its two cyclic coordinate permutations."""
    out = []
    for a, b, c in points:
        out += [(a, b, c), (c, a, b), (b, c, a)]
    return out


def _signs(point) -> list:
    """Every sign choice of the non-zero coordinates of ``point``."""
    choices = [(v, -v) if v else (0.0,) for v in point]
    return [(a, b, c) for a in choices[0] for b in choices[1] for c in choices[2]]


def _polyhedron(vertices: int) -> tuple[np.ndarray, float]:
    phi = _GOLDEN
    if vertices == 6:  # octahedron: faces x +- y +- z = 1
        points = _cyclic([(1.0, 0.0, 0.0)]) + _cyclic([(-1.0, 0.0, 0.0)])
        return np.array(points), 1.0 / math.sqrt(3.0)
    if vertices == 8:  # cube
        return np.array(_signs((1.0, 1.0, 1.0))), 1.0
    if vertices == 12:  # icosahedron, edge 2
        points = [q for p in _cyclic([(0.0, 1.0, phi)]) for q in _signs(p)]
        return np.array(points), phi**2 / math.sqrt(3.0)
    if vertices == 20:  # dodecahedron, edge 2 / phi
        points = _signs((1.0, 1.0, 1.0)) + [
            q for p in _cyclic([(0.0, 1.0 / phi, phi)]) for q in _signs(p)
        ]
        return np.array(points), phi / math.sqrt(3.0 - phi)
    raise ValueError(f"polygon_vertices: a ball's polyhedron has 6, 8, 12 or 20 vertices, "
                     f"found {vertices}")


BALL_POLYHEDRA = (6, 8, 12, 20)


@dataclass(frozen=True)
class UncertaintySet:
    """Intervals ``[lo_i, hi_i]`` with nominal values, times a disturbance set.

    ``disturbance`` is ``"disc"`` (``|d| <= radius``, 2-D), ``"x-interval"``
    (``d = (w, 0)``, ``w in [d_min, d_max]``) or ``"ball"`` (``|d| <= radius``,
    3-D).  ``polygon_vertices``: the regular polygon that circumscribes the disc
    in the certificate, or for the ball the polyhedron (6: octahedron, 8: cube,
    12: icosahedron, 20: dodecahedron) with the ball inscribed.
    """

    names: tuple[str, ...]
    lower: tuple[float, ...]
    nominal_values: tuple[float, ...]
    upper: tuple[float, ...]
    disturbance: str = "disc"
    radius: float = 0.0  # disc
    d_min: float = 0.0  # x-interval
    d_max: float = 0.0
    polygon_vertices: int = 8

    def __post_init__(self):
        if self.disturbance not in DISTURBANCE_SETS + (BALL,):
            raise ValueError(f"unknown disturbance set {self.disturbance!r}")
        if self.disturbance == BALL:
            _polyhedron(self.polygon_vertices)  # refuses an unknown vertex count

    @property
    def disturbance_dim(self) -> int:
        """The number of components of ``d``: 3 for the ball, else 2."""
        return 3 if self.disturbance == BALL else 2

    @property
    def n_scalars(self) -> int:
        return len(self.names)

    @property
    def dim(self) -> int:
        return self.n_scalars + self.disturbance_dim

    @property
    def disturbance_slice(self) -> slice:
        """Where ``d`` sits in ``theta``."""
        return slice(self.n_scalars, self.n_scalars + self.disturbance_dim)

    @property
    def disturbance_radius(self) -> float:
        """The largest ``|d|``."""
        if self.disturbance in ("disc", BALL):
            return float(self.radius)
        return max(abs(self.d_min), abs(self.d_max))

    @property
    def nominal(self) -> np.ndarray:
        return np.array([*self.nominal_values, *([0.0] * self.disturbance_dim)])

    # -- the certificate's polytope ---------------------------------------------

    def disturbance_polygon(self, extra: float = 0.0) -> np.ndarray:
        """Vertices (k, 2) of a polygon containing every disturbance plus a disc ``extra``
        (for the ball: vertices (k, 3) of a polyhedron containing the ball of
        radius ``radius + extra``)."""
        if self.disturbance == BALL:
            vertices, inradius = _polyhedron(self.polygon_vertices)
            return (self.radius + extra) / inradius * vertices
        if self.disturbance == "x-interval":
            lo, hi = self.d_min - extra, self.d_max + extra
            if extra == 0.0:
                return np.array([[lo, 0.0], [hi, 0.0]])
            return np.array([[lo, -extra], [hi, -extra], [hi, extra], [lo, extra]])
        # The disturbance disc and the extra disc add to one disc; a regular
        # polygon circumscribing it (vertex 0 on the first axis) contains it.
        n = self.polygon_vertices
        radius = (self.radius + extra) / math.cos(math.pi / n)
        angles = 2.0 * math.pi * np.arange(n) / n
        return radius * np.stack([np.cos(angles), np.sin(angles)], axis=1)

    def scalar_corners(self) -> np.ndarray:
        """Corners (2^k, k) of the box of scalar parameters (one empty row for k = 0)."""
        if not self.n_scalars:
            return np.zeros((1, 0))
        grids = np.meshgrid(*[(lo, hi) for lo, hi in zip(self.lower, self.upper)], indexing="ij")
        return np.stack([g.ravel() for g in grids], axis=1)

    def parts(self, extra: float = 0.0) -> list[np.ndarray]:
        """The polytope as a Minkowski sum: the scalar box (with ``d = 0``) plus
        the disturbance polygon (with the scalars at 0).  Without scalars the first
        part is the single point ``theta = 0``: the certificate then proves the
        drift once, with a full multiplier, and each polygon vertex's (linear)
        disturbance term with a small one (:func:`funnelkit.offline.interval.split_conditions`)."""
        polygon = self.disturbance_polygon(extra)
        k = self.n_scalars
        second = np.column_stack([np.zeros((len(polygon), k)), polygon])
        corners = self.scalar_corners()
        first = np.column_stack([corners, np.zeros((len(corners), self.disturbance_dim))])
        return [first, second]

    def vertices(self, extra: float = 0.0) -> np.ndarray:
        """Vertices (v, dim) of the whole polytope (every scalar corner with every
        polygon vertex)."""
        polygon = self.disturbance_polygon(extra)
        corners = self.scalar_corners()
        return np.array([[*c, *d] for c in corners for d in polygon])

    # -- the true set --------------------------------------------------------------

    def contains(self, theta, tol: float = 1e-9) -> bool:
        theta = np.asarray(theta, dtype=float)
        k = self.n_scalars
        for value, lo, hi in zip(theta[:k], self.lower, self.upper):
            if not lo - tol <= value <= hi + tol:
                return False
        d = theta[k:k + self.disturbance_dim]
        if self.disturbance == BALL:
            return math.sqrt(float(d @ d)) <= self.radius + tol
        if self.disturbance == "disc":
            return math.hypot(d[0], d[1]) <= self.radius + tol
        return self.d_min - tol <= d[0] <= self.d_max + tol and abs(d[1]) <= tol

    def maximise(self, gain: np.ndarray) -> np.ndarray:
        """The member (..., dim) maximising ``gain . theta`` for ``gain (..., dim)``."""
        gain = np.asarray(gain, dtype=float)
        k = self.n_scalars
        out = np.empty(gain.shape[:-1] + (self.dim,))
        for i in range(k):
            out[..., i] = np.where(gain[..., i] > 0.0, self.upper[i], self.lower[i])
        if self.disturbance == BALL:
            g = gain[..., k:k + 3]
            norm = np.linalg.norm(g, axis=-1, keepdims=True)
            safe = np.where(norm > 0.0, norm, 1.0)
            first = np.zeros(3)
            first[0] = self.radius
            out[..., k:] = np.where(norm > 0.0, self.radius * g / safe, first)
            return out
        gx, gy = gain[..., k], gain[..., k + 1]
        if self.disturbance == "x-interval":
            out[..., k] = np.where(gx > 0.0, self.d_max, self.d_min)
            out[..., k + 1] = 0.0
        else:
            norm = np.hypot(gx, gy)
            safe = np.where(norm > 0.0, norm, 1.0)
            out[..., k] = np.where(norm > 0.0, self.radius * gx / safe, self.radius)
            out[..., k + 1] = np.where(norm > 0.0, self.radius * gy / safe, 0.0)
        return out

    def extremes(self, rng: np.random.Generator, count: int) -> np.ndarray:
        """``count`` random extreme members (count, dim): scalars at an interval end,
        the disturbance at an interval end or on the disc's circle (the ball's sphere)."""
        k = self.n_scalars
        out = np.empty((count, self.dim))
        for i in range(k):
            out[:, i] = rng.choice([self.lower[i], self.upper[i]], size=count)
        if self.disturbance == BALL:
            z = rng.normal(size=(count, 3))
            out[:, k:] = self.radius * z / np.linalg.norm(z, axis=1, keepdims=True)
        elif self.disturbance == "x-interval":
            out[:, k] = rng.choice([self.d_min, self.d_max], size=count)
            out[:, k + 1] = 0.0
        else:
            angle = rng.uniform(0.0, 2.0 * math.pi, size=count)
            out[:, k], out[:, k + 1] = self.radius * np.cos(angle), self.radius * np.sin(angle)
        return out

    def from_signals(self, s, push=None, bias: float = 0.6) -> np.ndarray:
        """A member from ``dim`` signals ``s`` in ``[-1, 1]`` (one per scalar, one per
        component of ``d``).

        Without ``push``: scalars across their intervals, ``d`` over the set.
        With a unit vector ``push`` (of ``d``'s dimension): ``d`` biased along
        ``push``, its component there in ``[(2 bias - 1) R, R]`` (a steady
        cross-wind, the paper's Figure 4); it stays in the set by construction.
        """
        k = self.n_scalars
        out = np.empty(self.dim)
        for i in range(k):
            lo, hi = self.lower[i], self.upper[i]
            out[i] = 0.5 * (lo + hi) + 0.5 * (hi - lo) * s[i]
        if self.disturbance == BALL:
            return self._ball_from_signals(out, s, push, bias)
        s1, s2 = float(s[k]), float(s[k + 1])
        if push is None:
            if self.disturbance == "disc":  # (s1, s2) / sqrt(2) lies in the unit disc
                out[k:] = self.radius * s1 / math.sqrt(2.0), self.radius * s2 / math.sqrt(2.0)
            else:
                middle, half = 0.5 * (self.d_min + self.d_max), 0.5 * (self.d_max - self.d_min)
                out[k:] = middle + half * s1, 0.0
            return out
        push = np.asarray(push, dtype=float)
        level = bias + (1.0 - bias) * s1  # in [2 bias - 1, 1]
        if self.disturbance == "disc":  # along push, plus a bounded part across it
            along = self.radius * level
            across = (self.radius - abs(along)) * s2
            normal = np.array([-push[1], push[0]])
            if normal[np.argmax(np.abs(normal))] < 0.0:  # one fixed side across, whatever push
                normal = -normal
            out[k:] = along * push + across * normal
            return out
        edge = self.d_max if push[0] > 0 else self.d_min
        out[k:] = edge * level * (1.0 if abs(push[0]) > 0.5 else 0.0), 0.0
        return out

    def _ball_from_signals(self, out, s, push, bias) -> np.ndarray:
        k = self.n_scalars
        signals = np.asarray(s[k:k + 3], dtype=float)
        if push is None:  # s / sqrt(3) lies in the unit ball
            out[k:] = self.radius * signals / math.sqrt(3.0)
            return out
        push = np.asarray(push, dtype=float)
        level = bias + (1.0 - bias) * signals[0]
        along = self.radius * level
        across = (self.radius - abs(along)) * signals[1]
        # One fixed direction across push: horizontal where push is not vertical.
        normal = np.cross(push, [0.0, 0.0, 1.0])
        if np.linalg.norm(normal) < 1e-9:
            normal = np.array([0.0, 1.0, 0.0])
        normal /= np.linalg.norm(normal)
        if normal[np.argmax(np.abs(normal))] < 0.0:
            normal = -normal
        out[k:] = along * push + across * normal
        return out
