"""The planner (ReplanFunnels of Algorithm 1) and the nominal baseline."""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest_online import DEFAULT_TURNS, make_library
from hypothesis import given, settings
from hypothesis import strategies as st
from test_online_collision import funnel_min_ratio, random_polygon

from funnelkit.online.collision import CollisionChecker, PlacedFunnel, TreeSet
from funnelkit.online.forest import Forest
from funnelkit.online.nominal import NominalPlanner, segment_polygon_distance
from funnelkit.online.placement import place
from funnelkit.online.planner import FunnelPlanner, composable_sequences, inlet_values
from funnelkit.online.sections import outlet_pose_shape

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


@given(seeds, st.sampled_from(["progress", "margin"]))
@settings(max_examples=30, deadline=None)
def test_a_returned_plan_misses_every_known_tree_and_composes(lib, sections, seed, objective):
    rng = np.random.default_rng(seed)
    x = random_state(rng)
    forest = random_forest(rng, x, int(rng.integers(1, 8)))
    planner = FunnelPlanner(lib, sections, CollisionChecker(sections), objective=objective)
    plan = planner.replan(x, TreeSet.of(forest)).plan
    if plan is None:
        return
    first, second = plan.steps
    f1, f2 = lib.funnels[first.funnel], lib.funnels[second.funnel]
    assert lib.composable[first.funnel, second.funnel]
    # The inlet: x lies in the first funnel placed at its own pose.
    assert f1.value(first.placement.to_own(x), 0.0) <= f1.rho[0]
    assert np.allclose(first.placement.to_world(f1.x0[0])[:2], x[:2])
    for v in forest.obstacles:
        assert funnel_min_ratio(f1, first.placement, v) >= 1.0
        # The second funnel misses the trees wherever in the outlet the plane arrives.
        assert funnel_min_ratio(f2, second.placement, v) >= 1.0
    L = np.linalg.cholesky(outlet_pose_shape(f1))
    for _ in range(4):
        u = rng.normal(size=3)
        end = f1.x0[-1].copy()
        end[:3] += L @ (u / np.linalg.norm(u))
        actual = first.placement.to_world(end)
        placed = place(f2.x0[0], actual[:3], lib.placement)
        for v in forest.obstacles:
            assert funnel_min_ratio(f2, placed, v) >= 1.0


@given(seeds)
@settings(max_examples=20, deadline=None)
def test_the_choice_is_the_best_acceptable_sequence_by_brute_force(lib, sections, seed):
    rng = np.random.default_rng(seed)
    x = random_state(rng)
    trees = TreeSet.of(random_forest(rng, x, int(rng.integers(2, 7))))
    checker = CollisionChecker(sections)
    for objective in ("progress", "margin"):
        planner = FunnelPlanner(lib, sections, checker, objective=objective)
        result = planner.replan(x, trees)
        inlet = inlet_values(lib, x) <= 1.0
        levels = planner.sequence_tree(x, inlet)
        scored = []
        for leaf in range(len(levels[-1]["funnel"])):
            nodes = [leaf, levels[1]["parent"][leaf]]
            checks = []
            for k, node in zip((1, 0), nodes):
                lv = levels[k]
                placement = place(
                    lib.funnels[lv["funnel"][node]].x0[0], (*lv["position"][node], 0.0), "shift-xy"
                )
                placement = type(placement)(
                    float(lv["turn"][node]), tuple(lv["start"][node]), tuple(lv["position"][node])
                )
                checks.append(
                    checker.check(
                        [PlacedFunnel(int(lv["row"][node]), placement)],
                        trees,
                        margin_cap=planner.margin_cap if objective == "margin" else None,
                    )[0]
                )
            if all(c.clear for c in checks):
                progress = levels[1]["end"][leaf, 1] - x[1]
                margin = min(c.margin for c in checks)
                scored.append((margin, progress) if objective == "margin" else (progress,))
        assert result.acceptable == len(scored)
        if not scored:
            assert result.plan is None
            continue
        best = max(scored)
        got = (
            (result.plan.margin, result.plan.progress)
            if objective == "margin"
            else (result.plan.progress,)
        )
        assert np.allclose(got, best)


def test_no_plan_behind_a_wall_or_outside_every_inlet(lib, sections):
    planner = FunnelPlanner(lib, sections, CollisionChecker(sections))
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


def test_the_margin_objective_steers_away_from_a_tree(lib, sections):
    x = np.array([0.0, 0.0, math.pi / 2, 0.0])
    tree = Forest(
        100.0,
        (-50, 50, 0, 100),
        [random_polygon(np.random.default_rng(3), np.array([1.6, 12.0]), 0.6)],
    )
    checker = CollisionChecker(sections)
    by_progress = FunnelPlanner(lib, sections, checker).replan(x, TreeSet.of(tree)).plan
    by_margin = (
        FunnelPlanner(lib, sections, checker, objective="margin").replan(x, TreeSet.of(tree)).plan
    )
    cap = 9.0
    progress_margin = min(
        checker.check([s.placed()], TreeSet.of(tree), cap)[0].margin for s in by_progress.steps
    )
    assert by_margin.margin > progress_margin
    assert by_progress.progress > by_margin.progress


def test_the_nominal_baseline_prefers_clearance_and_ignores_funnels(lib, sections):
    x = np.array([0.0, 0.0, math.pi / 2, 0.0])
    # A tree just off the straight path: the nominal path misses it, the funnel does not.
    tree = np.array([[0.35, 8.0], [1.2, 8.0], [1.2, 9.0], [0.35, 9.0]])
    trees = TreeSet.of(Forest(100.0, (-50, 50, 0, 100), [tree]))
    baseline = NominalPlanner(lib, sections, clearance_cap=5.0)
    plan = baseline.replan(x, trees).plan
    assert plan is not None
    assert baseline.check_plan(plan.steps, trees) == [True, True]
    straight = baseline.clearance(0, 0.0, (0.0, 0.0), (0.0, 0.0), trees)
    assert 0.3 < straight < 0.4
    assert plan.margin >= straight  # it picks the largest clearance (capped)


@given(seeds)
@settings(max_examples=40, deadline=None)
def test_segment_polygon_distance_against_dense_sampling(seed):
    rng = np.random.default_rng(seed)
    polygon = random_polygon(rng, rng.normal(size=2), rng.uniform(0.3, 1.5))
    a, b = rng.normal(size=(1, 2)) * 3, rng.normal(size=(1, 2)) * 3
    from funnelkit.online.geometry import distance_to_polygon

    s = np.linspace(0, 1, 2001)[:, None]
    dense = distance_to_polygon(polygon, a + s * (b - a)).min()
    assert abs(segment_polygon_distance(a, b, polygon)[0] - dense) < 2e-3 * (
        1 + np.linalg.norm(b - a)
    )
