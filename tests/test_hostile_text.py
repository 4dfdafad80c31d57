"""Text that reads as something it is not (issue 16): a YAML key given twice,
and numbers written with digits that are not ASCII.  Each is refused at the
door: exit 2, one line that names the key (with both lines) or the option, no
traceback, no file changed."""

from __future__ import annotations

from pathlib import Path

import pytest
from hostile_helpers import TINY_YAML, assert_refused, run_cli, snapshot, write_tiny_library

from funnelkit.errors import ConfigError
from funnelkit.yamltext import load_yaml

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
