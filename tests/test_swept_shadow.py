"""The swept-shadow collision check of any dimension (online/planning/swept_shadow.py):
sound against brute force between samples, invariant under order and rigid
motions, and in 2-D the same verdicts as today's CollisionChecker."""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest_online import PLANE_HEADING, make_library
from hypothesis import given, settings
from hypothesis import strategies as st

from funnelkit.core import HPolytope, RigidMotion
from funnelkit.online.planning.collision import CollisionChecker, PlacedFunnel, TreeSet
from funnelkit.online.planning.placement import place
from funnelkit.online.planning.sections import library_sections
from funnelkit.online.planning.swept_shadow import SweptShadowChecker, SweptShadows
from funnelkit.online.world.forest import Forest

#: Interpolation points per interval and directions per shadow of the brute force.
TAUS = 33
DIRECTIONS = 160
#: Values this close to 1 are left out of verdict comparisons (QP tolerance).
BOUNDARY = 1e-4
CHECKER = SweptShadowChecker()
POSITION3 = (0, 1, 2)


def random_funnel(rng, N=5, n=6, step=0.6):
    x0 = np.zeros((N, n))
    x0[:, :3] = np.cumsum(np.vstack([np.zeros(3), rng.normal([step, 0, 0], 0.2, (N - 1, 3))]),
                          axis=0)
    x0[:, 3:] = rng.normal(size=(N, n - 3))
    S = []
    for _ in range(N):
        Q, _ = np.linalg.qr(rng.normal(size=(n, n)))
        S.append(Q @ np.diag(rng.uniform(1.0, 12.0, n)) @ Q.T)
    rho = rng.uniform(0.05, 0.4, N)
    return x0, np.array(S), rho


def sphere_directions(rng, d, k):
    u = rng.normal(size=(k, d))
    return u / np.linalg.norm(u, axis=1, keepdims=True)


def brute_force_points(x0, S, rho, position, body_radius, rng):
    """Points of the interpolated funnels' shadows (+) the body, at TAUS instants
    of every interval: boundary and inner points of each shadow."""
    p = list(position)
    d = len(p)
    u = sphere_directions(rng, d, DIRECTIONS)
    u = np.vstack([u, 0.7 * u[: DIRECTIONS // 2], np.zeros((1, d))])
    ball = np.vstack([np.zeros((1, d)), body_radius * sphere_directions(rng, d, 40)])
    out = []
    for i in range(len(rho) - 1):
        for a in np.linspace(0.0, 1.0, TAUS):
            St = (1 - a) * S[i] + a * S[i + 1]
            rt = (1 - a) * rho[i] + a * rho[i + 1]
            ct = ((1 - a) * x0[i] + a * x0[i + 1])[p]
            W = rt * np.linalg.inv(St)[np.ix_(p, p)]
            L = np.linalg.cholesky(W)
            shadow = ct + u @ L.T
            out.append((shadow[:, None, :] + ball[None]).reshape(-1, d))
    return np.vstack(out)


def obstacles_near(rng, centres, count, d=3):
    out = []
    for _ in range(count):
        c = centres[rng.integers(len(centres))] + rng.normal(0, 0.8, d)
        out.append(HPolytope.from_vertices(c + rng.normal(size=(int(rng.integers(d + 2, 10)), d))
                                           * rng.uniform(0.1, 0.6, d)))
    return out


@pytest.mark.parametrize("seed", range(12))
def test_a_clear_verdict_is_clear_at_every_instant_between_samples(seed):
    rng = np.random.default_rng(seed)
    x0, S, rho = random_funnel(rng)
    radius = [0.0, 0.25][seed % 2]
    shadows = SweptShadows.from_arrays(x0, S, rho, POSITION3, radius)
    motion = RigidMotion(rng.uniform(-5, 5, 3), rng.uniform(-math.pi, math.pi), 2)
    points = motion.apply(brute_force_points(x0, S, rho, POSITION3, radius, rng))
    obstacles = obstacles_near(rng, motion.apply(x0[:, :3]), 8)
    wall = HPolytope.halfspace([0, 0, 1.0], float(points[:, 2].min() - rng.uniform(-0.1, 0.3)))
    hits = 0
    for obstacle in obstacles + [wall]:
        walls = [obstacle] if obstacle is wall else []
        verdict = CHECKER.check(shadows, motion, [] if walls else [obstacle], walls)
        inside = bool(np.any(obstacle.point_in_set(points)))
        hits += inside
        if verdict.clear:
            assert not inside, "clear verdict, yet a point of the funnel is in the obstacle"
    assert hits < len(obstacles) + 1  # the cases are not all hits


def test_a_stationary_funnel_has_the_exact_touch_value():
    rng = np.random.default_rng(7)
    x0, S, rho = random_funnel(rng, N=2)
    x0[1], S[1], rho[1] = x0[0], S[0], rho[0]
    shadows = SweptShadows.from_arrays(x0, S, rho, POSITION3)
    obstacle = obstacles_near(rng, x0[:, :3], 1)[0]
    verdict = CHECKER.check(shadows, RigidMotion.identity(3, 2), [obstacle], margin_cap=1e6)
    from funnelkit.core import Ellipsoid

    E = Ellipsoid.from_shape_inverse(x0[0, :3], rho[0] * np.linalg.inv(S[0])[:3, :3])
    exact = E.minimum_uniform_scaling_to_touch(obstacle).lower
    if exact >= 1.0:
        assert math.isclose(verdict.margin, exact, rel_tol=1e-5)
    else:
        assert not verdict.clear


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 100_000), yaw=st.floats(-math.pi, math.pi),
       shift=st.lists(st.floats(-50, 50), min_size=3, max_size=3), data=st.data())
def test_verdict_ignores_obstacle_order_and_moving_everything_together(seed, yaw, shift, data):
    rng = np.random.default_rng(seed)
    x0, S, rho = random_funnel(rng)
    shadows = SweptShadows.from_arrays(x0, S, rho, POSITION3, 0.25)
    motion = RigidMotion(rng.uniform(-3, 3, 3), rng.uniform(-1, 1), 2)
    obstacles = obstacles_near(rng, motion.apply(x0[:, :3]), 6)
    walls = [HPolytope.halfspace([0, 0, 1.0], -3.0), HPolytope.halfspace([0, -1.0, 0], -4.0)]
    base = CHECKER.check(shadows, motion, obstacles, walls, margin_cap=10.0)
    order = data.draw(st.permutations(range(len(obstacles))))
    shuffled = CHECKER.check(shadows, motion, [obstacles[i] for i in order], walls[::-1],
                             margin_cap=10.0)
    g = RigidMotion(shift, yaw, 2)
    moved = CHECKER.check(shadows, g.compose(motion), [o.transformed(g) for o in obstacles],
                          [w.transformed(g) for w in walls], margin_cap=10.0)
    for other in (shuffled, moved):
        assert other.clear == base.clear
        assert math.isclose(other.margin, base.margin, rel_tol=1e-4, abs_tol=1e-9)


def random_polygon(rng, centre, radius):
    k = int(rng.integers(3, 8))
    angles = np.sort(rng.uniform(0, 2 * math.pi, k))
    angles = rng.uniform(0, 2 * math.pi) + 2 * math.pi * (np.arange(k) + 0.3 * rng.uniform(
        -1, 1, k)) / k
    return centre + radius * np.stack([np.cos(angles), np.sin(angles)], axis=1)


@pytest.fixture(scope="module")
def plane_library():
    return make_library()


def test_in_2d_it_agrees_with_the_collision_checker(plane_library):
    """A 2-D world is the special case without a vertical axis: same verdicts as
    today's checker (on unmerged sections, so both are exact) on random cases."""
    lib = plane_library
    sections = library_sections(lib, tol=0.0, tol_look_ahead=0.0)
    checker = CollisionChecker(sections)
    rng = np.random.default_rng(0)
    shadows = [SweptShadows.from_funnel(f, (0, 1)) for f in lib.funnels]
    compared = hits = 0
    for _ in range(150):
        f = int(rng.integers(len(lib.funnels)))
        funnel = lib.funnels[f]
        pose = (*rng.uniform(-5, 5, 2), rng.uniform(-math.pi, math.pi))
        placement = place(funnel.x0[0], pose, "shift-xy-heading", PLANE_HEADING)
        motion = RigidMotion.of_placement(placement)
        along = motion.apply(funnel.x0[:, :2])
        trees = [random_polygon(rng, along[rng.integers(len(along))] + rng.normal(0, 1.5, 2),
                                rng.uniform(0.2, 1.0)) for _ in range(3)]
        forest = Forest(goal_y=100.0, bounds=(-30.0, 30.0, -30.0, 100.0), obstacles=trees)
        today = checker.check([PlacedFunnel(f, placement)], TreeSet.of(forest), margin_cap=50.0)[0]
        walls = [HPolytope.halfspace(w[:2], w[2]) for w in forest.walls]
        new = CHECKER.check(shadows[f], motion, [HPolytope.from_vertices(t) for t in trees],
                            walls, margin_cap=50.0)
        if today.clear and abs(today.margin - 1.0) < BOUNDARY:
            continue
        if new.clear and abs(new.margin - 1.0) < BOUNDARY:
            continue
        compared += 1
        hits += not today.clear
        assert new.clear == today.clear
        if today.clear:
            assert math.isclose(new.margin, today.margin, rel_tol=1e-3)
    assert compared > 100 and 10 < hits < compared - 10


def test_a_beam_blocks_level_flight_and_is_passed_above_or_below():
    """A funnel along +x at 2 m/s, body 0.25 m: the beam across its path is a hit
    at its height and clear 1.5 m above or below (the third dimension matters)."""
    N, n = 11, 6
    t = np.linspace(0.0, 3.0, N)
    x0 = np.zeros((N, n))
    x0[:, 0] = 2.0 * t
    S = np.array([np.diag([25.0, 25.0, 25.0, 1.0, 1.0, 1.0])] * N)  # shadow radius 0.2 m
    shadows = SweptShadows.from_arrays(x0, S, np.ones(N), POSITION3, 0.25)
    beam = HPolytope.from_box([3.0, -3.0, -0.5], [3.4, 3.0, 0.5])
    # Shadow and body together reach 0.45 m (the cover of two balls is exact).
    for height, clear in ((0.0, False), (1.5, True), (-1.5, True), (0.96, True), (0.94, False)):
        verdict = CHECKER.check(shadows, RigidMotion([0.0, 0.0, height], 0.0, 2), [beam])
        assert verdict.clear == clear, height
