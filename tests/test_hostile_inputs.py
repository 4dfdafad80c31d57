"""Hostile forests, configs and options: refused at the door (exit 2, one line that
names the key or option, no traceback), before any work, leaving every file as
it was.

Classes covered: forest files with values of the wrong type, out of range or
inconsistent (a goal behind the start, a start outside the walls, keys outside
the schema) and any JSON at all in place of a value; ``flight:`` and
``forest:`` sections that ``build`` must refuse exactly when ``fly`` would;
YAML alias bombs, recursive aliases and deep nesting (refused before they are
expanded, never quoted); the documented limits (trees, vertices, density,
flights, integration steps, samples, jobs); negative seeds; usage errors; and
internal errors (their own exit code, one line, the traceback with --debug).
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import pytest
from hostile_helpers import (
    TINY_YAML,
    assert_refused,
    run_cli,
    snapshot,
    write_tiny_library,
)
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from funnelkit.cli.common import EXIT_BROKEN_PIPE
from funnelkit.cli.offline import EXIT_ESCAPES
from funnelkit.config.build import parse_config
from funnelkit.config.flight import FlightSettings, ForestSettings, settings_from_config_text
from funnelkit.core.errors import (
    EXIT_INPUT,
    EXIT_INTERNAL,
    EXIT_NUMERICAL,
    ConfigError,
    LibraryFormatError,
)
from funnelkit.online.simulation.report import EXIT_CODES
from funnelkit.online.world.forestio import forest_from_dict

ROOT = Path(__file__).resolve().parents[1]
SMALL = (ROOT / "configs" / "small.yaml").read_text()
HOSTILE = settings(max_examples=40, deadline=None,
                   suppress_health_check=[HealthCheck.function_scoped_fixture])
SQUARE = [[-1.0, 9.0], [1.0, 9.0], [1.0, 11.0], [-1.0, 11.0]]


def forest_dict(**change):
    data = {"format": "funnelkit.forest", "format_version": 1, "goal_y": 30.0,
            "bounds": [-10.0, 10.0, 0.0, 30.0], "obstacles": [{"vertices": SQUARE}]}
    data.update(change)
    return data


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    path = tmp_path_factory.mktemp("tiny") / "tiny.h5"
    write_tiny_library(path)
    return path


def billion_laughs(levels: int = 9) -> str:
    lines = ['l0: &l0 ["lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol"]']
    lines += [f"l{i}: &l{i} [" + ", ".join([f"*l{i - 1}"] * 9) + "]" for i in range(1, levels)]
    return "\n".join(lines) + "\n"


# -- forests --------------------------------------------------------------------------
TEXT = st.text(max_size=8)
JSON = st.recursive(st.none() | st.booleans() | st.integers() | st.floats(allow_nan=False)
                    | TEXT, lambda inner: st.lists(inner, max_size=4)
                    | st.dictionaries(TEXT, inner, max_size=3), max_leaves=12)
NOT_NUMBER = st.one_of(st.none(), st.booleans(), TEXT, st.lists(st.integers(), max_size=2))
HOSTILE_FORESTS = st.one_of(
    st.tuples(st.just("goal_y"), st.one_of(NOT_NUMBER, st.floats(max_value=0.0),
                                           st.floats(min_value=1.01e6, allow_infinity=False))),
    st.tuples(st.just("bounds"), st.one_of(
        NOT_NUMBER, st.lists(st.floats(-50, 50), max_size=3),
        st.tuples(st.floats(0.0, 50), st.floats(0.0, 60), st.just(0.0), st.just(30.0)).map(list),
        st.tuples(st.floats(-50, 0), st.floats(-60, 0.0), st.just(0.0), st.just(30.0)).map(list),
        st.just([-10.0, 10.0, 30.0, 0.0]), st.just([True, 10, 0, 30]))),
    st.tuples(st.just("format_version"), st.sampled_from([True, 1.0, "1", 2, None])),
    st.tuples(st.just("obstacles"), st.one_of(
        NOT_NUMBER.filter(lambda v: not isinstance(v, list) or v),
        st.just([{"vertices": SQUARE, "radius": 1}]),
        st.just([{"vertices": [[0, 0], [1, True], [0, 1]]}]),
        st.just([{"vertices": [[0, 0], [1, 0, 0], [0, 1]]}]),
        st.just([{"vertices": [[0, 0], [1e7, 0], [0, 1]]}]),
        st.just([{"vertices": [[math.cos(2 * math.pi * k / 65), math.sin(2 * math.pi * k / 65)]
                               for k in range(65)]}]))),
)


@HOSTILE
@given(change=HOSTILE_FORESTS)
def test_a_hostile_forest_value_is_refused_naming_its_key(change):
    key, value = change
    with pytest.raises(LibraryFormatError) as info:
        forest_from_dict(forest_dict(**{key: value}), "f.json")
    message = str(info.value)
    assert "\n" not in message and len(message) < 400, message
    assert key in message or (key == "obstacles" and "obstacles[0]" in message), message


@HOSTILE
@given(key=st.sampled_from(["goal_y", "bounds", "obstacles", "format_version", "extra"]),
       value=JSON)
def test_any_json_in_place_of_a_forest_value_loads_or_is_a_one_line_refusal(key, value):
    try:
        forest_from_dict(forest_dict(**{key: value}), "f.json")
    except LibraryFormatError as exc:
        assert "\n" not in str(exc) and len(str(exc)) < 400
    else:
        assert key != "extra"  # a key outside the schema is never accepted


def test_a_goal_behind_the_start_is_refused_by_fly_and_nothing_is_written(tiny, tmp_path, capsys):
    forest = tmp_path / "behind.json"
    forest.write_text(json.dumps(forest_dict(goal_y=-5.0)))
    before = snapshot(tmp_path)
    code, _, err = run_cli(capsys, "fly", "--library", tiny, "--forest", forest,
                           "--out", tmp_path / "run")
    assert_refused(code, err, 2, "goal_y", "ahead of the start")
    assert snapshot(tmp_path) == before


def test_forest_files_nested_too_deeply_or_too_large(tmp_path, monkeypatch):
    from funnelkit.online.world import forestio

    deep = tmp_path / "deep.json"
    deep.write_text("[" * 100_000 + "]" * 100_000)
    with pytest.raises(LibraryFormatError, match="malformed JSON"):
        forestio.load_forest(deep)
    monkeypatch.setattr(forestio, "MAX_TREES", 3)
    many = forest_dict(obstacles=[{"vertices": [[x + p[0], p[1]] for p in SQUARE]}
                                  for x in range(0, 40, 10)])
    with pytest.raises(LibraryFormatError, match="limit is 3"):
        forest_from_dict(many, "many.json")
    monkeypatch.setattr(forestio, "MAX_FOREST_BYTES", 100)
    path = tmp_path / "big.json"
    path.write_text(json.dumps(forest_dict()))
    with pytest.raises(LibraryFormatError, match="limit of 100 bytes"):
        forestio.load_forest(path)


# -- configs: build refuses what fly would refuse ----------------------------------------
VALUE = st.one_of(st.none(), st.booleans(), st.integers(-10, 10**7), TEXT,
                  st.floats(allow_nan=True, allow_infinity=True),
                  st.lists(st.integers(-2, 70), max_size=3), st.sampled_from(
                      ["progress", "margin", "outlet", "nominal", "prune", "qp"]))
FLIGHT_KEYS = [f for f in FlightSettings.__dataclass_fields__] + ["bogus"]
FOREST_KEYS = [f for f in ForestSettings.__dataclass_fields__] + ["bogus"]


def _yaml_value(value):
    return json.dumps(value) if not (isinstance(value, float) and not math.isfinite(value)) \
        else {math.inf: ".inf", -math.inf: "-.inf"}.get(value, ".nan")


@HOSTILE
@given(section=st.sampled_from(["flight", "forest"]), data=st.data())
def test_build_accepts_a_flight_or_forest_section_exactly_when_fly_does(section, data):
    keys = FLIGHT_KEYS if section == "flight" else FOREST_KEYS
    values = data.draw(st.dictionaries(st.sampled_from(keys), VALUE, min_size=1, max_size=3))
    body = ", ".join(f"{k}: {_yaml_value(v)}" for k, v in values.items())
    text = SMALL + f"{section}: {{{body}}}\n"
    try:
        settings_from_config_text(text)
    except ConfigError as exc:
        fly_error = exc
    else:
        fly_error = None
    try:
        parse_config(text)
    except ConfigError as exc:
        assert fly_error is not None, f"build refused what fly accepts: {exc}"
        assert exc.key.startswith(f"{section}.") and "\n" not in str(exc), str(exc)
    else:
        assert fly_error is None, f"build accepted what fly refuses: {fly_error}"


def test_build_refuses_a_bad_flight_section_before_any_work(tmp_path, capsys):
    config = tmp_path / "c.yaml"
    config.write_text(SMALL + "flight: {horizon: two}\n")
    before = snapshot(tmp_path)
    code, _, err = run_cli(capsys, "build", config, "-o", tmp_path / "x.h5")
    assert_refused(code, err, 2, "flight.horizon")
    assert snapshot(tmp_path) == before


# -- YAML that expands ---------------------------------------------------------------
BOMBS = {
    "billion laughs": billion_laughs() + "model: *l8\n",
    "laughs as an unknown key's value": SMALL + billion_laughs(),
    "recursive alias": SMALL + "flight: &f {horizon: *f}\n",
    "deep nesting": "model: " + "[" * 50_000 + "]" * 50_000 + "\n",
}


@pytest.mark.parametrize("text", list(BOMBS.values()), ids=list(BOMBS))
def test_yaml_bombs_are_refused_before_expansion_and_never_quoted(tmp_path, capsys, text):
    config = tmp_path / "bomb.yaml"
    config.write_text(text)
    lib = tmp_path / "lib.h5"
    write_tiny_library(lib)
    before = snapshot(tmp_path)
    for command in (["build", config, "-o", tmp_path / "x.h5"],
                    ["fly", "--library", lib, "--config", config, "--out", tmp_path / "run"],
                    ["forest", "seed1", "--config", config, "-o", tmp_path / "f.json",
                     "--library", lib]):
        code, _, err = run_cli(capsys, *command)
        line = assert_refused(code, err, 2, "bomb.yaml")
        assert "lol" not in line and len(line) < 300, line
    assert snapshot(tmp_path) == before


def test_a_huge_wrong_value_is_not_printed_in_full(tmp_path, capsys):
    config = tmp_path / "c.yaml"
    config.write_text(SMALL + "controller: {gamma: [" + ", ".join(["12345"] * 5000) + "]}\n")
    code, _, err = run_cli(capsys, "build", config, "-o", tmp_path / "x.h5")
    line = assert_refused(code, err, 2, "controller.gamma")
    assert len(line) < 300, line


# -- limits, seeds, usage ------------------------------------------------------------------
@pytest.mark.parametrize("args, words", [
    (["evaluate", "--density", "1e6"], ["--density", "200,000"]),
    (["evaluate", "--density", "0.01", "--forests", "1000000"], ["--forests"]),
    (["evaluate", "--density", "0.01", "--jobs", "1000"], ["--jobs"]),
    (["evaluate", "--density", "0.01", "--seed", "-3"], ["--seed"]),
    (["fly", "--seed", "-1"], ["--seed"]),
    (["fly", "--forest", "seed99999999999999999999999"], ["--forest"]),
    (["verify", "{lib}", "--seed", "-1"], ["--seed"]),
    (["verify", "{lib}", "--samples", "10000000"], ["--samples"]),
    (["build", "{config}", "--jobs", "100000"], ["--jobs"]),
    (["fly", "--bogus"], ["--bogus"]),
    (["fly", "--wind", "storm"], ["--wind"]),
])
def test_options_beyond_the_limits_are_one_line_and_leave_no_trace(tiny, tmp_path, capsys, args,
                                                                   words):
    values = {"lib": tiny, "config": ROOT / "configs" / "small.yaml"}
    args = [a.format(**values) for a in args]
    if args[0] in ("evaluate", "fly"):
        args += ["--library", str(tiny), "-o" if args[0] == "evaluate" else "--out",
                 str(tmp_path / "out")]
    code, _, err = run_cli(capsys, *args)
    assert_refused(code, err, 2, *words)
    assert snapshot(tmp_path) == {}  # no folder, no lock file


@pytest.mark.parametrize("section, words", [
    ("forest: {density_per_m2: 500.0}", ["forest.density_per_m2", "200,000"]),
    ("forest: {vertices: [4, 65]}", ["forest.vertices", "64"]),
    ("forest: {length_m: 1.0e9}", ["forest.length_m"]),
    ("flight: {max_time_s: 100000.0}", ["flight.max_time_s", "1,000,000"]),
])
def test_config_sections_beyond_the_limits(tmp_path, capsys, section, words):
    config = tmp_path / "c.yaml"
    config.write_text(SMALL + section + "\n")
    before = snapshot(tmp_path)
    code, _, err = run_cli(capsys, "build", config, "-o", tmp_path / "x.h5")
    assert_refused(code, err, 2, *words)
    assert snapshot(tmp_path) == before


def test_usage_errors_in_a_real_process_are_one_line(tmp_path):
    result = subprocess.run([sys.executable, "-m", "funnelkit", "verify", "x.h5", "--samples",
                             "0"], capture_output=True, text=True, cwd=tmp_path, timeout=120)
    assert_refused(result.returncode, result.stderr, 2, "--samples")


@pytest.mark.parametrize("args", [("--help",), ("build", "--help")])
def test_help_into_a_closed_pipe_is_quiet(args):
    """``funnelkit build --help | head -1``: the reader is gone before the help is
    written; no traceback, the shell's broken-pipe status."""
    process = subprocess.Popen([sys.executable, "-m", "funnelkit", *args], stdout=subprocess.PIPE,
                               stderr=subprocess.PIPE)
    process.stdout.close()
    stderr = process.stderr.read().decode()
    assert process.wait(timeout=120) == 141, stderr
    assert stderr == ""


# -- internal errors ------------------------------------------------------------------------
def test_an_internal_error_has_its_own_code_one_line_and_a_debug_traceback(tiny, tmp_path,
                                                                          capsys, monkeypatch):
    from funnelkit.online.simulation import simulate

    def broken(self, *args, **kwargs):
        raise TypeError("a bug in the flight")

    monkeypatch.setattr(simulate.Flight, "__init__", broken)
    args = ["fly", "--library", tiny, "--out", tmp_path / "run", "--no-plot"]
    code, _, err = run_cli(capsys, *args)
    line = assert_refused(code, err, EXIT_INTERNAL, "internal error", "a bug in the flight",
                          "--debug")
    # 70 is the number ``fly --help`` documents; it must differ from every code an
    # outcome or another refusal exits with, or a script could not tell them apart.
    other_codes = {*EXIT_CODES.values(), EXIT_INPUT, EXIT_NUMERICAL, EXIT_ESCAPES, EXIT_BROKEN_PIPE}
    assert code == 70 and code not in other_codes and "Traceback" not in line
    code, _, err = run_cli(capsys, "--debug", *args)
    assert code == EXIT_INTERNAL and "Traceback" in err and "a bug in the flight" in err
    assert not (tmp_path / "run").exists()


def test_the_fixtures_themselves_are_valid():
    parse_config(SMALL + TINY_YAML)
    assert len(forest_from_dict(forest_dict(), "f.json")) == 1


# -- the records an evaluation resumes from, and scenario files ------------------------------
@pytest.mark.parametrize("name, text, words", [
    ("results.csv", None, ["results.csv", "not a results file"]),
    ("results.csv", "library,density\nx,1\n", ["results.csv", "columns"]),
    ("run.json", "[" * 100_000 + "]" * 100_000, ["run.json"]),
    ("run.json", json.dumps({"format": "funnelkit.evaluation", "seed": 0, "libraries": [1]}),
     ["run.json", "libraries"]),
])
def test_hostile_evaluation_records_are_refused_on_resume(tiny, tmp_path, capsys, name, text,
                                                         words):
    from funnelkit.online.experiment.runner import RESULT_COLUMNS

    out = tmp_path / "eval"
    out.mkdir()
    if text is None:  # a field beyond the csv module's limit
        text = ",".join(RESULT_COLUMNS) + "\n" + "x" * 200_000 + "\n"
    (out / name).write_text(text)
    before = snapshot(tmp_path)
    code, _, err = run_cli(capsys, "evaluate", "--library", tiny, "--forests", "1", "--density",
                           "0.01", "--planner", "funnel", "--jobs", "1", "--resume", "-o", out)
    assert_refused(code, err, 2, *words)
    assert snapshot(tmp_path) == before


@pytest.mark.parametrize("flight, words", [
    ({"label": "a", "planner": "funnel", "wind": "zero", "seed": -1}, ["seed"]),
    ({"label": "a", "planner": "funnel", "wind": "zero", "seed": True}, ["seed"]),
    ({"label": "a", "planner": "rrt", "wind": "zero"}, ["planner"]),
    ({"label": "a", "planner": "funnel"}, ["flights[0]"]),
])
def test_hostile_scenario_flights_are_refused(tiny, tmp_path, capsys, flight, words):
    scenarios = tmp_path / "scenarios"
    scenarios.mkdir()
    for name in ("fig4", "fig5"):
        (scenarios / f"{name}.json").write_text(json.dumps(forest_dict(
            scenario={"title": name, "flights": [flight]})))
    before = snapshot(tmp_path)
    code, _, err = run_cli(capsys, "figures", "--library", tiny, "--scenarios", scenarios,
                           "-o", tmp_path / "figs")
    assert_refused(code, err, 2, "fig4.json", *words)
    assert snapshot(tmp_path) == before


def test_scenario_flight_settings_are_validated_like_a_config(tiny, tmp_path):
    from funnelkit.online.experiment.scenario import scenario_settings

    with pytest.raises(ConfigError, match="flight.horizon"):
        scenario_settings(FlightSettings(), {"horizon": "two"})
    with pytest.raises(ConfigError, match="flight.max_time_s"):
        scenario_settings(FlightSettings(), {"max_time_s": 1e9})


@settings(max_examples=30, deadline=None)
@given(width=st.floats(0.5, 2e6), length=st.floats(0.5, 2e6), radius=st.floats(1e-4, 3.0),
       density=st.floats(0.0, 0.05), seed=st.integers(0, 2**32))
def test_a_forest_the_settings_accept_is_a_forest_file_fly_accepts(width, length, radius,
                                                                   density, seed):
    """``forest seedN -o F`` never writes what ``fly --forest F`` refuses."""
    from funnelkit.config.flight import parse_forest_settings
    from funnelkit.online.world.forest import generate_forest
    from funnelkit.online.world.forestio import forest_to_dict

    if density * width * length > 2_000:
        density = 2_000 / (width * length)  # keep the example quick
    section = {"corridor_width_m": width, "length_m": length, "clear_zone_m": 0.1 * length,
               "tree_radius_m": [radius, radius], "density_per_m2": density}
    try:
        forest_settings = parse_forest_settings(section)
    except ConfigError as exc:
        assert exc.key.startswith("forest.")
        return
    forest = generate_forest(forest_settings, seed)
    again = forest_from_dict(json.loads(json.dumps(forest_to_dict(forest))), "f.json")
    assert len(again) == len(forest)


def test_a_bug_mid_flight_is_exit_70_with_its_metrics_and_a_numerical_one_exit_3(
        tiny, tmp_path, capsys, monkeypatch):
    from funnelkit.online.simulation.simulate import Flight

    rk4 = Flight._rk4
    for error, code, words in ((TypeError("a bug in the plant"), EXIT_INTERNAL,
                                ["internal error", "a bug in the plant", "--debug"]),
                               (FloatingPointError("overflow"), 3, ["overflow"])):
        calls = {"n": 0}

        def failing(self, *args, error=error, calls=calls):
            calls["n"] += 1
            if calls["n"] > 50:
                raise error
            return rk4(self, *args)

        monkeypatch.setattr(Flight, "_rk4", failing)
        out = tmp_path / type(error).__name__
        result, _, err = run_cli(capsys, "fly", "--library", tiny, "--out", out, "--no-plot")
        assert_refused(result, err, code, "metrics", *words)
        assert json.loads((out / "metrics.json").read_text())["outcome"] == "error"


@pytest.mark.parametrize("extra, keys", [
    ("1: 2\nfoo: 3\n", ("1", "foo")), ("flight: {1: 2, x: 3}\n", ("flight.1", "flight.x")),
    ("null: 1\n", ("None",)), ("forest: {[1, 2]: 3}\n", ("<yaml>",)),
])
def test_keys_that_are_not_text_are_refused_not_crashes(extra, keys):
    with pytest.raises(ConfigError) as info:
        parse_config(SMALL + extra)
    assert info.value.key in keys and "\n" not in str(info.value)
