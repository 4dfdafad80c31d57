"""The funnel planner takes a gap many times wider than the plane's spread
(issue 8: it used to refuse to start), with the shipped library."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from funnelkit.config.flight import FlightSettings
from funnelkit.library.io import read_library
from funnelkit.online.planning.collision import CollisionChecker, TreeSet
from funnelkit.online.planning.funnels import FunnelGeometry
from funnelkit.online.planning.planner import FunnelPlanner
from funnelkit.online.simulation.simulate import START_STATE, Flight
from funnelkit.online.world.forest import Forest

SHIPPED = Path(__file__).resolve().parents[1] / "libraries" / "plane2d.h5"
GAP = 4.5  # m, centred on the start's heading
ROW_Y = 20.0  # m


def tree_row(gap: float) -> list[np.ndarray]:
    """Squares 1.5 m wide with 0.3 m slits (narrower than any funnel), across the
    corridor, except one gap of ``gap`` metres straight ahead."""
    trees, x = [], -15.0
    while x < 15.0:
        left, right = x, x + 1.5
        if right > -gap / 2 and left < gap / 2:  # keep the gap open
            x = gap / 2
            continue
        trees.append(np.array([[left, ROW_Y], [right, ROW_Y], [right, ROW_Y + 1.5],
                               [left, ROW_Y + 1.5]]))
        x = right + 0.3
    return trees


@pytest.fixture(scope="module")
def shipped():
    if not SHIPPED.exists():
        pytest.skip("the shipped library is not built")
    return read_library(SHIPPED)


def test_a_wide_gap_ahead_gives_a_guaranteed_plan_at_the_start(shipped):
    forest = Forest(45.0, (-15.0, 15.0, 0.0, 45.0), tree_row(GAP))
    geometry = FunnelGeometry(shipped)
    sections = geometry.sections
    planner = FunnelPlanner(geometry, CollisionChecker(sections), preview=1)
    result = planner.replan(np.array(START_STATE), TreeSet.of(forest))
    assert result.plan is not None and result.plan.guaranteed
    # The reachable spread is far smaller than the gap: every outlet's position
    # offset is below GAP / 3 on each side.
    assert np.all(sections.outlet_shift < GAP / 3)


@pytest.mark.parametrize("wind", ["random", "adversarial", "right"])
def test_the_plane_flies_through_the_gap(shipped, wind):
    forest = Forest(45.0, (-15.0, 15.0, 0.0, 45.0), tree_row(GAP))
    log = Flight(shipped, forest, FlightSettings(), "funnel", wind, 3).run()
    assert log.outcome == "goal" and log.funnel_exits == 0 and log.min_clearance > 0.0
    rows = np.array([r[1:3] for r in log.rows])
    at_row = rows[np.argmin(np.abs(rows[:, 1] - ROW_Y))]
    assert abs(at_row[0]) < GAP / 2  # through the gap, not round the row


def test_the_log_counts_guaranteed_plans(shipped):
    empty = Forest(45.0, (-15.0, 15.0, 0.0, 45.0), [])
    log = Flight(shipped, empty, FlightSettings(), "funnel", "random", 1).run()
    assert log.outcome == "goal" and log.replans > 0
    assert log.plans_guaranteed == log.replans  # nothing in the way: every plan is
    crowded = Flight(shipped, Forest(45.0, (-15.0, 15.0, 0.0, 45.0), tree_row(GAP)),
                     FlightSettings(), "nominal", "random", 1).run()
    assert crowded.plans_guaranteed == 0  # the baseline never claims one


def test_no_looking_again_for_a_guarantee_the_planner_never_gives(shipped):
    """With look_ahead nominal no plan is guaranteed, so a clear full-depth plan
    is already the best: the flight does not keep replanning for more."""
    empty = Forest(45.0, (-15.0, 15.0, 0.0, 45.0), [])
    settings = FlightSettings(look_ahead="nominal")
    log = Flight(shipped, empty, settings, "funnel", "random", 1).run()
    assert log.outcome == "goal" and log.plans_guaranteed == 0 and log.improvements == 0
    assert log.replans <= 6  # one per funnel flown (about 4.5 s of 1 s funnels), not every 0.1 s
