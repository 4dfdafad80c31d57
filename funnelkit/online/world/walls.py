"""The forest's walls: its side bounds ``x = x_min`` and ``x = x_max``, as
half-plane obstacles, and the exact check of a swept section against one.

A wall is the closed half-plane outside the forest, written like a tree's
edge, ``H = {p : n . p <= b}`` with unit ``n`` pointing into the forest:
``(1, 0) . p <= x_min`` on the left and ``(-1, 0) . p <= -x_max`` on the right.
A tree is the intersection of such half-planes; a wall is a single one, so
QP (7) over a wall has one row and a closed-form optimum.

*Sound between samples.*  Between samples ``t_i`` and ``t_{i+1}``, the funnel
at time ``t`` lies in the union of the two end sections ``E_i``, ``E_{i+1}``,
each swept along the centre's segment ``c(s) = x0_i + s delta``, ``s in [0, 1]``
(:mod:`sections`, (*)).  ``E_k`` projects onto the positions as the ellipse
``{c + e : e' W_k^-1 e <= 1}``, whose support in the direction ``-n`` is
``sqrt(n' W_k n)``.  Hence every position ``p`` the funnel holds at any
instant of the interval satisfies

    n . p  >=  min(n . x0_i, n . x0_{i+1})  -  max_k sqrt(n' W_k n),

(the centre's motion moves ``n . c(s)`` linearly, so its least value is at an
end) and the funnel misses ``H`` at every instant when the right-hand side is
above ``b``.  Per swept section this is exact: the least ``V/rho`` over ``H``
of the section ``k`` is

    ((min_s n . c(s) - b)_+)^2 / (n' W_k n)                          (**)

(:func:`funnelkit.online.planning.qp.halfplane_bound` with one row, which is QP (7)'s
optimum for one half-plane), and the section is clear iff (**) ``>= 1``.  A
merged cover or a look-ahead row is a section like any other (its ``W``
contains its members); the look-ahead row's distance ``eps`` (its ``grow``
plus the pose errors it does not cover, see :mod:`collision`) pushes the wall
out by ``eps``: ``section (+) disc(eps)`` misses ``H`` iff the section misses
``{n . p <= b + eps}``.

The walls are always known: they are not sensed (:mod:`sensing`).
"""

from __future__ import annotations

import numpy as np


def wall_halfplanes(bounds, axis: int = 0) -> np.ndarray:
    """``(2, 3)`` rows ``(n_x, n_y, b)``: the outside of the forest's bounds on
    position axis ``axis`` (0: the sides ``x = x_min, x_max``; 1: the floor and
    ceiling ``y = y_min, y_max``), ``{p : n . p <= b}``, for ``bounds = (x_min,
    x_max, y_min, y_max)``."""
    lo, hi = float(bounds[2 * axis]), float(bounds[2 * axis + 1])
    n = np.zeros(2)
    n[axis] = 1.0
    return np.array([[*n, lo], [*(-n), -hi]])


def bound_halfspaces(bounds, sides) -> np.ndarray:
    """``(W, d + 1)`` rows ``(n, b)``, the outside ``{p : n . p <= b}`` of the listed
    sides of a box ``bounds = (min_0, max_0, min_1, max_1, ...)`` in any dimension
    ``d``; ``sides`` is a sequence of ``(axis, 0)`` (the bound ``p_axis = min``) and
    ``(axis, 1)`` (``p_axis = max``).  ``wall_halfplanes(bounds, a)`` is
    ``bound_halfspaces(bounds, [(a, 0), (a, 1)])``."""
    d = len(bounds) // 2
    rows = np.zeros((len(sides), d + 1))
    for row, (axis, side) in zip(rows, sides):
        sign = 1.0 if side == 0 else -1.0
        row[axis] = sign
        row[d] = sign * float(bounds[2 * axis + side])
    return rows


def start_edge_halfplane(bounds, progress_axis: int) -> np.ndarray:
    """``(1, 3)`` row ``(n_x, n_y, b)``: the outside of the forest behind its start
    edge, the lower bound on the progress axis (the plane's ``y = y_min``),
    ``{p : n . p <= b}`` with ``n`` the direction of progress."""
    n = np.zeros(2)
    n[progress_axis] = 1.0
    return np.array([[*n, float(bounds[2 * progress_axis])]])


def wall_distance(walls: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Signed distance (m) from ``points (..., 2)`` to the nearest wall of ``walls
    (W, 3)``: positive inside the forest, ``<= 0`` on or beyond a wall (``inf``
    with no walls)."""
    points = np.asarray(points, dtype=float)
    if not len(walls):
        return np.full(points.shape[:-1], np.inf)
    d = walls.shape[1] - 1  # rows (n, b): the normal has the position's dimension
    signed = points @ walls[:, :d].T - walls[:, d]
    return np.min(signed, axis=-1)


def swept_wall_values(nx, ny, beta, dx, dy, w00, w01, w11) -> np.ndarray:
    """(**) for swept sections and walls, broadcast: the least ``V/rho`` over
    ``{n . p <= beta}`` (``n = (nx, ny)``, positions relative to the section's
    origin ``x0_i``, the wall already pushed out by the section's ``eps``) of the
    section with shadow ``W = [[w00, w01], [w01, w11]]`` whose centre runs over
    ``s (dx, dy)``, ``s in [0, 1]``."""
    along = nx * dx + ny * dy
    gap = np.maximum(np.minimum(along, 0.0) - beta, 0.0)
    spread = w00 * nx * nx + 2.0 * w01 * nx * ny + w11 * ny * ny
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(spread > 0.0, gap * gap / spread, 0.0)


def walls_to_own(walls: np.ndarray, turn, start, position):
    """World walls ``(W, 3)`` in the own frames of ``Q`` placements (turn ``(Q,)``,
    own ``start (Q, 2)`` -> world ``position (Q, 2)``, :mod:`placement`): normals
    ``n_x, n_y`` and offsets ``b``, each ``(Q, W)``."""
    c, s = np.cos(turn)[:, None], np.sin(turn)[:, None]
    nx, ny, b = walls[None, :, 0], walls[None, :, 1], walls[None, :, 2]
    nxo, nyo = c * nx - s * ny, s * nx + c * ny
    offset = (
        b
        - (nx * position[:, 0, None] + ny * position[:, 1, None])
        + nxo * start[:, 0, None]
        + nyo * start[:, 1, None]
    )
    return nxo, nyo, offset


def box_support_min(nx, ny, box) -> np.ndarray:
    """Least ``n . p`` over boxes ``(..., 4)`` (lo x, lo y, hi x, hi y), broadcast:
    a linear function's least over a box is at a corner."""
    box = np.asarray(box)
    return np.minimum(nx * box[..., 0], nx * box[..., 2]) + np.minimum(
        ny * box[..., 1], ny * box[..., 3]
    )
