"""The paper's Figures 4 and 5, checked by what the flights do (not by pixels):
which side of the marked tree, which route each planner takes, which flights
stay safe; and ``funnelkit figures`` writes the three PNGs."""

from __future__ import annotations

from pathlib import Path

import pytest
from typer.testing import CliRunner

from funnelkit.cli import evaluate, offline, online  # noqa: F401  (register the commands)
from funnelkit.cli.common import app
from funnelkit.config.flight import FlightSettings
from funnelkit.core.errors import ConfigError, LibraryFormatError
from funnelkit.online.experiment.scenario import load_scenario, scenario_settings
from funnelkit.online.world.forestio import load_forest
from funnelkit.plots.paper import make_figures

ROOT = Path(__file__).resolve().parents[1]
LIBRARY = ROOT / "libraries" / "plane2d.h5"
SCENARIOS = ROOT / "configs" / "scenarios"
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    out = tmp_path_factory.mktemp("figures")
    return make_figures(out, LIBRARY, SCENARIOS)


def test_figures_are_written(report):
    assert [p.name for p in report.paths] == ["fig3.png", "fig4.png", "fig5.png"]
    for path in report.paths:
        assert path.read_bytes()[:8] == PNG_MAGIC


def test_fig4_cross_wind_sends_the_plane_round_the_marked_tree_on_opposite_sides(report):
    """Right-biased wind: the plane passes right (+x, downwind) of the marked tree;
    left-biased: left.  (The gentle controller lets the plane drift downwind, and
    each funnel is placed at the actual pose, so the downwind side is cheaper.)"""
    facts = report.facts["fig4"]
    right, left = facts["wind right"], facts["wind left"]
    assert right.outcome == left.outcome == "goal"
    (offset_right,), (offset_left,) = right.marked_offsets, left.marked_offsets
    assert offset_left < 0.0 < offset_right
    for f in (right, left):
        assert all(f.certified) and f.funnel_exits == 0 and f.min_clearance_m > 0.0


def test_fig5_funnel_planner_threads_the_gap_and_the_baseline_banks_around(report):
    facts = report.facts["fig5"]
    for label in ("funnel planner, random wind", "funnel planner, adversarial wind"):
        f = facts[label]
        assert f.between_marked, label
        assert f.outcome == "goal" and all(f.certified) and f.funnel_exits == 0, label
        assert f.funnels[:2] == ("straight",) * 2, f.funnels  # straight at the gap
    for label in ("nominal baseline, random wind", "nominal baseline, adversarial wind"):
        f = facts[label]
        assert not f.between_marked, label
        assert f.funnels[0] != "straight", f.funnels  # it banks at once


def test_fig5_baseline_flies_uncertified_funnels_under_the_adversarial_wind(report):
    """Under random wind the baseline gets round; under the adversarial wind its
    choice takes it through a funnel the checker does not certify clear.  (With
    the tight library the plane's own spread is small enough that it gets through;
    a collision rate needs the larger disturbance set of issue 8.)"""
    facts = report.facts["fig5"]
    calm = facts["nominal baseline, random wind"]
    assert calm.outcome == "goal"
    windy = facts["nominal baseline, adversarial wind"]
    assert not all(windy.certified)
    assert windy.min_clearance_m < min(
        facts[label].min_clearance_m
        for label in ("funnel planner, random wind", "funnel planner, adversarial wind")
    )


def test_every_scenario_flight_stays_inside_the_walls(report):
    """The scenario files' bounds are walls: no flight reaches one."""
    for name, facts in report.facts.items():
        for label, f in facts.items():
            assert f.outcome != "left_forest" and f.min_wall_clearance_m > 0.0, (name, label)


def test_scenario_files_are_forests_and_overrides_are_checked():
    for name in ("fig4", "fig5"):
        forest = load_forest(SCENARIOS / f"{name}.json")
        scenario = load_scenario(SCENARIOS / f"{name}.json")
        assert len(forest) == len(scenario.forest) and scenario.marked
    settings = scenario_settings(FlightSettings(), {"look_ahead": "nominal"})
    assert settings.look_ahead == "nominal"
    with pytest.raises(ConfigError, match="unknown keys"):
        scenario_settings(FlightSettings(), {"lookahead": "nominal"})


def test_bad_scenario_folder_is_one_line_error(tmp_path):
    with pytest.raises(LibraryFormatError, match="no such scenario file"):
        load_scenario(tmp_path / "fig4.json")
    result = CliRunner().invoke(app, ["figures", "--library", str(LIBRARY), "--scenarios",
                                      str(tmp_path), "-o", str(tmp_path / "out")])
    assert result.exit_code == 2
    lines = [line for line in result.stderr.strip().splitlines() if line.strip()]
    assert len(lines) == 1 and "no such scenario file" in lines[0]
