"""The forest is a closed box (issue 16): its start edge, the lower bound on the
model's progress axis, is a wall.  A flight starts on it and ends
``left_forest`` behind it; a plan whose funnels (or nominal path) go behind it
is not safe; a plan that merely starts on it keeps its margin and its rank."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from conftest_online import PLANE_HEADING

from funnelkit.online.planning.collision import CollisionChecker, PlacedFunnel, TreeSet
from funnelkit.online.planning.nominal import NominalPlanner
from funnelkit.online.planning.placement import place
from funnelkit.online.world.forest import Forest

#: The corridor of the tests: walls far to the sides, the start edge at y = 0.
BOX = (-50.0, 50.0, 0.0, 100.0)


def without_start_edge(trees: TreeSet) -> TreeSet:
    return dataclasses.replace(trees, start_edge=np.zeros((0, 3)))


def test_the_start_edge_is_the_lower_bound_on_the_progress_axis():
    plane = Forest(100.0, (-5.0, 5.0, -2.0, 100.0), ())
    np.testing.assert_array_equal(plane.start_edge, [[0.0, 1.0, -2.0]])
    quad = Forest(100.0, (-3.0, 100.0, -5.0, 5.0), (), progress_axis=0)
    np.testing.assert_array_equal(quad.start_edge, [[1.0, 0.0, -3.0]])
    assert TreeSet.of(plane).start_edge is plane.start_edge
    assert TreeSet.of(plane, []).near((0.0, 0.0), 1.0).start_edge is plane.start_edge


def test_a_funnel_that_goes_back_behind_the_start_edge_is_not_clear(lib, sections):
    checker = CollisionChecker(sections)
    funnel = lib.funnels[0]
    back = place(funnel.x0[0], (0.0, 3.0, -math.pi / 2), lib.placement, PLANE_HEADING)
    trees = TreeSet.of(Forest(100.0, BOX, ()))
    result = checker.check([PlacedFunnel(0, back)], trees)[0]
    assert not result.clear and result.wall == len(trees.walls)  # the start edge's row
    assert checker.check([PlacedFunnel(0, back)], without_start_edge(trees))[0].clear
    qp = CollisionChecker(sections, mode="qp").check([PlacedFunnel(0, back)], trees)[0]
    assert not qp.clear


def test_a_funnel_that_starts_on_the_start_edge_keeps_its_margin(lib, sections):
    """The first section reaches behind the start by its half-width: allowed, and
    the start edge never lowers a margin (so plans rank as before)."""
    checker = CollisionChecker(sections)
    assert 0.0 < checker.start_overhang < 1.0
    trees = TreeSet.of(Forest(100.0, (-3.0, 3.0, 0.0, 100.0), ()))
    for f, funnel in enumerate(lib.funnels):
        start = place(funnel.x0[0], (0.0, 0.0, math.pi / 2), lib.placement, PLANE_HEADING)
        on, off = (checker.check([PlacedFunnel(f, start)], t, margin_cap=9.0)[0]
                   for t in (trees, without_start_edge(trees)))
        assert on.clear == off.clear and on.margin == off.margin, lib.names[f]


def test_the_baseline_refuses_a_path_behind_the_start_edge_and_ranks_as_before(geometry):
    baseline = NominalPlanner(geometry, clearance_cap=5.0)
    trees = TreeSet.of(Forest(100.0, (-2.0, 3.0, 0.0, 100.0), ()))
    back = baseline.clearance(0, math.pi, (0.0, 0.0), (0.0, 3.0), trees)
    assert back == 0.0
    assert baseline.clearance(0, math.pi, (0.0, 0.0), (0.0, 3.0), without_start_edge(trees)) > 0
    forward = [baseline.clearance(0, 0.0, (0.0, 0.0), (0.0, 0.0), t)
               for t in (trees, without_start_edge(trees))]
    assert forward[0] == forward[1] > 0.0


def test_a_flight_ends_left_forest_behind_the_start_edge_not_on_it(lib):
    from funnelkit.config.flight import FlightSettings
    from funnelkit.online.simulation.simulate import Flight

    flight = Flight(lib, Forest(100.0, BOX, ()), FlightSettings(), "nominal")
    on, behind = np.array([0.0, 0.0, math.pi / 2, 0.0]), np.array([0.0, -1e-9, -math.pi / 2, 0.0])
    assert flight._judge(on, 0.1, []) is None  # a flight starts on the edge
    assert flight._judge(behind, 0.1, []) == "left_forest"
    assert flight.log.min_wall_clearance == 50.0  # the side walls' clearance, as before


def test_a_forest_file_whose_start_edge_is_ahead_of_the_start_is_refused():
    from funnelkit.core.errors import LibraryFormatError
    from funnelkit.online.world.forestio import forest_from_dict

    data = {"format": "funnelkit.forest", "format_version": 1, "goal_y": 40.0,
            "bounds": [-6.0, 9.0, 0.5, 40.0], "obstacles": []}
    with pytest.raises(LibraryFormatError, match="ymin <= 0"):
        forest_from_dict(data, "f.json")
    forest_from_dict({**data, "bounds": [-6.0, 9.0, 0.0, 40.0]}, "f.json")
    forest_from_dict({**data, "bounds": [-6.0, 9.0, -3.0, 40.0]}, "f.json")
