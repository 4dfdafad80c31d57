"""The planner (ReplanFunnels of Algorithm 1) and the nominal baseline."""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest_online import DEFAULT_TURNS, PLANE_HEADING, PLANE_POSITION, make_library
from hypothesis import example, given, settings
from hypothesis import strategies as st
from test_online_collision import funnel_min_ratio, random_polygon

from funnelkit.online.planning.clearance import PATH_TOL, path_clearance, simplified_path
from funnelkit.online.planning.collision import CollisionChecker, PlacedFunnel, TreeSet
from funnelkit.online.planning.nominal import NominalPlanner
from funnelkit.online.planning.placement import place
from funnelkit.online.planning.planner import FunnelPlanner, composable_sequences
from funnelkit.online.planning.sections import outlet_pose_shape
from funnelkit.online.world.forest import Forest

seeds = st.integers(0, 2**31 - 1)


@pytest.fixture(scope="module")
def lib():
    return make_library({k: DEFAULT_TURNS[k] for k in ("straight", "left20", "right20", "right45")})


def random_forest(rng, x, count):
    polygons = []
    for _ in range(count):
        centre = x[:2] + np.array([rng.uniform(-12, 12), rng.uniform(3, 25)])
        polygons.append(random_polygon(rng, centre, rng.uniform(0.3, 1.5)))
    return Forest(100.0, (-50, 50, -50, 100), polygons)


def random_state(rng):
    return np.array(
        [
            rng.uniform(-5, 5),
            rng.uniform(-5, 5),
            math.pi / 2 + rng.uniform(-0.6, 0.6),
            rng.uniform(-0.2, 0.2),
        ]
    )


@given(seeds, st.sampled_from(["progress", "margin"]), st.sampled_from(["outlet", "prefer-outlet"]))
@settings(max_examples=30, deadline=None)
def test_a_returned_plan_misses_every_known_tree_and_composes(
    lib, geometry, sections, seed, objective, look_ahead
):
    rng = np.random.default_rng(seed)
    x = random_state(rng)
    forest = random_forest(rng, x, int(rng.integers(1, 8)))
    planner = FunnelPlanner(
        geometry, CollisionChecker(sections), objective=objective, look_ahead=look_ahead,
        preview=1,
    )
    plan = planner.replan(x, TreeSet.of(forest)).plan
    if plan is None:
        return
    first, second = plan.steps
    f1, f2 = lib.funnels[first.funnel], lib.funnels[second.funnel]
    assert lib.composable[first.funnel, second.funnel]
    # The inlet: x lies in the first funnel placed at its own pose.
    assert f1.value(first.placement.to_own(x), 0.0) <= f1.rho[0]
    assert np.allclose(first.placement.to_world(f1.x0[0])[:2], x[:2])
    # The second funnel is placed at the first one's nominal end.
    end = first.placement.to_world(f1.x0[-1])
    assert np.allclose(second.placement.to_world(f2.x0[0])[:3], end[:3])
    for v in forest.obstacles:
        assert funnel_min_ratio(f1, first.placement, v) >= 1.0
        assert funnel_min_ratio(f2, second.placement, v) >= 1.0
    assert plan.guaranteed or look_ahead == "prefer-outlet"
    if not plan.guaranteed:
        return
    # Guaranteed: the second funnel misses the trees wherever in the outlet the plane arrives.
    L = np.linalg.cholesky(outlet_pose_shape(f1, PLANE_HEADING, PLANE_POSITION))
    for _ in range(4):
        u = rng.normal(size=3)
        end = f1.x0[-1].copy()
        end[:3] += L @ (u / np.linalg.norm(u))
        actual = first.placement.to_world(end)
        placed = place(f2.x0[0], actual[:3], lib.placement, PLANE_HEADING)
        for v in forest.obstacles:
            assert funnel_min_ratio(f2, placed, v) >= 1.0


def brute_force_keys(lib, sections, checker, x, trees, cap, look_ahead, preview, objective):
    """Every plan (F_1, F_2) that is acceptable, with its ranking key (guaranteed,
    depth, margin, progress at that depth), by placing and checking each funnel of
    every sequence on its own."""
    memo = {}

    def check(row, placement):
        key = (row, placement)
        if key not in memo:
            memo[key] = checker.check([PlacedFunnel(row, placement)], trees, cap)[0]
        return memo[key]

    def after(step_funnel, placement, j):
        end = placement.to_world(lib.funnels[step_funnel].x0[-1])
        return place(lib.funnels[j].x0[0], end[:3], lib.placement, PLANE_HEADING)

    keys = {}
    for i in range(len(lib.funnels)):
        p1 = place(lib.funnels[i].x0[0], tuple(x[:3]), lib.placement, PLANE_HEADING)
        if lib.funnels[i].value(p1.to_own(x), 0.0) > lib.funnels[i].rho[0]:
            continue
        c1 = check(i, p1)
        if not c1.clear:
            continue
        for j in lib.successors(i):
            p2 = after(i, p1, j)
            nominal, grown = check(j, p2), check(int(sections.look_ahead(i, j)), p2)
            c2 = grown if look_ahead == "outlet" else nominal
            if not c2.clear:
                continue
            depth, progress = 2, p2.to_world(lib.funnels[j].x0[-1])[1] - x[1]
            for k in lib.successors(j) if preview else ():
                p3 = after(j, p2, k)
                if check(k, p3).clear:
                    reach = p3.to_world(lib.funnels[k].x0[-1])[1] - x[1]
                    progress = reach if depth == 2 else max(progress, reach)
                    depth = 3
            margin = min(c1.margin, c2.margin) if objective == "margin" else 0.0
            keys[(i, j)] = (bool(grown.clear), depth, margin, progress)
    return keys


@given(seeds)
@example(seed=2017)  # the look-ahead verdict used to depend on the margin cap
@example(seed=3100047)
@settings(max_examples=15, deadline=None)
def test_the_choice_is_the_best_acceptable_sequence_by_brute_force(lib, geometry, sections, seed):
    rng = np.random.default_rng(seed)
    x = random_state(rng)
    trees = TreeSet.of(random_forest(rng, x, int(rng.integers(2, 9))))
    checker = CollisionChecker(sections)
    for objective in ("progress", "margin"):
        for look_ahead in ("outlet", "prefer-outlet"):
            for preview in (0, 1):
                planner = FunnelPlanner(
                    geometry, checker, objective=objective, look_ahead=look_ahead,
                    preview=preview,
                )
                cap = planner.margin_cap if objective == "margin" else None
                keys = brute_force_keys(
                    lib, sections, checker, x, trees, cap, look_ahead, preview, objective
                )
                result = planner.replan(x, trees)
                assert result.acceptable == len(keys)
                if not keys:
                    assert result.plan is None
                    continue
                chosen = tuple(s.funnel for s in result.plan.steps)
                key = keys[chosen]
                best = max(keys.values())
                assert key[:3] == best[:3] and np.isclose(key[3], best[3])
                assert result.plan.guaranteed == key[0]
                assert result.plan.depth == key[1]


def test_no_plan_behind_a_wall_or_outside_every_inlet(lib, geometry, sections):
    planner = FunnelPlanner(geometry, CollisionChecker(sections))
    x = np.array([0.0, 0.0, math.pi / 2, 0.0])
    wall = Forest(
        100.0, (-50, 50, 0, 100), [np.array([[-40.0, 6.0], [40.0, 6.0], [40.0, 7.0], [-40.0, 7.0]])]
    )
    assert planner.replan(x, TreeSet.of(wall)).plan is None
    spinning = np.array([0.0, 0.0, math.pi / 2, 5.0])  # yaw rate far outside every inlet
    result = planner.replan(spinning, TreeSet.of(Forest(100.0, (-50, 50, 0, 100), [])))
    assert result.plan is None and result.inlet_ok == 0
    free = planner.replan(x, TreeSet.of(Forest(100.0, (-50, 50, 0, 100), [])))
    assert free.plan is not None and free.acceptable == len(composable_sequences(lib, 2))
    # Progress prefers going straight on when nothing is in the way.
    assert [lib.funnels[s.funnel].name for s in free.plan.steps] == ["straight", "straight"]


def test_the_margin_objective_steers_away_from_a_tree(lib, geometry, sections):
    x = np.array([0.0, 0.0, math.pi / 2, 0.0])
    tree = Forest(
        100.0,
        (-50, 50, 0, 100),
        [random_polygon(np.random.default_rng(3), np.array([1.6, 12.0]), 0.6)],
    )
    checker = CollisionChecker(sections)
    by_progress = (
        FunnelPlanner(geometry, checker, look_ahead="outlet").replan(x, TreeSet.of(tree)).plan
    )
    by_margin = (
        FunnelPlanner(geometry, checker, objective="margin", look_ahead="outlet")
        .replan(x, TreeSet.of(tree))
        .plan
    )
    cap = 9.0
    progress_margin = min(
        checker.check([s.placed()], TreeSet.of(tree), cap)[0].margin for s in by_progress.steps
    )
    assert by_margin.margin > progress_margin
    assert by_progress.progress > by_margin.progress


def test_the_nominal_baseline_prefers_clearance_and_ignores_funnels(lib, geometry, sections):
    x = np.array([0.0, 0.0, math.pi / 2, 0.0])
    # A tree just off the straight path: the nominal path misses it, the funnel does not.
    tree = np.array([[0.35, 8.0], [1.2, 8.0], [1.2, 9.0], [0.35, 9.0]])
    trees = TreeSet.of(Forest(100.0, (-50, 50, 0, 100), [tree]))
    baseline = NominalPlanner(geometry, clearance_cap=5.0)
    plan = baseline.replan(x, trees).plan
    assert plan is not None
    assert baseline.check_plan(plan.steps, trees) == [True, True]
    straight = baseline.clearance(0, 0.0, (0.0, 0.0), (0.0, 0.0), trees)
    assert 0.3 < straight < 0.4
    assert plan.margin >= straight  # it picks the largest clearance (capped)


@given(seeds)
@example(seed=23607)  # the path goes behind the start edge (y < -10)
@settings(max_examples=40, deadline=None)
def test_path_clearance_against_dense_sampling(seed):
    """The vectorised clearance of a polyline is its distance to the trees and
    walls minus PATH_TOL, by dense sampling of the polyline (an independent
    oracle); 0 if it goes behind the start edge."""
    rng = np.random.default_rng(seed)
    polygons = [
        random_polygon(rng, rng.normal(size=2) * 2, rng.uniform(0.3, 1.5)) for _ in range(3)
    ]
    forest = Forest(goal_y=50.0, bounds=(-6.0, 6.0, -10.0, 60.0), obstacles=tuple(polygons))
    trees = TreeSet.of(forest)
    path = np.cumsum(rng.normal(size=(4, 2)) * 1.5, axis=0)
    from funnelkit.online.world.geometry import distance_to_polygon

    s = np.linspace(0, 1, 801)[:, None]
    dense = np.concatenate([a + s * (b - a) for a, b in zip(path[:-1], path[1:])])
    wall = np.min(np.minimum(dense[:, 0] + 6.0, 6.0 - dense[:, 0]))
    truth = max(0.0, min(wall, min(distance_to_polygon(p, dense).min() for p in polygons)))
    if dense[:, 1].min() < -10.0:  # behind the start edge: refused, not ranked
        truth = 0.0
    got = path_clearance(path[None], trees, cap=100.0)[0]
    assert abs(got - max(truth - PATH_TOL, 0.0)) < 2e-3 * (1 + np.abs(path).max())


@given(seeds)
@settings(max_examples=30, deadline=None)
def test_simplified_path_stays_within_tolerance(seed):
    """Every sample of the original polyline lies within PATH_TOL of the simplified one."""
    rng = np.random.default_rng(seed)
    t = np.linspace(0, 1, 60)
    points = np.stack([np.sin(3 * t * rng.uniform(0.2, 2)), 10 * t], axis=1) * rng.uniform(0.5, 3)
    simple = simplified_path(points)
    assert len(simple) <= len(points) and np.all(simple[0] == points[0])
    a, b = simple[:-1], simple[1:]
    d = b - a
    rel = points[:, None] - a[None]
    s = np.clip(np.sum(rel * d, -1) / np.maximum(np.sum(d * d, -1), 1e-300), 0, 1)
    dist = np.linalg.norm(rel - s[..., None] * d, axis=-1).min(axis=1)
    assert dist.max() <= PATH_TOL + 1e-12


@given(seeds)
@settings(max_examples=30, deadline=None)
def test_the_inlet_test_is_the_funnel_placed_at_the_state(lib, geometry, seed):
    """Every coordinate the placement does not shift counts, whatever the model:
    the vectorised test equals V(x)/rho of each funnel placed at x's pose."""
    rng = np.random.default_rng(seed)
    x = random_state(rng) + np.array([0.0, 0.0, 0.0, rng.normal(scale=0.3)])
    values = geometry.inlet(x)
    for f, value in zip(lib.funnels, values):
        placement = place(f.x0[0], tuple(x[:3]), lib.placement, PLANE_HEADING)
        assert np.isclose(value, f.value(placement.to_own(x), 0.0) / f.rho[0], rtol=1e-9)


def test_seed_2017_look_ahead_verdict_is_the_same_with_and_without_a_margin_cap(
    lib, geometry, sections
):
    """Regression (seed 2017 of the brute-force test): funnel 2 after 2, look-ahead
    row 14, was clear with no cap or cap 1 and a hit on tree 0 with cap 2, 4 or 9,
    because the boxes padded by a disc of radius r + eps while QP (7) used the tree
    with its edges pushed out by eps, whose corners lie beyond that disc."""
    rng = np.random.default_rng(2017)
    x = random_state(rng)
    trees = TreeSet.of(random_forest(rng, x, int(rng.integers(2, 9))))
    first = place(lib.funnels[2].x0[0], tuple(x[:3]), lib.placement, PLANE_HEADING)
    end = first.to_world(lib.funnels[2].x0[-1])
    second = PlacedFunnel(
        int(sections.look_ahead(2, 2)),
        place(lib.funnels[2].x0[0], end[:3], lib.placement, PLANE_HEADING),
    )
    for mode in ("prune", "qp"):
        checker = CollisionChecker(sections, mode=mode)
        verdicts = {cap: checker.check([second], trees, cap)[0].clear
                    for cap in (None, 1.0, 2.0, 4.0, 9.0)}
        assert len(set(verdicts.values())) == 1, (mode, verdicts)
