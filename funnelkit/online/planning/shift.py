"""Shifted funnels (sec. 6.2; the IJRR code's ``shiftFunnel``): move a colliding
first funnel along its position coordinates until it clears, keeping the state
in its inlet.

A first funnel is placed for the state ``x`` (:meth:`FunnelGeometry.place`).
Translating that placement by ``t`` (world, m) is another placement of the same
funnel; write ``u = R t`` for the same shift in the funnel's own frame (``R``
the placement's rotation into the own frame).  The search is one small convex
program, solved with OSQP:

    minimise value(v) (how deep the state sits in the shifted inlet)
    s.t.  a_j . v >= beta_j - min_sec_j(m_j . p) + SEPARATION_MARGIN   (every pair j)
          v in the polytope inscribed in {value(v) <= 1}               (the inlet)

over ``v = (u, turn)``: the own-frame translation ``u`` and, where the
placement turns (the plane's ``shift-xy-heading``), an added turn about the
funnel's start (3 variables; 2 without a turn).  ``a_j = m_j`` for ``u``; the
turn's entry is the linearised motion of the section point where ``m_j`` is
least (:func:`shift_rows`).

*Pairs.*  For every swept section (:mod:`sections`) and every known tree, wall
and the start edge, a direction ``m`` (unit) such that the obstacle lies in
``{m . p <= beta}`` and the shifted section in ``{m . p >= beta}`` separates
them; ``min_sec(m . p) = min(m . o, m . (o + delta)) - sqrt(m' W m)`` is the
section's exact support (the shadow ``W`` swept along the centre segment).  A
wall gives its own normal; a tree (its edges pushed out by the section's
``grow``, as the checker sees it) gets the direction of largest slack among
its edge normals and ``DIRECTIONS`` sampled ones, re-chosen at the last
solution in each of ``ROUNDS`` rounds (sequential linearisation).  Each row is
a sufficient condition, not an approximation, but the directions are a guess.

*Inlet.*  The state is in the shifted inlet when ``value(v) = (dev0 - B v)'
A (dev0 - B v) <= 1`` (``A = S(0)/rho(0)``, ``dev0`` the state's own-frame
deviation at the unshifted placement, ``B`` the position rows and the
heading's; exact for ``u``, linearised in the turn): an ellipsoid in ``v``.
The program uses a polytope inscribed in it (shrunk by ``INLET_SHRINK``) and
works in the ellipsoid's own coordinates, where it is a ball.

*Re-check.*  Whatever the program returns is only a candidate.  It is accepted
only if the exact collision checker the planner uses (sound between samples)
finds the shifted funnel clear of every tree, wall and the start edge, and the
flight's own inlet test (:class:`PlacedTrack`, ``V/rho <= 1`` at time 0)
admits the state.  So a shifted funnel carries exactly the guarantee of any
other placement: a state inside the inlet stays in the funnel.

Successors are placed at the shifted funnel's nominal end, i.e. translated
with it (:func:`shift_first_level`); composability is a relation between
funnels' own frames, which a common rigid motion leaves alone.  2-D
workspaces only (the planner refuses ``shift`` in 3-D).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from funnelkit.core.arrays import wrap_angle
from funnelkit.online.planning.collision import PlacedFunnel, TreeSet
from funnelkit.online.planning.osqp_adapter import DenseQpSolver
from funnelkit.online.planning.placement import Placement
from funnelkit.online.world.geometry import rotation
from funnelkit.online.world.walls import walls_to_own

#: Sampled separating directions per tree (besides its edge normals).
DIRECTIONS = 32
#: First funnels searched per replan at most, those of most progress first
#: (declining to search one is always safe: it stays unplaced).
MAX_TRIES = 4
#: Rounds of re-chosen directions (each one convex program and one exact re-check).
ROUNDS = 2
#: Sides of the polygon inscribed in the inlet ellipse.
INLET_SIDES = 16
#: The polygon is inscribed in the ellipse shrunk by this factor (rounding room
#: for the exact inlet test, which has no slack).
INLET_SHRINK = 1e-3
#: Extra separation (m) asked of every pair, room for the solver's tolerance;
#: soundness rests on the exact re-check, not on this.
SEPARATION_MARGIN = 1e-3
#: Rows of one program; beyond it, the most demanding rows are kept (the
#: exact re-check has the last word either way).
MAX_ROWS = 128
_SOLVER = DenseQpSolver(MAX_ROWS)


@dataclass(frozen=True)
class ShiftResult:
    """``found``: the shifted ``placement`` passed the exact checker and the exact
    inlet test (``inlet``: its ``V/rho`` at the state).  ``shift``: the world
    translation (m), ``turn``: the added turn (rad); ``rounds``: convex programs
    solved; ``status``: why not."""

    found: bool
    placement: Placement | None = None
    shift: tuple[float, ...] = (0.0, 0.0)
    inlet: float = np.inf
    margin: float = 0.0
    rounds: int = 0
    status: str = ""
    turn: float = 0.0


def shifted(placement: Placement, shift, turn: float = 0.0) -> Placement:
    """``placement`` turned by ``turn`` (rad) about its world start and translated
    by ``shift`` (world, m)."""
    position = tuple(float(p + s) for p, s in zip(placement.position, shift))
    return Placement(placement.turn + float(turn), placement.start, position, placement.heading)


def inlet_value(funnel, placement: Placement, x: np.ndarray) -> float:
    """``V/rho`` at time 0 of ``funnel`` placed by ``placement``, at world state ``x``."""
    dev = placement.to_own(np.asarray(x, dtype=float)) - funnel.x0[0]
    angular = np.asarray(funnel.angular, dtype=bool)
    dev[angular] = wrap_angle(dev[angular])
    return float(dev @ funnel.S[0] @ dev / funnel.rho[0])


@functools.lru_cache(maxsize=None)
def _unit_polytope(k: int):
    """``(N, b)``: a polytope ``N z <= b`` inscribed in the unit ball of ``R^k``."""
    if k == 2:
        angles = 2.0 * np.pi * (np.arange(INLET_SIDES) + 0.5) / INLET_SIDES
        return (np.stack([np.cos(angles), np.sin(angles)], axis=1),
                np.full(INLET_SIDES, np.cos(np.pi / INLET_SIDES)))
    from scipy.spatial import ConvexHull  # the hull of points on the sphere lies inside it

    i = np.arange(INLET_SIDES * 3 // 2) + 0.5
    polar, azimuth = np.arccos(1.0 - 2.0 * i / len(i)), np.pi * (1.0 + 5.0**0.5) * i
    pts = np.stack([np.cos(azimuth) * np.sin(polar), np.sin(azimuth) * np.sin(polar),
                    np.cos(polar)], axis=1)
    eq = ConvexHull(pts).equations
    return eq[:, :3], -eq[:, 3]


@dataclass(frozen=True)
class InletBall:
    """Shifts ``v = centre + L z`` with ``|z| <= radius`` keep the state in the inlet
    (``value(v) = least + |z|^2``)."""

    centre: np.ndarray
    L: np.ndarray
    radius: float


def inlet_ball(funnel, placement: Placement, x: np.ndarray, rotate: bool):
    """``(ball, bounds)``: the shifts ``v = (u, turn)`` (own frame; the turn only
    with ``rotate``) that keep the state in the inlet, linearised in the turn
    (:func:`search_shift` re-checks exactly), as an :class:`InletBall`, and the
    largest ``|u|`` and ``|turn|`` in it; ``None`` when even the inlet's
    projection misses ``x``."""
    d = placement.dimension
    dev0 = placement.to_own(np.asarray(x, dtype=float)) - funnel.x0[0]
    angular = np.asarray(funnel.angular, dtype=bool)
    dev0[angular] = wrap_angle(dev0[angular])
    A = funnel.S[0] / funnel.rho[0]
    B = np.zeros((len(dev0), d + bool(rotate)))  # dev(v) = dev0 - B v
    B[np.arange(d), np.arange(d)] = 1.0
    if rotate:
        B[placement.heading, d] = 1.0
    Q = B.T @ A @ B
    centre = np.linalg.solve(Q, B.T @ A @ dev0)  # value(v) = least + (v - c)' Q (v - c)
    rest = dev0 - B @ centre
    room = (1.0 - float(rest @ A @ rest)) * (1.0 - INLET_SHRINK) ** 2
    if room <= 0.0:
        return None
    M = np.linalg.cholesky(Q).T  # Q = M' M; z = M (v - c) lies in the ball |z| <= sqrt(room)
    semi = np.sqrt(room * np.diag(np.linalg.inv(Q)))
    u_max = float(np.linalg.norm(centre[:d]) + np.linalg.norm(semi[:d]))
    turn_max = float(abs(centre[d]) + semi[d]) if rotate else 0.0
    return InletBall(centre, np.linalg.inv(M), float(np.sqrt(room))), (u_max, turn_max)


@dataclass(frozen=True)
class Sections:
    """The valid swept sections of one check row, own frame: segment ends ``o``,
    ``b`` ``(M, 2)``, shadows ``W (M, 2, 2)``, ``grow (M,)`` and bounding boxes."""

    o: np.ndarray
    b: np.ndarray
    W: np.ndarray
    grow: np.ndarray
    lo: np.ndarray
    hi: np.ndarray

    @classmethod
    def of(cls, sections, row: int) -> Sections:
        valid = sections.valid[row]
        o = sections.origin[row][valid]
        half = sections.half[row][valid]
        return cls(o, o + sections.delta[row][valid][:, :2], sections.W[row][valid],
                   sections.grow[row][valid], sections.seg_lo[row][valid] - half,
                   sections.seg_hi[row][valid] + half)

    def least(self, m, k=None):
        """Least ``m . p`` over the sections (``k``: one section per leading row of
        ``m (P, ..., 2)``); without ``k``, ``m (..., 2)`` -> ``(M, ...)``."""
        m = np.asarray(m, dtype=float)
        if k is None:
            lo = np.minimum(m @ self.o.T, m @ self.b.T)  # (..., M)
            spread = np.einsum("...i,mij,...j->...m", m, self.W, m)
            return np.moveaxis(lo - np.sqrt(np.maximum(spread, 0.0)), -1, 0)
        lo = np.minimum(np.einsum("pdi,pi->pd", m, self.o[k]),
                        np.einsum("pdi,pi->pd", m, self.b[k]))
        spread = np.einsum("pdi,pij,pdj->pd", m, self.W[k], m)
        return lo - np.sqrt(np.maximum(spread, 0.0))

    def lowest(self, m, k):
        """The point of section ``k (P,)`` where direction ``m (P, 2)`` is least."""
        o, b = self.o[k], self.b[k]
        end = np.where((np.sum(m * o, axis=1) <= np.sum(m * b, axis=1))[:, None], o, b)
        Wm = np.einsum("pij,pj->pi", self.W[k], m)
        return end - Wm / np.sqrt(np.maximum(np.sum(m * Wm, axis=1), 1e-300))[:, None]


def tree_pairs(sec: Sections, own, trees: TreeSet, radius):
    """Per (section, tree) pair that a shift within ``radius`` could make meet:
    its section, the candidate directions ``m (P, D, 2)`` and ``need (P, D)``
    (``beta - min_sec``), so that ``m . u >= need`` keeps the pair apart.
    ``own``: :func:`trees_in_frame`."""
    corners, push, normals, centres = own
    if not len(corners):
        return np.zeros(0, dtype=int), np.zeros((0, 1, 2)), np.zeros((0, 1))
    # Boxes first: a tree's pushed polygon lies in its disc grown by grow * stretch.
    gap = np.linalg.norm(np.maximum(np.maximum(sec.lo[:, None] - centres[None],
                                               centres[None] - sec.hi[:, None]), 0.0), axis=-1)
    reach = trees.radii[None] + sec.grow[:, None] * trees.stretch[None] + radius
    k, t = np.nonzero(gap <= reach + SEPARATION_MARGIN)
    angles = 2.0 * np.pi * np.arange(DIRECTIONS) / DIRECTIONS
    sampled = np.stack([np.cos(angles), np.sin(angles)], axis=1)
    mask = trees.edge_mask[t]
    edge = np.where(mask[..., None], normals[t], normals[t][:, :1])  # pad with a real normal
    dirs = np.concatenate([np.broadcast_to(sampled, (len(t), DIRECTIONS, 2)), edge], axis=1)
    pushed = np.einsum("pdi,pki->pdk", dirs, corners[t] + sec.grow[k, None, None] * push[t])
    beta = np.max(np.where(mask[:, None, :], pushed, -np.inf), axis=-1)
    need = beta - sec.least(dirs, k)  # (P, D)
    # A pair with a direction of need <= -radius stays apart for every shift.
    near = np.min(need, axis=-1) + SEPARATION_MARGIN > -radius
    return k[near], dirs[near], need[near]


def wall_rows(sec: Sections, walls, placement: Placement, radius):
    """``(section, m, need)`` rows for the walls (and the pushed-back start edge)."""
    if not len(walls):
        return np.zeros(0, dtype=int), np.zeros((0, 2)), np.zeros(0)
    nx, ny, b = walls_to_own(walls, np.array([placement.turn]),
                             np.array([placement.start]), np.array([placement.position]))
    m = np.stack([nx[0], ny[0]], axis=1)  # (W, 2)
    need = b[0][None, :] + sec.grow[:, None] - sec.least(m)  # (M, W)
    k, w = np.nonzero(need + SEPARATION_MARGIN > -radius)
    return k, m[w], need[k, w]


def trees_in_frame(trees: TreeSet, placement: Placement):
    """The trees' corners and push directions (``v_k + eps b_k``), edge normals and
    bounding-disc centres in the placement's own frame."""
    R = rotation(placement.turn)
    corners = (trees.pack[..., 3:5] - np.asarray(placement.position)) @ R.T
    corners = corners + np.asarray(placement.start)
    centres = (np.asarray(trees.centers) - np.asarray(placement.position)) @ R.T
    return (corners, trees.pack[..., 5:7] @ R.T, trees.pack[..., 0:2] @ R.T,
            centres + np.asarray(placement.start))


def solve_shift(rows, need, ball: InletBall):
    """The shift ``v`` deepest in the inlet (least ``|z|``, ``v = centre + L z``)
    with ``rows @ v >= need + margin`` and ``z`` in the polytope inscribed in the
    inlet ball, or None.  Solved in ``z``, whose scale is the inlet's: rows in
    metres and radians alike are normalised there."""
    N, b = _unit_polytope(len(ball.centre))
    room = MAX_ROWS - len(b)
    if len(need) > room:
        keep = np.argsort(-need, kind="stable")[:room]
        rows, need = rows[keep], need[keep]
    Az = rows @ ball.L
    rhs = need + SEPARATION_MARGIN - rows @ ball.centre
    scale = np.maximum(np.linalg.norm(Az, axis=1), 1e-12)
    k = len(ball.centre)
    A = np.vstack([Az / scale[:, None], N])
    lower = np.concatenate([rhs / scale, np.full(len(b), -np.inf)])
    upper = np.concatenate([np.full(len(need), np.inf), ball.radius * b])
    z, ok = _SOLVER.solve(2.0 * np.eye(k), np.zeros(k), A, lower, upper)
    return ball.centre + ball.L @ z if ok else None


def shift_rows(lowest, start, k, m, need, rotate: bool):
    """Rows ``a . v >= need`` of the shift ``v = (u, turn)``: ``m . u`` plus, with a
    turn, ``m`` against the motion of the section's least point ``p*``, turned
    about the start, linearised: ``p* -> p* - turn J (p* - start)``."""
    if not rotate:
        return m, need
    q = lowest(m, k) - start
    return np.column_stack([m, m[:, 0] * q[:, 1] - m[:, 1] * q[:, 0]]), need


def search_shift(geometry, checker, funnel: int, placement: Placement, x: np.ndarray,
                 trees: TreeSet, margin_cap: float | None = None) -> ShiftResult:
    """A translation (and turn, where the placement turns) of ``funnel`` placed at
    ``placement`` for state ``x`` that the exact checker finds clear of ``trees``
    and walls, with ``x`` in the shifted inlet (module docstring); or not found."""
    f = geometry.library.funnels[funnel]
    rotate = bool(geometry.rotate)
    inlet = inlet_ball(f, placement, x, rotate)
    if inlet is None:
        return ShiftResult(False, status="state outside the inlet's projection")
    ball, (u_max, turn_max) = inlet
    sec = geometry.sections
    radius = u_max + turn_max * float(np.max(np.where(sec.valid[funnel], sec.reach[funnel], 0)))
    edge = np.array(trees.start_edge, dtype=float).reshape(-1, 3)
    edge[:, 2] -= checker.start_overhang
    walls = np.vstack([np.asarray(trees.walls, dtype=float).reshape(-1, 3), edge])
    own = Sections.of(sec, funnel)
    tk, dirs, need = tree_pairs(own, trees_in_frame(trees, placement), trees, radius)
    wk, wall_m, wall_need = wall_rows(own, walls, placement, radius)
    start = np.asarray(placement.start)
    walls_a, walls_b = shift_rows(own.lowest, start, wk, wall_m, wall_need, rotate)
    if len(need) and float(np.max(np.min(need, axis=1))) > radius:
        # Some pair needs a longer move than the inlet allows in every sampled
        # direction: not worth a program (declining a shift is always safe).
        return ShiftResult(False, status="a pair needs more than the inlet allows")
    v = np.zeros(len(ball.centre))
    for r in range(ROUNDS):
        pick = np.argmin(need - dirs @ v[:2], axis=1)  # the largest slack at v
        at = np.arange(len(pick))
        trees_a, trees_b = shift_rows(own.lowest, start, tk, dirs[at, pick], need[at, pick],
                                      rotate)
        v = solve_shift(np.vstack([trees_a, walls_a]), np.concatenate([trees_b, walls_b]), ball)
        if v is None:
            return ShiftResult(False, rounds=r + 1, status="no shift satisfies the rows")
        t = rotation(-placement.turn) @ v[:2]  # own frame -> world
        moved = shifted(placement, t, v[2] if rotate else 0.0)
        value = inlet_value(f, moved, x)
        track = geometry.track(funnel, moved).evaluate(x, 0.0)[0]
        result = checker.check([PlacedFunnel(funnel, moved)], trees, margin_cap)[0]
        if result.clear and max(value, track) <= 1.0:
            return ShiftResult(True, moved, tuple(float(c) for c in t), value, result.margin,
                               r + 1, turn=float(v[2]) if rotate else 0.0)
    return ShiftResult(False, rounds=ROUNDS, status="the exact re-check refused every shift")


def prepare() -> None:
    """The one-time set-up (the inscribed polytopes, the OSQP set-ups) before a
    flight, not in its first shifted replan."""
    for k in (2, 3):
        N, b = _unit_polytope(k)
        _SOLVER.solve(2.0 * np.eye(k), np.zeros(k), N, np.full(len(b), -np.inf), b)


def shift_reach(geometry, reach: float) -> float:
    """A bound (m) on how far a shift moves any point within ``reach`` (m) of a
    first funnel's start (its descendants move with it): twice the inlet's
    position half-width, plus twice its heading half-width times ``reach`` (the
    state's deviation in the inlet bounds each part of the shift)."""
    pos, h = list(geometry.model.position), geometry.heading
    out = 0.0
    for f in geometry.library.funnels:
        W = f.rho[0] * np.linalg.inv(f.S[0])
        r = 2.0 * float(np.sqrt(np.linalg.eigvalsh(W[np.ix_(pos, pos)])[-1]))
        if geometry.rotate:
            r += 2.0 * float(np.sqrt(W[h, h])) * reach
        out = max(out, r)
    return out


def move_nodes(nodes, sel, pivot, shift, turn) -> None:
    """Move the placements of ``nodes[sel]`` rigidly: turn by ``turn[sel]`` about
    ``pivot[sel]`` (world), then translate by ``shift[sel]``."""
    c, s = np.cos(turn[sel]), np.sin(turn[sel])

    def motion(p):  # R(-turn) (p - pivot) + pivot + shift: the placement's own sense
        rel = p - pivot[sel]
        return np.column_stack([c * rel[:, 0] + s * rel[:, 1], -s * rel[:, 0] + c * rel[:, 1]]) \
            + pivot[sel] + shift[sel]

    for key in ("position", "end", "turn"):
        nodes[key] = np.array(nodes[key], dtype=float, copy=True)
    nodes["position"][sel] = motion(nodes["position"][sel])
    nodes["end"][sel, :2] = motion(nodes["end"][sel, :2])
    if nodes["end"].shape[1] > 2:
        nodes["end"][sel, -1] += turn[sel]
    nodes["turn"][sel] = wrap_angle(nodes["turn"][sel] + turn[sel])


def shift_first_level(planner, levels, x: np.ndarray, trees: TreeSet, margin_cap) -> int:
    """The planner's hook: the first funnels that collide (the ``MAX_TRIES`` of
    most nominal progress) are searched for a shift (:func:`search_shift`); a
    found one replaces its placement, and its descendants in the sequence tree
    move with it (placed, as before, at their parent's nominal end).  Returns
    the number of first funnels shifted."""
    lv = levels[0]
    n = len(lv["funnel"])
    shift, turn, pivot = np.zeros((n, 2)), np.zeros(n), np.array(lv["position"], dtype=float)
    found = np.zeros(n, dtype=bool)
    hit = np.flatnonzero(lv["state"] == -1)
    progress = lv["end"][hit, planner.geometry.axis]
    for k in hit[np.argsort(-progress, kind="stable")][:MAX_TRIES]:
        placement = Placement(float(lv["turn"][k]), tuple(lv["start"][k]),
                              tuple(lv["position"][k]), planner.geometry.heading)
        result = search_shift(planner.geometry, planner.checker, int(lv["funnel"][k]),
                              placement, x, trees, margin_cap)
        if result.found:
            found[k], shift[k], turn[k] = True, result.shift, result.turn
            lv["state"][k], lv["margin"][k] = 1, result.margin
    if not found.any():
        return 0
    owner = np.arange(n)
    for nodes in levels:
        if nodes is not lv:
            owner = owner[nodes["parent"]]
        sel = np.flatnonzero(found[owner])
        move_nodes(nodes, sel, pivot[owner], shift[owner], turn[owner])
    return int(found.sum())
