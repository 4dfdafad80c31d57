"""``funnelkit capacity`` end to end: one forest, seeded forests paired with an
evaluation's flights, and hostile input as one line with exit 2."""

from __future__ import annotations

import csv
import json

import pytest
from cli_helpers import assert_one_line_error, funnelkit
from conftest_online import write_synthetic

from funnelkit.online.world.forestio import save_forest

SHORT = """
forest: {length_m: 30.0, corridor_width_m: 16.0, density_per_m2: 0.01, clear_zone_m: 6.0}
flight: {max_time_s: 5.0}
"""


@pytest.fixture(scope="module")
def library(tmp_path_factory):
    path = tmp_path_factory.mktemp("lib") / "tiny.h5"
    write_synthetic(path, config_yaml=SHORT)
    return path


@pytest.fixture(scope="module")
def wall_forest(tmp_path_factory):
    """Trees across the whole width at y = 18: no chain gets through."""
    import numpy as np

    from funnelkit.online.world.forest import Forest

    trees = tuple(np.array([[c - 0.6, 17.4], [c + 0.6, 17.4], [c + 0.6, 18.6], [c - 0.6, 18.6]])
                  for c in np.arange(-8.0, 8.01, 1.0))
    path = tmp_path_factory.mktemp("forest") / "wall.json"
    save_forest(Forest(30.0, (-8.0, 8.0, 0.0, 40.0), trees), path)
    return path


def test_one_forest_prints_the_verdict_and_writes_capacity_json(library, wall_forest, tmp_path):
    result = funnelkit("capacity", library, "--forest", "seed1", "--out", tmp_path / "open")
    assert result.returncode == 0, result.stderr
    assert "traversable: a chain of" in result.stdout
    record = json.loads((tmp_path / "open" / "capacity.json").read_text())
    assert record["traversable"] is True and record["bound_hit"] is False
    assert record["chain_valid"] is True and record["chain"]
    assert {"funnel", "turn_rad", "start", "position"} <= set(record["chain"][0])
    assert {"expanded", "checked", "merged", "deepest"} <= set(record["statistics"])
    result = funnelkit("capacity", library, "--forest", wall_forest, "--out", tmp_path / "wall")
    assert result.returncode == 0, result.stderr
    assert "not traversable" in result.stdout and "search exhausted" in result.stdout
    record = json.loads((tmp_path / "wall" / "capacity.json").read_text())
    assert record["traversable"] is False and record["chain"] == []


def test_seeded_forests_pair_with_an_evaluation_of_the_same_seed(library, tmp_path):
    evaluation = tmp_path / "eval"
    flown = funnelkit("evaluate", "--library", library, "--density", "0.01,0.04",
                      "--forests", "2", "--wind", "zero", "-j", "1", "-o", evaluation,
                      "--no-plot")
    assert flown.returncode == 0, flown.stderr
    out = tmp_path / "cap"
    result = funnelkit("capacity", library, "--density", "0.01", "--density", "0.04",
                       "--forests", "2", "--wind", "zero", "--evaluation", evaluation,
                       "--out", out)
    assert result.returncode == 0, result.stderr
    assert "funnel: goal" in result.stdout
    with open(out / "capacity.csv") as fh:
        mine = {(float(r["density"]), int(r["forest"])): r for r in csv.DictReader(fh)}
    with open(evaluation / "results.csv") as fh:
        flights = list(csv.DictReader(fh))
    assert len(mine) == 4 and len(flights) == 8
    for row in flights:  # the same forests
        assert mine[(float(row["density"]), int(row["forest"]))]["forest_seed"] == \
            row["forest_seed"]
        if row["planner"] == "funnel" and row["outcome"] == "goal":
            assert mine[(float(row["density"]), int(row["forest"]))]["traversable"] == "True"
    summary = json.loads((out / "capacity.json").read_text())["summary"]
    assert [s["density"] for s in summary] == [0.01, 0.04]
    assert all("funnel_goal_rate" in s and "nominal_goal_rate" in s for s in summary)
    assert (out / "capacity_vs_density.png").read_bytes()[:4] == b"\x89PNG"


@pytest.mark.parametrize("args, words", [
    ((), ["--forest", "--density"]),
    (("--forest", "seed1", "--density", "0.01"), ["not both"]),
    (("--density", "lots"), ["--density"]),
    (("--density", "-0.1"), ["--density"]),
    (("--density", "inf"), ["--density"]),
    (("--forest", "seed1", "--cell-m", "nan"), ["--cell-m"]),
    (("--forest", "seed1", "--cell-deg", "-2"), ["--cell-deg"]),
    (("--forest", "seed1", "--nodes", "0"), ["--nodes"]),
    (("--forest", "woods.txt"), ["--forest"]),
    (("--forest", "seed1", "--evaluation", "."), ["--evaluation"]),
    (("--density", "0.01", "--forests", "1", "--evaluation", "no-such-folder"),
     ["--evaluation"]),
])
def test_hostile_input_is_one_line_and_exit_2(library, args, words):
    assert_one_line_error(funnelkit("capacity", library, *args), 2, *words)


def test_a_missing_library_and_a_foreign_output_folder_are_refused(library, tmp_path):
    assert_one_line_error(funnelkit("capacity", tmp_path / "none.h5", "--forest", "seed1"), 2)
    (tmp_path / "notes.txt").write_text("mine")
    assert_one_line_error(funnelkit("capacity", library, "--forest", "seed1", "--out", tmp_path),
                          2, "capacity folder")
