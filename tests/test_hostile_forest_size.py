"""Bounded work in a large forest: the sensor and the flight's clearance check
ask the forest's grid (:mod:`funnelkit.online.world.spatial`) for the trees near
the plane, so 100,000 trees off the path change nothing in a flight, not its
log and not the number of trees it examines; and the batched polygon check
that makes loading such a forest cheap agrees with the one-by-one check.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hostile_helpers import TINY_YAML, write_tiny_library
from hypothesis import given, settings
from hypothesis import strategies as st

from funnelkit.config.flight import settings_from_config_text
from funnelkit.library.io import read_library
from funnelkit.online.world.forest import Forest, generate_forest
from funnelkit.online.world.geometry import PolygonError, validate_polygon, validate_polygons
from funnelkit.online.world.spatial import TreeGrid

COORD = st.floats(-200.0, 200.0)
RADIUS = st.floats(0.01, 30.0)


@settings(max_examples=60, deadline=None)
@given(discs=st.lists(st.tuples(COORD, COORD, RADIUS), max_size=60),
       position=st.tuples(st.floats(-400, 400), st.floats(-400, 400)),
       radius=st.one_of(st.floats(0.0, 500.0), st.just(math.inf)))
def test_the_grid_finds_exactly_the_discs_within_reach(discs, position, radius):
    centers = np.array([d[:2] for d in discs], dtype=float).reshape(-1, 2)
    radii = np.array([d[2] for d in discs], dtype=float)
    grid = TreeGrid.build(centers, radii)
    gap = np.hypot(*(centers - np.asarray(position)).T) - radii
    np.testing.assert_array_equal(grid.within(np.asarray(position), radius),
                                  np.flatnonzero(gap <= radius))
    bound = grid.nearest_bound(np.asarray(position))
    if len(radii):  # the far side of some tree's disc: a bound on the nearest tree's distance
        assert bound >= gap.min() - 1e-9 and np.any(np.isclose(bound, gap + 2 * radii))
    else:
        assert bound == math.inf


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    path = tmp_path_factory.mktemp("tiny") / "tiny.h5"
    write_tiny_library(path)
    return read_library(path)


def _with_far_trees(forest: Forest, count: int) -> Forest:
    """``forest`` and ``count`` hexagons far to the side (x from 200 to 2,000 m)."""
    rng = np.random.default_rng(5)
    centres = np.stack([rng.uniform(200.0, 2000.0, count),
                        rng.uniform(0.0, forest.bounds[3], count)], axis=1)
    angle = np.linspace(0.0, 2.0 * np.pi, 6, endpoint=False)
    hexagon = 0.8 * np.stack([np.cos(angle), np.sin(angle)], axis=1)
    return Forest(forest.goal_y, forest.bounds,
                  tuple(forest.obstacles) + tuple(c + hexagon for c in centres))


def _counted_flight(library, forest, monkeypatch):
    from funnelkit.online.simulation import simulate
    from funnelkit.online.world import sensing

    calls = {"distance": 0, "sees": 0}
    distance, sees = simulate.distance_to_polygon, sensing.sees_along

    def counted_distance(*args):
        calls["distance"] += 1
        return distance(*args)

    def counted_sees(*args):
        calls["sees"] += 1
        return sees(*args)

    monkeypatch.setattr(simulate, "distance_to_polygon", counted_distance)
    monkeypatch.setattr(sensing, "sees_along", counted_sees)
    _, flight_settings = settings_from_config_text(TINY_YAML)
    log = simulate.Flight(library, forest, flight_settings, "funnel", "random", 3).run()
    monkeypatch.undo()
    return log, calls


def test_a_hundred_thousand_trees_off_the_path_change_nothing_in_a_flight(tiny, monkeypatch):
    forest_settings, _ = settings_from_config_text(TINY_YAML)
    near = generate_forest(forest_settings, 11)
    assert len(near) >= 2
    far = _with_far_trees(near, 100_000)
    log_near, calls_near = _counted_flight(tiny, near, monkeypatch)
    log_far, calls_far = _counted_flight(tiny, far, monkeypatch)
    assert calls_far == calls_near  # the trees examined do not grow with the forest
    assert calls_near["distance"] > 0 and calls_near["sees"] > 0
    assert log_near.outcome == log_far.outcome
    assert log_far.rows == log_near.rows and log_far.min_clearance == log_near.min_clearance
    np.testing.assert_array_equal(log_far.known, log_near.known)


VERTEX = st.tuples(st.floats(-50, 50), st.floats(-50, 50))


@settings(max_examples=80, deadline=None)
@given(polygons=st.lists(st.lists(VERTEX, min_size=1, max_size=7), min_size=1, max_size=8),
       regular=st.lists(st.integers(3, 9), max_size=4))
def test_the_batched_polygon_check_agrees_with_the_single_one(polygons, regular):
    for k in regular:  # some valid polygons too: random points are rarely convex
        angle = 2.0 * np.pi * np.arange(k) / k
        polygons.append(np.stack([np.cos(angle), np.sin(angle)], axis=1).tolist())
    expected = None
    for i, vertices in enumerate(polygons):
        try:
            validate_polygon(vertices)
        except PolygonError as exc:
            expected = (i, exc.reason)
            break
    try:
        checked = validate_polygons(polygons)
    except PolygonError as exc:
        assert (exc.index, exc.reason) == expected
    else:
        assert expected is None
        assert all(np.array_equal(a, np.asarray(b, dtype=float)) for a, b in zip(checked, polygons))


@settings(max_examples=60, deadline=None)
@given(k=st.integers(3, 12), radius=st.floats(1e-3, 20.0),
       offset=st.tuples(st.floats(-1e6, 1e6), st.floats(-1e6, 1e6)),
       flip=st.booleans())
def test_a_tree_is_valid_wherever_it_stands(k, radius, offset, flip):
    """The verdict does not depend on the tree's position: a small tree 1,000 km away is
    as valid as at the origin (generated forests reach 10^6 m), and a clockwise one is
    refused everywhere."""
    angle = 2.0 * np.pi * np.arange(k) / k
    polygon = radius * np.stack([np.cos(angle), np.sin(angle)], axis=1)
    if flip:
        polygon = polygon[::-1]
    for where in (polygon, polygon + np.asarray(offset)):
        if flip:
            with pytest.raises(PolygonError, match="clockwise"):
                validate_polygons([where])
        else:
            validate_polygons([where])
