"""Text that reads as something it is not (issue 16): a YAML key given twice,
and numbers written with digits that are not ASCII.  Each is refused at the
door: exit 2, one line that names the key (with both lines) or the option, no
traceback, no file changed."""

from __future__ import annotations

from pathlib import Path

import pytest
from hostile_helpers import TINY_YAML, assert_refused, run_cli, snapshot, write_tiny_library

from funnelkit.config.yamltext import load_yaml
from funnelkit.core.errors import ConfigError

ROOT = Path(__file__).resolve().parents[1]
SMALL = (ROOT / "configs" / "small.yaml").read_text()


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    path = tmp_path_factory.mktemp("tiny") / "tiny.h5"
    write_tiny_library(path)
    return path


# -- duplicate YAML keys ----------------------------------------------------------------------
def _with_second_samples(text: str) -> str:
    """small.yaml with ``samples:`` given again, after the first, in trajectories:."""
    return text.replace("  samples: 11\n", "  samples: 11\n  R: 0.1\n  samples: 40\n")


def _line_of(text: str, fragment: str, nth: int = 1) -> int:
    lines = [k + 1 for k, line in enumerate(text.splitlines()) if fragment in line]
    return lines[nth - 1]


def test_build_refuses_a_key_given_twice_naming_it_and_both_lines(tmp_path, capsys):
    text = _with_second_samples(SMALL)
    config = tmp_path / "twice.yaml"
    config.write_text(text)
    before = snapshot(tmp_path)
    code, _, err = run_cli(capsys, "build", config, "-o", tmp_path / "x.h5")
    first, second = _line_of(text, "samples:", 1), _line_of(text, "samples:", 2)
    assert_refused(code, err, 2, "twice.yaml", "'samples'", f"lines {first} and {second}")
    assert snapshot(tmp_path) == before


@pytest.mark.parametrize("text, key", [
    ("a: 1\nb: 2\na: 3\n", "'a'"),                        # top level
    ("a: 1\n'a': 2\n", "'a'"),                             # quoting does not make it another key
    ("1: x\n0x1: y\n", "1"),                               # nor does writing the number otherwise
    ("f: {horizon: 2, horizon: 3}\n", "'horizon'"),         # flow style
    ("l: [{k: 1, k: 2}]\n", "'k'"),                         # inside a list
    ("b: &b {x: 1}\nd: {<<: *b, <<: *b}\n", "'<<'"),         # merged twice
])
def test_every_mapping_refuses_a_duplicate_key(text, key):
    with pytest.raises(ConfigError, match="appears twice") as info:
        load_yaml(text, "t.yaml")
    assert f"key {key} appears twice" in str(info.value)


def test_a_merged_key_may_still_be_overridden():
    assert load_yaml("b: &b {x: 1, y: 2}\nd: {<<: *b, x: 3}\n", "t.yaml")["d"] == {"x": 3, "y": 2}


def test_alias_bombs_are_still_refused_before_expansion():
    levels = ["l0: &l0 [lol, lol, lol, lol, lol, lol, lol, lol, lol]"]
    for k in range(1, 9):
        levels.append(f"l{k}: &l{k} [" + ", ".join([f"*l{k - 1}"] * 9) + "]")
    text = "\n".join(levels) + "\nm: *l8\n"
    with pytest.raises(ConfigError, match="expands"):
        load_yaml(text, "bomb.yaml")


@pytest.mark.parametrize("section", ["forest", "flight"])
def test_fly_and_forest_refuse_a_duplicate_key_in_a_config(tiny, tmp_path, capsys, section):
    config = tmp_path / "c.yaml"
    key = "density_per_m2: 0.02" if section == "forest" else "max_time_s: 4.0"
    text = TINY_YAML.replace(key, f"{key}, {key}")
    assert text != TINY_YAML
    config.write_text(text)
    before = snapshot(tmp_path)
    for command in (["fly", "--library", tiny, "--config", config, "--out", tmp_path / "run"],
                    ["forest", "seed1", "--library", tiny, "--config", config,
                     "-o", tmp_path / "f.json"]):
        code, _, err = run_cli(capsys, *command)
        assert_refused(code, err, 2, "c.yaml", key.split(":")[0], "appears twice")
    assert snapshot(tmp_path) == before


def test_a_duplicate_key_in_the_config_stored_in_a_library_is_refused(tmp_path, capsys):
    import hashlib

    import h5py

    lib = tmp_path / "dup.h5"
    write_tiny_library(lib)  # writing refuses such a config; a tampered file holds it
    text = TINY_YAML + "flight: {horizon: 2}\n"
    with h5py.File(lib, "r+") as h5:
        h5.attrs["config_yaml"] = text
        h5.attrs["config_sha256"] = hashlib.sha256(text.encode()).hexdigest()
    before = snapshot(tmp_path)
    code, _, err = run_cli(capsys, "fly", "--library", lib, "--out", tmp_path / "run")
    assert_refused(code, err, 2, "'flight'", "appears twice")
    assert snapshot(tmp_path) == before


def test_the_shipped_configs_have_no_duplicate_keys():
    for path in sorted((ROOT / "configs").glob("*.yaml")):
        load_yaml(path.read_text(), str(path))


# -- numbers in ASCII digits only ---------------------------------------------------------------
ARABIC_12, FULL_WIDTH_12 = "\u0661\u0662", "\uff11\uff12"  # what int() reads as 12


@pytest.mark.parametrize("args, option", [
    (["fly", "--forest", f"seed{ARABIC_12}"], "--forest"),
    (["fly", "--forest", f"seed{FULL_WIDTH_12}"], "--forest"),
    (["fly", "--seed", ARABIC_12], "--seed"),
    (["fly", "--seed", "1_2"], "--seed"),
    (["forest", f"seed{ARABIC_12}", "-o", "{tmp}/f.json"], "SPEC"),
    (["evaluate", "--density", "\u0660.\u0660\u0662"], "--density"),
    (["evaluate", "--density", "0.01,0.0\uff12"], "--density"),
    (["evaluate", "--density", "0.01", "--forests", FULL_WIDTH_12], "--forests"),
    (["evaluate", "--density", "0.01", "--seed", ARABIC_12], "--seed"),
    (["evaluate", "--density", "0.01", "--jobs", "\u0662"], "--jobs"),
    (["verify", "{lib}", "--samples", ARABIC_12], "--samples"),
    (["verify", "{lib}", "--seed", FULL_WIDTH_12], "--seed"),
    (["build", "{config}", "--jobs", "\u0662"], "--jobs"),
])
def test_numbers_in_other_digits_are_refused_naming_the_option(tiny, tmp_path, capsys, args,
                                                               option):
    values = {"lib": tiny, "config": ROOT / "configs" / "small.yaml", "tmp": tmp_path}
    args = [a.format(**values) for a in args]
    if args[0] in ("evaluate", "fly", "forest"):
        args += ["--library", str(tiny)]
    if args[0] in ("evaluate", "fly"):
        args += ["-o" if args[0] == "evaluate" else "--out", str(tmp_path / "out")]
    if args[0] == "build":
        args += ["-o", str(tmp_path / "x.h5")]
    code, _, err = run_cli(capsys, *args)
    assert_refused(code, err, 2, option)
    assert snapshot(tmp_path) == {}


def test_a_config_number_in_other_digits_is_refused(tmp_path, capsys):
    config = tmp_path / "c.yaml"
    config.write_text(SMALL.replace("samples: 11", "samples: \u0661\u0661"))
    code, _, err = run_cli(capsys, "build", config, "-o", tmp_path / "x.h5")
    assert_refused(code, err, 2, "trajectories.samples")


@pytest.mark.parametrize("column", ["forest", "density", "sim_time_s", "replan_ms"])
def test_a_results_field_in_other_digits_is_refused_on_resume(tiny, tmp_path, capsys, column):
    from funnelkit.online.experiment.results import RESULTS_NAME
    from funnelkit.online.experiment.runner import RESULT_COLUMNS

    out = tmp_path / "eval"
    args = ["evaluate", "--library", tiny, "--forests", "1", "--density", "0.01", "--wind",
            "zero", "--planner", "funnel", "--jobs", "1", "--no-plot", "-o", out]
    code, _, err = run_cli(capsys, *args)
    assert code == 0, err
    lines = (out / RESULTS_NAME).read_text().splitlines()
    fields = lines[1].split(",")
    k = RESULT_COLUMNS.index(column)
    digit = next(c for c in fields[k] if c.isdigit())
    fields[k] = fields[k].replace(digit, chr(0x0660 + int(digit)))  # the Arabic-Indic digit
    (out / RESULTS_NAME).write_text("\n".join([lines[0], ",".join(fields), *lines[2:]]) + "\n")
    before = snapshot(tmp_path)
    code, _, err = run_cli(capsys, *args, "--resume")
    assert_refused(code, err, 2, RESULTS_NAME, f"column {column}", "ASCII")
    assert snapshot(tmp_path) == before


@pytest.mark.parametrize("text", ["12", "-3", "0"])
def test_parse_int_reads_ascii_integers(text):
    from funnelkit.config.numtext import parse_int

    assert parse_int(text) == int(text)


@pytest.mark.parametrize("text", [ARABIC_12, FULL_WIDTH_12, "1_2", " 12", "12 ", "+1", "1.0",
                                  "", "0x1f", "\u00b2"])
def test_parse_int_refuses_everything_else(text):
    from funnelkit.config.numtext import parse_int

    with pytest.raises(ValueError, match="ASCII"):
        parse_int(text)


@pytest.mark.parametrize("text", ["0.02", "2", "-1.5e-3", ".5", "5.", "1E+03", "inf", "-inf",
                                  "nan"])
def test_parse_float_reads_what_funnelkit_writes(text):
    import math

    from funnelkit.config.numtext import parse_float

    value = parse_float(text)
    assert value == float(text) or (math.isnan(value) and math.isnan(float(text)))


@pytest.mark.parametrize("text", ["\u0660.\u0660\u0662", "0.0\uff12", "1_0.5", " 1", "1e", "",
                                  "infinity", "0x1p3"])
def test_parse_float_refuses_everything_else(text):
    from funnelkit.config.numtext import parse_float

    with pytest.raises(ValueError, match="ASCII"):
        parse_float(text)
