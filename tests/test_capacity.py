"""Library capacity (sec. 6.4): the chain search's verdicts on forests with a
known answer, its chains re-checked by independent geometry, a brute-force
enumeration on a tiny library, and capacity against the funnel planner's own
successes on the same forests."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from conftest_online import DEFAULT_TURNS, make_library

from funnelkit.online.experiment.capacity import (
    ChainSearch,
    SearchBound,
    outlet_shadow,
    validate_chain,
)
from funnelkit.online.planning.collision import PlacedFunnel, TreeSet
from funnelkit.online.planning.funnels import FunnelGeometry
from funnelkit.online.planning.planner import composable_sequences
from funnelkit.online.simulation.simulate import start_state
from funnelkit.online.world.forest import Forest

#: Points per ellipse boundary in the sampled clearance check.
BOUNDARY_POINTS = 48
#: Search bound without pose pruning: exhaustive up to the depth.
UNPRUNED = SearchBound(nodes=100_000, depth=3, cell_m=0.0, cell_deg=0.0)


@pytest.fixture(scope="module")
def lib():
    return make_library({k: DEFAULT_TURNS[k] for k in ("straight", "left20", "right20")})


@pytest.fixture(scope="module")
def search(geometry):
    return ChainSearch(geometry)


def square(cx, cy, half):
    return np.array([[cx - half, cy - half], [cx + half, cy - half], [cx + half, cy + half],
                     [cx - half, cy + half]])


def corridor(trees, goal=40.0, width=20.0):
    return Forest(goal, (-width / 2, width / 2, 0.0, goal + 10.0), tuple(trees))


def tree_wall(y, width=20.0, gap=None):
    """Squares across the whole width at ``y`` (touching the walls), leaving out
    those whose centres fall in ``gap = (lo, hi)``."""
    centres = np.arange(-width / 2, width / 2 + 1e-9, 1.0)
    return [square(c, y, 0.6) for c in centres
            if gap is None or not gap[0] <= c <= gap[1]]


def sampled_clear(geometry, link, forest) -> bool:
    """Independent of the checker: at every time sample of the placed funnel, no
    tree corner lies inside its position ellipse and no point of the ellipse's
    boundary lies inside a tree or beyond a wall (a necessary condition; the
    checker's verdict holds between samples too)."""
    f = geometry.library.funnels[link.funnel]
    p = link.placement
    angle = np.linspace(0.0, 2.0 * math.pi, BOUNDARY_POINTS, endpoint=False)
    circle = np.stack([np.cos(angle), np.sin(angle)], axis=1)
    corners = np.concatenate(forest.obstacles) if len(forest) else np.zeros((0, 2))
    lo, hi = forest.lateral_bounds()
    for k in range(len(f.t)):
        W = f.rho[k] * np.linalg.inv(f.S[k])[:2, :2]
        own = f.x0[k][:2] + circle @ np.linalg.cholesky(W).T
        world = p.to_world(own)
        if np.any(world[:, 0] <= lo) or np.any(world[:, 0] >= hi):
            return False
        for tree in forest.obstacles:
            edges = np.roll(tree, -1, axis=0) - tree
            normal = np.stack([edges[:, 1], -edges[:, 0]], axis=1)
            inside = np.all(np.einsum("pkd,kd->pk", world[:, None, :] - tree[None], normal)
                            <= 0.0, axis=1)
            if np.any(inside):
                return False
        if len(corners):
            d = p.to_own(corners) - f.x0[k][:2]
            if np.any(np.einsum("pi,ij,pj->p", d, np.linalg.inv(W), d) <= 1.0):
                return False
    return True


def outlet_beyond_goal(geometry, link, forest) -> bool:
    """Sampled: every point of the last funnel's outlet ellipse is past the goal."""
    f = geometry.library.funnels[link.funnel]
    W = f.rho[-1] * np.linalg.inv(f.S[-1])[:2, :2]
    angle = np.linspace(0.0, 2.0 * math.pi, 720)
    own = f.x0[-1][:2] + np.stack([np.cos(angle), np.sin(angle)], axis=1) @ np.linalg.cholesky(W).T
    return bool(np.all(link.placement.to_world(own)[:, geometry.axis] >= forest.goal))


def assert_chain_valid(geometry, forest, chain, x):
    """The chain re-checked link by link, without the search's bookkeeping."""
    trees = TreeSet.of(forest)
    checker = geometry.checker()
    assert geometry.admits(x)[chain[0].funnel]
    state = x
    for k, link in enumerate(chain):
        f = geometry.library.funnels[link.funnel]
        if k:
            assert geometry.composable[chain[k - 1].funnel, link.funnel]
        # Placed at the state (slice inlet): its start is the state's position and heading.
        start = link.placement.to_world(f.x0[0])
        np.testing.assert_allclose(start[:2], state[:2], atol=1e-9)
        assert abs(math.remainder(start[2] - state[2], 2 * math.pi)) < 1e-9
        assert checker.check([PlacedFunnel(link.funnel, link.placement)], trees)[0].clear
        assert sampled_clear(geometry, link, forest)
        state = link.placement.to_world(f.x0[-1])
    assert outlet_beyond_goal(geometry, chain[-1], forest)
    assert validate_chain(geometry, forest, chain, x).ok


def test_an_open_corridor_is_traversable_and_its_chain_checks_out(geometry, search, lib):
    trees = [square(-7.0, 15.0, 1.0), square(6.5, 27.0, 1.2), square(-6.0, 33.0, 0.8)]
    forest = corridor(trees)
    x = start_state(lib)
    result = search.search(forest, x)
    assert result.traversable and not result.bound_hit
    assert_chain_valid(geometry, forest, result.chain, x)


def test_a_wall_of_trees_across_the_width_is_not_traversable(search, lib):
    result = search.search(corridor(tree_wall(22.0)), start_state(lib))
    assert not result.traversable and result.chain == ()
    assert not result.bound_hit and result.merged == 0  # exhausted: the verdict is exact


def test_a_gap_in_the_wall_is_found_and_flown_through(geometry, search, lib):
    forest = corridor(tree_wall(22.0, gap=(2.5, 6.5)))
    x = start_state(lib)
    result = search.search(forest, x)
    assert result.traversable
    assert_chain_valid(geometry, forest, result.chain, x)
    # It passes through the gap: where the chain crosses y = 22, x is in it.
    crossing = [link.placement.to_world(f.x0)[:, :2] for link in result.chain
                for f in [geometry.library.funnels[link.funnel]]]
    path = np.concatenate(crossing)
    at = np.argmin(np.abs(path[:, 1] - 22.0))
    assert 2.5 < path[at, 0] < 6.5


def test_the_node_budget_is_reported_as_a_bound_hit(search, lib):
    result = search.search(corridor(tree_wall(35.0)), start_state(lib), SearchBound(nodes=2))
    assert not result.traversable and result.bound_hit and result.expanded == 2


def brute_force(geometry, forest, x, depth) -> bool:
    """Every composable sequence of at most ``depth`` funnels, placed one by one
    from the state at the end of the previous one (:meth:`FunnelGeometry.place`),
    each funnel checked alone; any whose funnels are all clear and whose last
    outlet is beyond the goal."""
    checker = geometry.checker()
    trees = TreeSet.of(forest)
    funnels = geometry.library.funnels
    for length in range(1, depth + 1):
        for seq in composable_sequences(geometry.library, length):
            if not geometry.admits(x)[seq[0]]:
                continue
            state, links = x, []
            for f in seq:
                placement = geometry.place(f, state)
                if not checker.check([PlacedFunnel(f, placement)], trees)[0].clear:
                    break
                links.append((f, placement))
                state = placement.to_world(funnels[f].x0[-1])
            else:
                f, placement = links[-1]
                R = placement.to_world_rotation
                W = R @ outlet_shadow(geometry)[f] @ R.T
                if state[1] - math.sqrt(W[1, 1]) >= forest.goal:
                    return True
    return False


def test_the_search_agrees_with_brute_force_on_a_tiny_library(geometry, search, lib):
    x = start_state(lib)
    verdicts = []
    for seed in range(10):
        rng = np.random.default_rng(seed)
        trees = [square(rng.uniform(-9, 9), rng.uniform(6, 30), rng.uniform(0.4, 1.2))
                 for _ in range(int(rng.integers(6, 16)))]
        forest = corridor(trees, goal=28.0)
        expected = brute_force(geometry, forest, x, depth=3)
        exhaustive = search.search(forest, x, UNPRUNED)
        pruned = search.search(forest, x, dataclasses.replace(SearchBound(), depth=3))
        assert exhaustive.traversable == expected, seed
        assert pruned.traversable == expected, seed
        verdicts.append(expected)
    assert any(verdicts) and not all(verdicts)  # both answers were asked for


def test_chains_are_as_short_as_the_goal_allows(search, lib):
    """Depth 2 cannot reach a goal three funnels away; depth 3 can."""
    x = start_state(lib)
    forest = corridor([], goal=28.0)
    assert not search.search(forest, x, dataclasses.replace(UNPRUNED, depth=2)).traversable
    assert search.search(forest, x, UNPRUNED).traversable


def test_capacity_is_at_least_the_funnel_planners_success(lib, geometry, search):
    """If the planner reached the goal on a forest, a chain exists there."""
    from funnelkit.config.flight import ForestSettings, settings_from_config_text
    from funnelkit.online.experiment.runner import simulate_flight
    from funnelkit.online.world.forest import generate_forest

    _, flight = settings_from_config_text(lib.config_yaml)
    flight = dataclasses.replace(flight, max_time_s=6.0)
    settings = ForestSettings(corridor_width_m=16.0, length_m=45.0, density_per_m2=0.03,
                              clear_zone_m=6.0)
    x = start_state(lib)
    reached = 0
    for seed in range(6):
        forest = generate_forest(settings, seed)
        log, error = simulate_flight(lib, forest, flight, "funnel", "random", seed, geometry)
        assert error is None
        if log.outcome == "goal":
            reached += 1
            assert search.search(forest, x).traversable, seed
    assert reached  # the property was put to the test at least once


def test_a_library_whose_funnels_do_not_compose_has_chains_of_one(lib):
    lonely = dataclasses.replace(lib, composable=np.zeros_like(lib.composable))
    geometry = FunnelGeometry(lonely)
    x = start_state(lonely)
    search = ChainSearch(geometry)
    assert search.search(corridor([], goal=8.0), x).traversable
    far = search.search(corridor([], goal=28.0), x)
    assert not far.traversable and not far.bound_hit and far.deepest == 1


def test_the_start_edge_and_walls_count(search, lib):
    """A corridor narrower than the funnels' swept width holds no chain."""
    x = start_state(lib)
    assert not search.search(corridor([], width=0.2), x).traversable
    assert search.search(corridor([]), x).traversable


@pytest.mark.parametrize("name", ["quad2d", "quad3d"])
def test_shipped_libraries_of_other_models_search_and_recheck(name):
    """quad2d: a projection inlet, so every start is offset (c*); quad3d: 3-D,
    successors turned by their predecessor's nominal yaw change (shift-xyz-yaw)."""
    from funnelkit.config.flight import settings_from_config_text
    from funnelkit.library.io import read_library
    from funnelkit.library.shipped import resolve_library
    from funnelkit.models import MODELS
    from funnelkit.online.world.forest3d import generate_any_forest

    library = read_library(resolve_library(name))
    geometry = FunnelGeometry(library)
    search = ChainSearch(geometry)
    settings, _ = settings_from_config_text(library.config_yaml)
    x = start_state(library)
    found = 0
    for seed in range(3):
        forest = generate_any_forest(settings, seed, MODELS[library.model].progress_axis)
        result = search.search(forest, x)
        if result.traversable:
            found += 1
            assert validate_chain(geometry, forest, result.chain, x).ok
    assert found
