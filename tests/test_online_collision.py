"""The collision check: QP (7) with OSQP against independent oracles, and the
checker's verdicts (sound between samples, invariant under order and motion)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest_online import PLANE_HEADING, PLANE_POSITION
from hypothesis import given, settings
from hypothesis import strategies as st

from funnelkit.online.planning.collision import CollisionChecker, PlacedFunnel, TreeSet
from funnelkit.online.planning.osqp_adapter import OsqpSectionSolver
from funnelkit.online.planning.placement import place
from funnelkit.online.planning.qp import build_section_qp, certified_bound
from funnelkit.online.planning.sections import outlet_pose_shape
from funnelkit.online.world.forest import Forest
from funnelkit.online.world.geometry import halfplanes

#: Relative agreement of OSQP's certified bound with the closed form.
QP_REL = 2e-3
QP_ABS = 1e-6
#: Time samples per interval of the dense-in-time oracle.
DENSE = 20
#: Forest bounds whose walls are far from every scene below (the tree tests).
OPEN = (-1e4, 1e4, -1e4, 1e4)

seeds = st.integers(0, 2**31 - 1)


@pytest.fixture(scope="module")
def solver():
    return OsqpSectionSolver()


# -- oracles --------------------------------------------------------------------


def ellipse_polygon_min(Winv: np.ndarray, centre: np.ndarray, vertices: np.ndarray) -> float:
    """Closed form: least ``(p - c)' Winv (p - c)`` over a convex polygon (0 inside):
    the polygon is convex, so outside it the least value is on an edge, where it
    is a quadratic in the edge parameter."""
    A, b = halfplanes(vertices)
    if np.all(A @ centre <= b):
        return 0.0
    p = vertices - centre
    e = np.roll(vertices, -1, axis=0) - vertices
    s = np.clip(-np.einsum("ki,ij,kj->k", p, Winv, e) / np.einsum("ki,ij,kj->k", e, Winv, e), 0, 1)
    q = p + s[:, None] * e
    return float(np.min(np.einsum("ki,ij,kj->k", q, Winv, q)))


def swept_min(Winv, delta, vertices, n=801) -> float:
    """Min over the centre's position s on the segment of the closed form: a
    dense grid, then refined (the metric distance from a point moving on a line
    to a convex set is convex in s)."""
    from scipy.optimize import minimize_scalar

    def f(s):
        return ellipse_polygon_min(Winv, s * delta, vertices)

    grid = np.linspace(0.0, 1.0, n)
    k = int(np.argmin([f(s) for s in grid]))
    lo, hi = grid[max(k - 1, 0)], grid[min(k + 1, n - 1)]
    refined = minimize_scalar(f, bounds=(lo, hi), method="bounded", options={"xatol": 1e-12})
    return min(f(grid[k]), float(refined.fun))


def funnel_min_ratio(funnel, placement, vertices, t_from=0.0) -> float:
    """Least ``V/rho`` over the polygon and dense times of the (interpolated) funnel
    (the closed form at every time, vectorised over the times)."""
    own = placement.to_own(vertices)
    times = np.union1d(
        np.linspace(funnel.t[0], funnel.t[-1], (len(funnel.t) - 1) * DENSE + 1), funnel.t
    )
    times = times[times >= t_from]
    i = np.clip(np.searchsorted(funnel.t, times, side="right") - 1, 0, len(funnel.t) - 2)
    a = (times - funnel.t[i]) / (funnel.t[i + 1] - funnel.t[i])
    S = (1 - a)[:, None, None] * funnel.S[i] + a[:, None, None] * funnel.S[i + 1]
    rho = (1 - a) * funnel.rho[i] + a * funnel.rho[i + 1]
    c = (1 - a)[:, None] * funnel.x0[i, :2] + a[:, None] * funnel.x0[i + 1, :2]
    Winv = np.linalg.inv(rho[:, None, None] * np.linalg.inv(S)[:, :2, :2])  # (n, 2, 2)
    A, b = halfplanes(own)
    inside = np.all(c @ A.T <= b, axis=1)
    p = own[None] - c[:, None]  # (n, K, 2)
    e = (np.roll(own, -1, axis=0) - own)[None]
    s = np.clip(
        -np.einsum("nki,nij,nkj->nk", p, Winv, np.broadcast_to(e, p.shape))
        / np.einsum(
            "nki,nij,nkj->nk", np.broadcast_to(e, p.shape), Winv, np.broadcast_to(e, p.shape)
        ),
        0,
        1,
    )
    q = p + s[..., None] * e
    values = np.min(np.einsum("nki,nij,nkj->nk", q, Winv, q), axis=1)
    return float(np.min(np.where(inside, 0.0, values)))


def random_polygon(rng, centre, radius, k=None):
    """A convex CCW polygon inscribed in a circle (jittered regular angles)."""
    k = int(rng.integers(3, 9)) if k is None else k
    angles = (
        rng.uniform(0, 2 * math.pi) + 2 * math.pi * (np.arange(k) + rng.uniform(-0.3, 0.3, k)) / k
    )
    return centre + radius * np.stack([np.cos(angles), np.sin(angles)], axis=1)


def random_spd(rng, n=4):
    M = rng.normal(size=(n, n))
    return M @ M.T + 0.05 * np.eye(n)


# -- QP (7) against the closed form ----------------------------------------------


@given(seeds, st.booleans())
@settings(max_examples=80, deadline=None)
def test_qp7_matches_the_closed_form_after_projecting_out_heading_and_rate(seed, swept):
    rng = np.random.default_rng(seed)
    S, rho = random_spd(rng), rng.uniform(0.1, 3.0)
    F = np.linalg.cholesky(S / rho)
    G = np.linalg.inv(F.T)[:2]
    delta = rng.normal(size=4) * (rng.uniform(0.0, 1.5) if swept else 0.0)
    W = rho * np.linalg.inv(S)[:2, :2]
    vertices = random_polygon(rng, rng.normal(size=2) * 1.5, rng.uniform(0.2, 1.5))
    A, b = halfplanes(vertices)
    mask = np.ones(len(b), dtype=bool)
    s_bounds = (0.0, 1.0) if swept else (0.0, 0.0)
    qp = build_section_qp(G, F.T @ delta, A, b, mask, s_bounds)
    y, objective, status, _ = OsqpSectionSolver().solve(qp)
    bound = certified_bound(qp, y, A, b, mask, W, delta[:2], s_bounds)
    exact = (
        swept_min(np.linalg.inv(W), delta[:2], vertices, 1001)
        if swept
        else ellipse_polygon_min(np.linalg.inv(W), np.zeros(2), vertices)
    )
    # Sound always; tight when OSQP converged.
    assert bound <= exact * (1 + 1e-9) + 1e-9
    if status == "solved":
        assert bound >= exact * (1 - QP_REL) - QP_ABS
        assert abs(objective - exact) <= QP_REL * exact + 1e-4


def test_the_certificate_is_sound_for_any_multipliers():
    rng = np.random.default_rng(0)
    vertices = random_polygon(rng, np.array([2.0, 1.0]), 1.0, 6)
    A, b = halfplanes(vertices)
    W = np.array([[0.5, 0.1], [0.1, 0.3]])
    F = np.linalg.cholesky(np.linalg.inv(W))
    G = np.zeros((2, 4))
    G[:, :2] = np.linalg.inv(F.T)
    qp = build_section_qp(G, np.zeros(4), A, b, np.ones(6, bool), (0.0, 0.0))
    exact = ellipse_polygon_min(np.linalg.inv(W), np.zeros(2), vertices)
    for _ in range(200):
        y = rng.exponential(size=7) * rng.integers(0, 2, size=7)
        assert (
            certified_bound(qp, y, A, b, np.ones(6, bool), W, np.zeros(2), (0.0, 0.0))
            <= exact + 1e-12
        )


# -- the checker ---------------------------------------------------------------------


def scene(rng, lib, trees=3, spread=1.2):
    f = int(rng.integers(len(lib.funnels)))
    funnel = lib.funnels[f]
    pose = (rng.uniform(-20, 20), rng.uniform(-20, 20), rng.uniform(-math.pi, math.pi))
    placement = place(funnel.x0[0], pose, lib.placement, PLANE_HEADING)
    polygons = []
    for _ in range(trees):
        t = rng.uniform(funnel.t[0], funnel.t[-1])
        centre = placement.to_world(funnel.interpolate("x0", t)[:2]) + rng.normal(size=2) * spread
        polygons.append(random_polygon(rng, centre, rng.uniform(0.1, 0.8)))
    return f, funnel, placement, polygons


@given(seeds)
@settings(max_examples=60, deadline=None)
def test_clear_means_clear_at_every_instant_and_hits_at_samples_are_found(lib, sections, seed):
    rng = np.random.default_rng(seed)
    f, funnel, placement, polygons = scene(rng, lib, trees=1)
    result = CollisionChecker(sections).check(
        [PlacedFunnel(f, placement)], TreeSet.of(Forest(0, OPEN, polygons))
    )[0]
    dense = funnel_min_ratio(funnel, placement, polygons[0])
    if result.clear:
        assert dense >= 1.0  # sound between samples, not just at them
    if dense < 1.0 - 1e-6:
        assert not result.clear


@given(seeds)
@settings(max_examples=30, deadline=None)
def test_margins_are_certified_lower_bounds(lib, sections, seed):
    rng = np.random.default_rng(seed)
    f, funnel, placement, polygons = scene(rng, lib, trees=1, spread=2.5)
    result = CollisionChecker(sections).check(
        [PlacedFunnel(f, placement)],
        TreeSet.of(Forest(0, OPEN, polygons)),
        margin_cap=9.0,
    )[0]
    if result.clear:
        dense = funnel_min_ratio(funnel, placement, polygons[0])
        assert 1.0 <= result.margin <= min(dense, 9.0) + 1e-9


@given(seeds)
@settings(max_examples=40, deadline=None)
def test_verdicts_do_not_depend_on_tree_order_or_a_common_rigid_motion(lib, sections, seed):
    rng = np.random.default_rng(seed)
    f, funnel, placement, polygons = scene(rng, lib, trees=4)
    checker = CollisionChecker(sections)

    def verdict(placement, polygons):
        r = checker.check(
            [PlacedFunnel(f, placement)],
            TreeSet.of(Forest(0, OPEN, polygons)),
            margin_cap=9.0,
        )[0]
        return r.clear, r.margin

    base = verdict(placement, polygons)
    order = rng.permutation(len(polygons))
    shuffled = verdict(placement, [polygons[i] for i in order])
    # A rigid motion of the world: rotate by a, then translate by b.
    a, b = rng.uniform(-math.pi, math.pi), rng.uniform(-100, 100, size=2)
    R = np.array([[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]])
    moved_pose_xy = R @ np.array(placement.position) + b
    # Rotating the world counter-clockwise by a turns headings clockwise by -a.
    moved = place(
        funnel.x0[0], (*moved_pose_xy, funnel.x0[0, 2] + placement.turn - a), lib.placement,
        PLANE_HEADING,
    )
    moved_polygons = [v @ R.T + b for v in polygons]
    assert shuffled[0] == base[0] and math.isclose(shuffled[1], base[1], rel_tol=1e-9)
    transformed = verdict(moved, moved_polygons)
    assert transformed[0] == base[0]
    assert math.isclose(transformed[1], base[1], rel_tol=1e-6, abs_tol=1e-9)


def test_the_remaining_part_only_is_checked_from_an_interval_on(lib, sections):
    f = 0
    funnel = lib.funnels[f]
    placement = place(funnel.x0[0], (0.0, 0.0, math.pi / 2), lib.placement, PLANE_HEADING)
    tree = random_polygon(np.random.default_rng(1), np.array([0.0, 1.0]), 0.2, 5)  # near the start
    trees = TreeSet.of(Forest(0, OPEN, [tree]))
    checker = CollisionChecker(sections)
    assert not checker.check([PlacedFunnel(f, placement)], trees)[0].clear
    late = len(funnel.t) - 3
    assert checker.check([PlacedFunnel(f, placement, first_interval=late)], trees)[0].clear


@given(seeds)
@settings(max_examples=25, deadline=None)
def test_look_ahead_rows_cover_every_placement_the_outlet_allows(lib, sections, seed):
    """Check j after i at i's nominal end with the grown row; then place j at
    many actual outlet poses of i: whenever the row says clear, each is clear."""
    rng = np.random.default_rng(seed)
    F = len(lib.funnels)
    i, j = int(rng.integers(F)), int(rng.integers(F))
    fi, fj = lib.funnels[i], lib.funnels[j]
    first = place(fi.x0[0], (0.0, 0.0, math.pi / 2), lib.placement, PLANE_HEADING)
    end = first.to_world(fi.x0[-1])
    nominal = place(fj.x0[0], end[:3], lib.placement, PLANE_HEADING)
    t = rng.uniform(fj.t[0], fj.t[-1])
    centre = nominal.to_world(fj.interpolate("x0", t)[:2]) + rng.normal(size=2) * 3.0
    tree = random_polygon(rng, centre, rng.uniform(0.2, 1.0))
    trees = TreeSet.of(Forest(0, OPEN, [tree]))
    row = int(sections.look_ahead(i, j))
    result = CollisionChecker(sections).check([PlacedFunnel(row, nominal)], trees)[0]
    if not result.clear:
        return
    Sigma = outlet_pose_shape(fi, PLANE_HEADING, PLANE_POSITION)
    L = np.linalg.cholesky(Sigma)
    for _ in range(6):
        u = rng.normal(size=3)
        e = L @ (u / np.linalg.norm(u)) * rng.uniform(0.5, 1.0) ** (1 / 3)  # in the outlet shadow
        actual_own = fi.x0[-1].copy()
        actual_own[:3] += e
        actual = first.to_world(actual_own)
        placed = place(fj.x0[0], actual[:3], lib.placement, PLANE_HEADING)
        assert funnel_min_ratio(fj, placed, tree) >= 1.0


def test_cover_sections_contain_the_funnel_at_every_instant(lib):
    """Every point of the funnel's shadow at any time lies in some (merged) section."""
    from funnelkit.online.planning.sections import merge_sections, raw_sections

    funnel = lib.funnels[1]
    raw = raw_sections(funnel, PLANE_POSITION)
    merged = merge_sections(raw, PLANE_POSITION, tol=0.3)
    assert len(merged["W"]) < len(raw["W"])
    rng = np.random.default_rng(0)

    def metric_distance(m, p):
        """Least sqrt((p - c(s))' W^-1 (p - c(s))) over the section's segment, minus
        its grow distance in the same metric (<= 1: inside)."""
        Winv = np.linalg.inv(merged["W"][m])
        q0, d = p - merged["origin"][m], merged["delta"][m, :2]
        s = np.clip((q0 @ Winv @ d) / (d @ Winv @ d), 0.0, 1.0) if d @ d > 0 else 0.0
        q = q0 - s * d
        return math.sqrt(q @ Winv @ q) - merged["grow"][m] * math.sqrt(np.linalg.eigvalsh(Winv)[-1])

    for t in rng.uniform(funnel.t[0], funnel.t[-1], 60):
        i = int(np.clip(np.searchsorted(funnel.t, t, side="right") - 1, 0, len(funnel.t) - 2))
        rows = [
            m
            for m in range(len(merged["W"]))
            if merged["interval"][m] <= i <= merged["interval_end"][m]
        ]
        W_t = funnel.interpolate("rho", t) * np.linalg.inv(funnel.interpolate("S", t))[:2, :2]
        L = np.linalg.cholesky(W_t)
        for a in np.linspace(0, 2 * math.pi, 24, endpoint=False):
            p = funnel.interpolate("x0", t)[:2] + L @ np.array([math.cos(a), math.sin(a)])
            assert min(metric_distance(m, p) for m in rows) <= 1.0 + 1e-9


@given(seeds)
@settings(max_examples=25, deadline=None)
def test_the_prune_agrees_with_qp7_solved_for_every_pair(lib, sections, seed):
    """Mode ``qp`` runs OSQP on every pair the boxes leave; the exact prune must
    reach the same verdicts (and margins within MARGIN_GAP)."""
    from funnelkit.online.planning.collision import MARGIN_GAP

    rng = np.random.default_rng(seed)
    f, funnel, placement, polygons = scene(rng, lib, trees=3)
    row = int(rng.integers(len(lib.funnels) ** 2)) + len(lib.funnels) if rng.random() < 0.5 else f
    trees = TreeSet.of(Forest(0, OPEN, polygons))
    placed = [PlacedFunnel(row, placement)]
    pruned = CollisionChecker(sections).check(placed, trees, margin_cap=9.0)[0]
    solved_checker = CollisionChecker(sections, mode="qp")
    solved = solved_checker.check(placed, trees, margin_cap=9.0)[0]
    assert pruned.clear == solved.clear
    if pruned.clear:
        # Both are certified lower bounds of the same optimum; OSQP's is within
        # QP_REL of it, the prune's within MARGIN_GAP.
        assert pruned.margin <= solved.margin * (1 + QP_REL) + QP_ABS
        assert pruned.margin >= solved.margin * (1 - MARGIN_GAP) - QP_ABS


@given(seeds, st.sampled_from(["prune", "qp"]))
@settings(max_examples=30, deadline=None)
def test_the_verdict_does_not_depend_on_the_margin_cap(lib, sections, seed, mode):
    """The margin cap only scales the boxes: hit or clear is the same with any cap
    as without one (the boxes bound the same pushed-out polygon as QP (7)).
    Triangles (sharp corners) near grown look-ahead rows, one tree at a time."""
    rng = np.random.default_rng(seed)
    F = len(lib.funnels)
    f = int(rng.integers(F))
    funnel = lib.funnels[f]
    pose = (rng.uniform(-20, 20), rng.uniform(-20, 20), rng.uniform(-math.pi, math.pi))
    placement = place(funnel.x0[0], pose, lib.placement, PLANE_HEADING)
    row = int(sections.look_ahead(int(rng.integers(F)), f)) if rng.random() < 0.7 else f
    placed = [PlacedFunnel(row, placement, shift=rng.uniform(0, 1.0), turn=rng.uniform(0, 0.1))]
    checker = CollisionChecker(sections, mode=mode)
    for _ in range(6):
        t = rng.uniform(funnel.t[0], funnel.t[-1])
        centre = placement.to_world(funnel.interpolate("x0", t)[:2]) + rng.normal(size=2) * 1.5
        tree = random_polygon(rng, centre, rng.uniform(0.1, 0.8), k=3)
        trees = TreeSet.of(Forest(0, OPEN, [tree]))
        verdict = checker.check(placed, trees)[0].clear
        for cap in (1.0, 2.0, 9.0):
            result = checker.check(placed, trees, margin_cap=cap)[0]
            assert result.clear == verdict, (cap, tree)
            assert not result.clear or 1.0 <= result.margin <= cap


def test_a_sharp_corner_pushed_out_lies_beyond_the_grown_bounding_disc(lib, sections):
    """A triangle's corners move by ``eps / cos(half the turn)`` when its edges are
    pushed out by ``eps``: the boxes' disc must reach them."""
    tree = np.array([[0.0, 0.0], [1.0, 0.0], [0.5, 0.2]])
    trees = TreeSet.of(Forest(0, OPEN, [tree]))
    bx, by = trees.pack[0, :3, 5], trees.pack[0, :3, 6]
    assert trees.stretch[0] == pytest.approx(np.max(np.hypot(bx, by)))
    assert trees.stretch[0] > 2.0  # the corners at 0 and 1 turn by about 158 degrees


def test_near_keeps_a_tree_whose_pushed_out_corners_reach_in(lib, sections):
    """``TreeSet.near`` drops only trees no check can meet: with trees grown by
    ``eps``, a tree's pushed-out corners reach ``eps * (stretch - 1)`` beyond
    its bounding disc grown by ``eps`` (the planner's radius includes ``eps``)."""
    tree = np.array([[5.0, 0.0], [6.0, 0.0], [5.5, 0.2]])
    trees = TreeSet.of(Forest(0, OPEN, [tree]))
    position = np.zeros(2)
    radius = float(np.hypot(*trees.centers[0])) - trees.radii[0] - 0.05  # just short of it
    assert trees.stretch[0] > 2.0
    assert len(trees.near(position, radius)) == 0
    assert len(trees.near(position, radius, eps=0.1)) == 1
