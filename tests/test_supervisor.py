"""One Algorithm-1 supervisor: ``funnelkit fly`` and ``funnelkit.api.Supervisor``
make the same decisions.

A seeded flight of the shipped plane2d library records, at every control step,
the state, the time, the trees sensed so far and the supervisor's decision.
The same states and sensed trees (as polygons, with the forest's walls and
start edge as the API takes them) are then given to the API's Supervisor, whose
decisions must equal the flight's: action, status, the funnels of the plan and
their placements, exactly.  The flights are chosen so that every kind of
decision is met (new trees that force a replan, a truncation to the current
funnel, a better plan, a new plan at a funnel's end, a stop).
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

import funnelkit
from funnelkit.config.flight import settings_from_config_text
from funnelkit.online.simulation.simulate import Flight
from funnelkit.online.supervisor import ACTIONS, STATUSES
from funnelkit.online.world.forest import generate_forest

ROOT = Path(__file__).resolve().parents[1]
#: Short forests and a short sensor range, so that trees appear while flying.
FOREST = dict(density_per_m2=0.05, length_m=30.0)
SENSOR_RANGE_M = 8.0
#: (forest seed, wind seed): a stop after a truncation and an improvement, and a
#: goal reached through replans and new plans at funnels' ends.
FLIGHTS = ((2002, 9), (2003, 10))


@pytest.fixture(scope="module")
def library():
    return funnelkit.load(ROOT / "libraries" / "plane2d.h5")


def fly_recorded(library, forest_seed: int, wind_seed: int):
    """A flight as ``fly`` makes it, with every decision and what it was made from."""
    forest_settings, settings = settings_from_config_text(library.data.config_yaml)
    forest = generate_forest(dataclasses.replace(forest_settings, **FOREST), forest_seed,
                             library.model.progress_axis)
    settings = dataclasses.replace(settings, sensor_range_m=SENSOR_RANGE_M)
    flight = Flight(library.data, forest, settings, "funnel", "random", wind_seed,
                    geometry=library.geometry)
    record = []
    flight.on_decision = lambda x, t, known, d: record.append((x.copy(), t, known.copy(), d))
    log = flight.run()
    return forest, log, record


@pytest.fixture(scope="module")
def flights(library):
    return {seeds: fly_recorded(library, *seeds) for seeds in FLIGHTS}


def replay(library, forest, record):
    """The recorded states and sensed trees, given to the API's Supervisor."""
    supervisor = funnelkit.Supervisor(library)
    walls = forest.lateral_bounds()
    start_edge = forest.progress_bounds()[0]
    answers = []
    for k, (x, t, known, _) in enumerate(record):
        obstacles = [forest.obstacles[i] for i in known]
        if k == 0:
            answers.append(supervisor.start(x, obstacles, walls, start_edge, t))
        else:
            answers.append(supervisor.update(x, t, obstacles, walls, start_edge))
    return answers


@pytest.mark.parametrize("seeds", FLIGHTS)
def test_the_api_makes_the_flights_decisions(library, flights, seeds):
    forest, log, record = flights[seeds]
    answers = replay(library, forest, record)
    assert len(answers) == len(record) > 100
    for (_, t, _, flown), api in zip(record, answers):
        assert (api.action, api.status) == (flown.action, flown.status), t
        assert [(f.index, f.placement) for f in api.funnels] == \
            [(s.funnel, s.placement) for s in flown.steps], t
        assert api.entered_at == flown.t_start
        assert len(api.replan_seconds) == len(flown.replans)
    # The flight's log counts what the decisions say.
    assert log.replans == sum(len(d.replans) for *_, d in record)
    assert log.fallbacks == sum(d.action == "fallback" for *_, d in record)
    assert log.improvements == sum(d.action == "improve" for *_, d in record)
    assert [library.names[s.funnel] for *_, d in record for s in d.entered] == \
        log.funnels_flown


def test_the_flights_meet_every_kind_of_decision(flights):
    actions, statuses = set(), set()
    for _, _, record in flights.values():
        actions |= {d.action for *_, d in record}
        statuses |= {d.status for *_, d in record}
    assert actions <= set(ACTIONS) and statuses <= set(STATUSES)
    assert {"start", "keep", "replan", "truncate", "improve", "next_plan", "stop"} <= actions
    assert {"guaranteed", "first_funnel_only", "no_safe_plan"} <= statuses


def test_a_stopped_decision_has_no_funnel_and_update_refuses_to_go_on(library):
    supervisor = funnelkit.Supervisor(library)
    state = np.array([0.0, 0.0, 0.0, 0.0])  # heading +x: in no funnel's inlet
    decision = supervisor.start(state, [], (-15.0, 15.0), 0.0)
    assert (decision.action, decision.status, decision.first) == ("stop", "no_safe_plan", None)
    with pytest.raises(funnelkit.ArgumentError):
        supervisor.update(state, 0.01, [], (-15.0, 15.0), 0.0)


def test_time_may_not_run_backwards(library):
    supervisor = funnelkit.Supervisor(library)
    start = np.array([0.0, 0.0, np.pi / 2, 0.0])
    decision = supervisor.start(start, [], (-15.0, 15.0), 0.0, t=1.0)
    assert decision.status == "guaranteed" and decision.entered_at == 1.0
    assert decision.funnel_time(1.25) == 0.25
    with pytest.raises(funnelkit.ArgumentError):
        supervisor.update(start, 0.5, [], (-15.0, 15.0), 0.0)
