"""The batched swept-shadow check (online/planning/swept_batch.py) against the
placement-by-placement exact path (SweptShadowChecker.check), against brute
force between samples, and its collision witnesses and Frank-Wolfe bounds
against the QP's exact value, on random 3-D configurations."""

from __future__ import annotations

import math

import numpy as np
import pytest
from test_swept_shadow import brute_force_points, random_funnel

from funnelkit.core import HPolytope, RigidMotion
from funnelkit.core.ellipsoid import touch_value
from funnelkit.core.osqp_adapter import OsqpSweptSolver
from funnelkit.online.planning.swept_batch import BatchSweptChecker, ObstacleArrays, _descend
from funnelkit.online.planning.swept_shadow import SweptShadowChecker, SweptShadows, SweptStats

POSITION3 = (0, 1, 2)
#: Placements whose exact least value is this close to 1 may differ (QP tolerance).
BOUNDARY = 1e-4
#: Relative agreement of two certified margins (both within the QP's tolerance).
MARGIN_RTOL = 1e-4


def fresh_checker() -> BatchSweptChecker:
    return BatchSweptChecker(OsqpSweptSolver(), SweptStats())


def scattered_obstacles(rng, centres, count, spread=2.0):
    """Convex hulls of random points about random funnel centres, ``spread`` m off."""
    out = []
    for _ in range(count):
        c = centres[rng.integers(len(centres))] + rng.normal(0, spread, 3)
        k = int(rng.integers(5, 10))
        out.append(HPolytope.from_vertices(c + rng.normal(size=(k, 3)) * rng.uniform(0.1, 0.6, 3)))
    return out


def random_case(rng, placements=6, obstacles=6):
    """Funnels, their translations and first intervals, obstacles near them, and a
    floor (walls rows ``(n, b)``)."""
    funnels = [SweptShadows.from_arrays(*random_funnel(rng), POSITION3, 0.25) for _ in range(3)]
    pick = rng.integers(len(funnels), size=placements)
    shadows = [funnels[k] for k in pick]
    t = rng.uniform(-1.0, 1.0, (placements, 3))
    first = rng.integers(0, 3, placements)
    centres = np.vstack([sh.origin + tq for sh, tq in zip(shadows, t)])
    polys = scattered_obstacles(rng, centres, obstacles)
    floor = float(centres[:, 2].min() - rng.uniform(0.0, 1.5))
    walls = np.array([[0.0, 0.0, 1.0, floor]])  # the outside: z <= floor
    keys = [(int(k), 0.0) for k in pick]
    return shadows, t, first, polys, walls, keys


def least_exact_value(shadows, t, first, polys, walls) -> float:
    """The least value over the active sections, obstacles and walls, each pair
    run to its exact value (QP within tolerance)."""
    least = math.inf
    d = 3
    for m in range(len(shadows)):
        if shadows.interval[m] < first:
            continue
        c = shadows.origin[m] + t
        for poly in polys:
            r = touch_value(shadows.W[m], c, shadows.delta[m], poly)
            least = min(least, r.lower)
        for w in walls:
            poly = HPolytope.halfspace(w[:d], w[d])
            least = min(least, touch_value(shadows.W[m], c, shadows.delta[m], poly).lower)
    return least


def test_batch_verdicts_equal_the_exact_path_placement_by_placement():
    exact_checker = SweptShadowChecker()
    outcomes = {True: 0, False: 0}
    for seed in range(14):
        rng = np.random.default_rng(seed)
        shadows, t, first, polys, walls, keys = random_case(rng)
        arrays = ObstacleArrays.of(polys, 3)
        for cap in (None, 9.0):
            fast = fresh_checker().check(shadows, t, first, polys, arrays, walls, cap, keys,
                                         np.arange(len(polys)))
            for q, sh in enumerate(shadows):
                old = exact_checker.check(sh, RigidMotion(t[q], 0.0, 2), polys,
                                          [HPolytope.halfspace(w[:3], w[3]) for w in walls],
                                          cap, int(first[q]))
                outcomes[old.clear] += 1
                if bool(fast.clear[q]) != old.clear:
                    value = least_exact_value(sh, t[q], first[q], polys, walls)
                    assert abs(value - 1.0) < BOUNDARY, (seed, q, cap, value)
                elif old.clear and cap is not None:
                    assert math.isclose(fast.margin[q], old.margin, rel_tol=MARGIN_RTOL)
    assert outcomes[True] > 10 and outcomes[False] > 10  # the cases are mixed


def test_a_batch_clear_verdict_is_clear_at_every_instant_between_samples():
    clear = checked = placed = 0
    for seed in range(6):
        rng = np.random.default_rng(100 + seed)
        x0, S, rho = random_funnel(rng)
        shadows = SweptShadows.from_arrays(x0, S, rho, POSITION3, 0.25)
        t = rng.uniform(-3, 3, (8, 3))
        points = brute_force_points(x0, S, rho, POSITION3, 0.25, rng)
        polys = scattered_obstacles(rng, x0[:, :3] + t[0], 10, spread=1.5)
        verdicts = fresh_checker().check([shadows] * len(t), t, np.zeros(len(t), int), polys,
                                         ObstacleArrays.of(polys, 3), np.zeros((0, 4)))
        lo, hi = points.min(axis=0), points.max(axis=0)
        placed += len(t)
        clear += int(verdicts.clear.sum())
        for q in np.flatnonzero(verdicts.clear)[:3]:
            moved = points + t[q]
            for poly in polys:
                box_lo, box_hi = poly.bounding_box()
                if np.any(box_lo > hi + t[q]) or np.any(box_hi < lo + t[q]):
                    continue
                near = moved[np.all((moved >= box_lo) & (moved <= box_hi), axis=1)]
                checked += 1
                assert not np.any(poly.point_in_set(near)), (seed, q)
    assert 0 < clear < placed and checked > 0  # mixed cases; boxes that overlap examined


@pytest.mark.parametrize("seed", range(8))
def test_frank_wolfe_hits_and_clears_agree_with_the_exact_value(seed):
    rng = np.random.default_rng(200 + seed)
    P = 40
    cases = []
    for _ in range(P):
        L = rng.normal(size=(3, 3))
        W = L @ L.T + 0.05 * np.eye(3)
        delta = rng.normal(size=3)
        centre = rng.normal(size=3) * 2.0
        poly = HPolytope.from_vertices(centre + rng.normal(size=(8, 3)) * rng.uniform(0.2, 1.0))
        cases.append((W, delta, poly))
    n = max(len(p.vertices) for _, _, p in cases)
    V = np.array([p.vertices[np.minimum(np.arange(n), len(p.vertices) - 1)] for *_, p in cases])
    W = np.array([c[0] for c in cases])
    delta = np.array([c[1] for c in cases])
    hit, clear = _descend(V[:, 0].copy(), V, np.linalg.inv(W), W, delta)
    assert not np.any(hit & clear)
    for k, (Wk, dk, poly) in enumerate(cases):
        exact = touch_value(Wk, np.zeros(3), dk, poly)
        if hit[k]:
            assert exact.lower < 1.0 + BOUNDARY, k
        if clear[k]:
            assert exact.upper >= 1.0 - BOUNDARY, k
    assert hit.any() and clear.any()  # both answers are exercised


def test_warm_certificates_do_not_carry_a_clear_verdict_to_a_collision():
    """The same checker, its certificates cached, flies its placements into the
    obstacles step by step: its verdicts stay those of a fresh checker."""
    rng = np.random.default_rng(5)
    shadows, t, first, polys, walls, keys = random_case(rng, placements=8, obstacles=12)
    arrays, ids = ObstacleArrays.of(polys, 3), np.arange(len(polys))
    warm = fresh_checker()
    # Each placement drifts onto an obstacle: from clear to touching to deep inside.
    middle = np.array([sh.origin.mean(axis=0) for sh in shadows]) + t
    target = np.array([polys[q % len(polys)].center for q in range(len(t))])
    push = (target - middle) / 11
    changed = 0
    previous = None
    for step in range(12):
        moved = t + step * push
        a = warm.check(shadows, moved, first, polys, arrays, walls, None, keys, ids)
        b = fresh_checker().check(shadows, moved, first, polys, arrays, walls, None, keys, ids)
        for q in np.flatnonzero(a.clear != b.clear):
            value = least_exact_value(shadows[q], moved[q], first[q], polys, walls)
            assert abs(value - 1.0) < BOUNDARY
        if previous is not None:
            changed += int(np.sum(previous != a.clear))
        previous = a.clear
    assert changed > 0  # some placements did change their verdict on the way


def one_section(origin, delta, W) -> SweptShadows:
    half = np.sqrt(np.diag(W))
    lo = np.minimum(origin, origin + delta) - half
    hi = np.maximum(origin, origin + delta) + half
    return SweptShadows(np.array([0]), origin[None], delta[None], W[None], lo[None], hi[None])


def test_near_the_boundary_every_verdict_follows_the_exact_value():
    """Swept ellipsoids scaled so that their exact value against an obstacle is a
    chosen number between 0.5 and 1.5: the batch says clear exactly when it is >= 1."""
    rng = np.random.default_rng(11)
    shadows, polys, truth = [], [], []
    for _ in range(60):
        L = rng.normal(size=(3, 3))
        W = L @ L.T + 0.05 * np.eye(3)
        delta, centre = rng.normal(size=3), rng.normal(size=3) * 3.0
        poly = HPolytope.from_vertices(centre + rng.normal(size=(8, 3)) * rng.uniform(0.2, 1.0))
        exact = touch_value(W, np.zeros(3), delta, poly)
        target = rng.uniform(0.5, 1.5)
        if exact.lower <= 1e-6 or abs(target - 1.0) < 1e-3:
            continue
        # The value scales as 1 / c when W does as c.
        shadows.append(one_section(np.zeros(3), delta, W * exact.lower / target))
        polys.append(poly)
        truth.append(target >= 1.0)
    for k, (sh, poly) in enumerate(zip(shadows, polys)):
        verdict = fresh_checker().check([sh], np.zeros((1, 3)), np.zeros(1, int), [poly],
                                        ObstacleArrays.of([poly], 3), np.zeros((0, 4)))
        assert bool(verdict.clear[0]) == truth[k], k
    assert 10 < sum(truth) < len(truth) - 10
