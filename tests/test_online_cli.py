"""``funnelkit forest`` and ``funnelkit fly`` end to end: outputs, exit codes,
bad input as one line, a crash that still leaves its metrics, and no CasADi or
cvxpy on the online side."""

from __future__ import annotations

import csv
import json
import subprocess
import sys
from pathlib import Path

import h5py
import numpy as np
import pytest
from cli_helpers import assert_one_line_error, funnelkit
from conftest_online import write_synthetic

ROOT = Path(__file__).resolve().parents[1]
SHORT = """
forest: {length_m: 30.0, corridor_width_m: 20.0, density_per_m2: 0.006, clear_zone_m: 10.0}
flight: {max_time_s: 6.0}
"""
METRIC_KEYS = {
    "outcome",
    "planner",
    "wind",
    "seed",
    "forest",
    "library_sha256",
    "sim_time_s",
    "distance_m",
    "min_clearance_m",
    "funnel_exits",
    "replans",
    "plan_time_ms",
    "funnels_flown",
}


@pytest.fixture(scope="module")
def library(tmp_path_factory):
    path = tmp_path_factory.mktemp("lib") / "synthetic.h5"
    write_synthetic(path, config_yaml=SHORT)
    return path


def test_forest_command_writes_what_fly_flies(library, tmp_path):
    forest = tmp_path / "seed3.json"
    result = funnelkit("forest", "seed3", "-o", forest, "--library", library)
    assert result.returncode == 0, result.stderr
    data = json.loads(forest.read_text())
    assert data["format"] == "funnelkit.forest" and data["goal_y"] == 30.0
    runs = []
    for spec in ("seed3", forest):
        out = tmp_path / f"run-{len(runs)}"
        result = funnelkit(
            "fly",
            "--library",
            library,
            "--forest",
            spec,
            "--wind",
            "random",
            "--seed",
            "5",
            "--out",
            out,
        )
        assert result.returncode == 0, result.stderr + result.stdout
        runs.append(out)
    a, b = (json.loads((r / "metrics.json").read_text()) for r in runs)
    assert a["outcome"] == "goal" and a["funnels_flown"] == b["funnels_flown"]
    assert (
        a["sim_time_s"] == b["sim_time_s"]
        and a["forest"] == "seed3"
        and b["forest"] == "seed3.json"
    )
    assert (runs[0] / "flight.csv").read_text() == (runs[1] / "flight.csv").read_text()


def test_fly_writes_metrics_csv_and_picture(library, tmp_path):
    out = tmp_path / "run"
    result = funnelkit(
        "fly",
        "--library",
        library,
        "--forest",
        "seed1",
        "--wind",
        "right",
        "--seed",
        "2",
        "--out",
        out,
    )
    assert result.returncode == 0, result.stderr
    assert "goal" in result.stdout
    metrics = json.loads((out / "metrics.json").read_text())
    assert METRIC_KEYS <= set(metrics)
    assert metrics["outcome"] == "goal" and metrics["planner"] == "funnel"
    assert metrics["wind"] == "right" and metrics["seed"] == 2 and metrics["forest"] == "seed1"
    assert metrics["funnel_exits"] == 0 and metrics["replans"] >= 1
    assert set(metrics["plan_time_ms"]) == {"median", "p99", "max"}
    assert len(metrics["library_sha256"]) == 64
    with open(out / "flight.csv") as handle:
        rows = list(csv.DictReader(handle))
    assert {
        "t",
        "x",
        "y",
        "psi",
        "psidot",
        "u",
        "v",
        "wind_x",
        "wind_y",
        "funnel",
        "placement_x",
        "placement_y",
        "placement_psi",
        "V_over_rho",
    } <= set(rows[0])
    assert max(float(r["V_over_rho"]) for r in rows) <= 1.0
    assert (out / "flight.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_exit_codes_for_timeout_and_no_safe_plan(library, tmp_path):
    slow = tmp_path / "slow.yaml"
    slow.write_text(SHORT.replace("max_time_s: 6.0", "max_time_s: 0.3"))
    result = funnelkit(
        "fly", "--library", library, "--config", slow, "--out", tmp_path / "t", "--no-plot"
    )
    assert result.returncode == 5, result.stderr
    assert json.loads((tmp_path / "t" / "metrics.json").read_text())["outcome"] == "timeout"
    wall = tmp_path / "wall.json"
    wall.write_text(
        json.dumps(
            {
                "format": "funnelkit.forest",
                "format_version": 1,
                "goal_y": 30.0,
                "bounds": [-10, 10, 0, 30],
                "obstacles": [{"vertices": [[-50, 4], [50, 4], [50, 5], [-50, 5]]}],
            }
        )
    )
    result = funnelkit(
        "fly",
        "--library",
        library,
        "--forest",
        wall,
        "--out",
        tmp_path / "w",
        "--planner",
        "nominal",
        "--no-plot",
    )
    assert result.returncode == 4, result.stderr
    assert json.loads((tmp_path / "w" / "metrics.json").read_text())["outcome"] == "no_safe_plan"


def _copy_with(library, tmp_path, name, edit):
    path = tmp_path / name
    path.write_bytes(Path(library).read_bytes())
    with h5py.File(path, "a") as h5:
        edit(h5)
    return path


def test_bad_libraries_are_one_line_errors(library, tmp_path):
    not_hdf5 = tmp_path / "text.h5"
    not_hdf5.write_text("hello")
    other = tmp_path / "other.h5"
    with h5py.File(other, "w") as h5:
        h5.attrs["format"] = "something"
    truncated = tmp_path / "truncated.h5"
    truncated.write_bytes(Path(library).read_bytes()[:2000])

    def version(h5):
        h5.attrs["format_version"] = 7

    def drop(h5):
        del h5["funnels/straight/rho"]

    def unverify(h5):
        h5["funnels/left20"].attrs["verified"] = False

    cases = [
        (tmp_path / "absent.h5", "no such file"),
        (not_hdf5, "not an HDF5 file"),
        (other, "not a funnelkit library"),
        (truncated, "truncated"),
        (_copy_with(library, tmp_path, "v7.h5", version), "format_version 7"),
        (_copy_with(library, tmp_path, "drop.h5", drop), "rho"),
    ]
    for path, words in cases:
        assert_one_line_error(
            funnelkit("fly", "--library", path, "--out", tmp_path / "x"), 2, words
        )
    unverified = _copy_with(library, tmp_path, "unverified.h5", unverify)
    assert_one_line_error(
        funnelkit("fly", "--library", unverified, "--out", tmp_path / "u"),
        2,
        "left20",
        "--allow-unverified",
    )
    result = funnelkit(
        "fly", "--library", unverified, "--allow-unverified", "--out", tmp_path / "u", "--no-plot"
    )
    assert result.returncode == 0, result.stderr
    metrics = json.loads((tmp_path / "u" / "metrics.json").read_text())
    assert metrics["unverified_funnels"] == ["left20"]


def test_bad_forests_and_options_are_one_line_errors(library, tmp_path):
    def forest(name, obstacles, **extra):
        data = {
            "format": "funnelkit.forest",
            "format_version": 1,
            "goal_y": 30.0,
            "bounds": [-10, 10, 0, 30],
            "obstacles": obstacles,
            **extra,
        }
        path = tmp_path / name
        path.write_text(json.dumps(data))
        return path

    broken = tmp_path / "broken.json"
    broken.write_text("{not json")
    nan = tmp_path / "nan.json"
    nan.write_text(
        forest("n0.json", [{"vertices": [[0, 0], [1, 0], [0, 1]]}])
        .read_text()
        .replace("[0, 1]]", "[0, NaN]]")
    )
    cases = [
        (broken, "malformed JSON"),
        (
            forest("concave.json", [{"vertices": [[0, 0], [2, 0], [0.5, 0.5], [0, 2]]}]),
            "not convex",
        ),
        (forest("cw.json", [{"vertices": [[0, 0], [0, 1], [1, 0]]}]), "clockwise"),
        (nan, "not a number"),
        ("seedX", "--forest"),
    ]
    for spec, words in cases:
        assert_one_line_error(
            funnelkit("fly", "--library", library, "--forest", spec, "--out", tmp_path / "x"),
            2,
            words,
        )
    for option, value in (("--wind", "storm"), ("--planner", "greedy"), ("--objective", "speed")):
        assert_one_line_error(
            funnelkit("fly", "--library", library, option, value, "--out", tmp_path / "x"),
            2,
            option,
        )
    assert_one_line_error(funnelkit("forest", "forty-two", "-o", tmp_path / "f.json"), 2, "seedN")


def test_a_crash_mid_flight_still_writes_metrics(library, tmp_path, monkeypatch):
    from typer.testing import CliRunner

    import funnelkit.cli.online  # noqa: F401  (registers the commands)
    from funnelkit.cli.common import app
    from funnelkit.online.simulation.simulate import Flight

    calls = {"n": 0}
    rk4 = Flight._rk4

    def failing(self, *args):
        calls["n"] += 1
        if calls["n"] > 300:
            raise FloatingPointError("the plant diverged")
        return rk4(self, *args)

    monkeypatch.setattr(Flight, "_rk4", failing)
    out = tmp_path / "crash"
    result = CliRunner().invoke(app, ["fly", "--library", str(library), "--out", str(out)])
    assert result.exit_code == 3
    assert "diverged" in result.output and "metrics" in result.output
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["outcome"] == "error" and "diverged" in metrics["error"]
    assert 0.2 < metrics["sim_time_s"] < 0.4 and metrics["funnels_flown"]
    assert (out / "flight.csv").exists()


def test_each_outcome_has_its_exit_code(library, tmp_path, monkeypatch):
    from typer.testing import CliRunner

    import funnelkit.cli.online  # noqa: F401
    from funnelkit.cli.common import app
    from funnelkit.online.simulation.simulate import Flight

    run = Flight.run
    for outcome, code in (
        ("goal", 0),
        ("collision", 1),
        ("left_forest", 1),
        ("no_safe_plan", 4),
        ("timeout", 5),
    ):

        def fixed(self, outcome=outcome):
            log = run(self)
            log.outcome = outcome
            return log

        monkeypatch.setattr(Flight, "run", fixed)
        out = tmp_path / outcome
        result = CliRunner().invoke(
            app, ["fly", "--library", str(library), "--out", str(out), "--no-plot"]
        )
        assert result.exit_code == code, result.output
        assert json.loads((out / "metrics.json").read_text())["outcome"] == outcome


def test_a_forest_file_s_bounds_are_walls_and_leaving_is_exit_code_1(library, tmp_path):
    """A corridor 8 cm wide: the baseline's nominal path clears the walls, the
    plane drifts across one (left_forest, exit 1); the funnel planner finds no
    funnel that fits (exit 4)."""
    forest = tmp_path / "narrow.json"
    forest.write_text(json.dumps({"format": "funnelkit.forest", "format_version": 1,
                                  "goal_y": 30.0, "bounds": [-0.04, 0.04, 0.0, 30.0],
                                  "obstacles": []}))
    runs = {}
    for planner in ("nominal", "funnel"):
        out = tmp_path / planner
        result = funnelkit("fly", "--library", library, "--forest", forest, "--planner", planner,
                           "--wind", "right", "--seed", "1", "--out", out)
        runs[planner] = (result, json.loads((out / "metrics.json").read_text()))
    result, metrics = runs["nominal"]
    assert result.returncode == 1, result.stderr + result.stdout
    assert metrics["outcome"] == "left_forest" and metrics["min_wall_clearance_m"] <= 0.0
    assert "left_forest" in result.stdout
    assert (tmp_path / "nominal" / "flight.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    result, metrics = runs["funnel"]
    assert result.returncode == 4 and metrics["outcome"] == "no_safe_plan"


def test_the_online_side_imports_neither_casadi_nor_cvxpy(library, tmp_path):
    script = f"""
import sys
from funnelkit.cli import main
sys.argv = ["funnelkit", "fly", "--library", {str(library)!r}, "--out", {str(tmp_path / "imp")!r},
            "--wind", "adversarial"]
try:
    main()
except SystemExit as exc:
    assert exc.code == 0, exc.code
import funnelkit.online.planning.collision  # noqa
import funnelkit.online.planning.planner  # noqa
import funnelkit.online.planning.nominal  # noqa
import funnelkit.online.simulation.simulate  # noqa
import funnelkit.online.simulation.report  # noqa
import funnelkit.plots.flight  # noqa
bad = sorted(m for m in sys.modules if m.split(".")[0] in ("casadi", "cvxpy", "clarabel")
             or m.startswith("funnelkit.offline"))
print("BAD", bad)
"""
    result = subprocess.run(
        [sys.executable, "-c", script], cwd=ROOT, capture_output=True, text=True, timeout=300
    )
    assert result.returncode == 0, result.stderr
    assert "BAD []" in result.stdout, result.stdout


def test_numpy_is_all_the_plan_needs(library):
    """The planner's inputs are the library file only (no offline imports)."""
    from funnelkit.library.io import read_library
    from funnelkit.online.planning.collision import CollisionChecker, TreeSet
    from funnelkit.online.planning.funnels import FunnelGeometry
    from funnelkit.online.planning.planner import FunnelPlanner
    from funnelkit.online.world.forest import Forest

    lib = read_library(library)
    geometry = FunnelGeometry(lib)
    plan = (
        FunnelPlanner(geometry, CollisionChecker(geometry.sections))
        .replan(np.array([0.0, 0.0, np.pi / 2, 0.0]), TreeSet.of(Forest(30.0, (-9, 9, 0, 30), ())))
        .plan
    )
    assert plan is not None
