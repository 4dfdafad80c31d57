"""The shipped libraries, configs and scenarios by name (funnelkit.library.shipped), from
any directory: every command that takes a library takes a name, a path that
exists wins, an unknown name is one line that lists the shipped names, and
``libraries``, ``config`` and ``--version`` work.  (From a built wheel:
``test_wheel.py``.)"""

from __future__ import annotations

import ast
import importlib.metadata
import json
import re
from pathlib import Path

import pytest
from hostile_helpers import assert_refused, run_cli, write_tiny_library

import funnelkit
from funnelkit.core.errors import ConfigError, LibraryFormatError
from funnelkit.library.shipped import (
    SHIPPED_FILES,
    resolve_config,
    resolve_library,
    scenarios_dir,
    shipped_files,
    shipped_names,
    shipped_root,
)

ROOT = Path(__file__).resolve().parents[1]
LIBRARIES = sorted(p.stem for p in (ROOT / "libraries").glob("*.h5"))
CONFIGS = sorted(p.stem for p in (ROOT / "configs").glob("*.yaml"))


@pytest.fixture
def elsewhere(tmp_path, monkeypatch):
    """A working directory that holds none of the repository's files."""
    monkeypatch.chdir(tmp_path)
    return tmp_path


def test_a_checkout_reads_its_top_level_files_and_the_names_are_the_files():
    assert shipped_root() == ROOT  # not a second copy inside the package
    assert not (ROOT / "funnelkit" / "_shipped").exists()
    assert list(shipped_names("library")) == LIBRARIES
    assert {"plane2d", "plane2d_gusty", "quad2d"} <= set(LIBRARIES)
    assert list(shipped_names("config")) == CONFIGS
    assert scenarios_dir() == ROOT / "configs" / "scenarios"
    assert set(shipped_names("scenario")) >= {"fig4", "fig5"}


def test_setup_py_copies_exactly_what_shipped_py_lists():
    tree = ast.parse((ROOT / "setup.py").read_text())
    copied = next(ast.literal_eval(node.value) for node in ast.walk(tree)
                  if isinstance(node, ast.Assign) and getattr(node.targets[0], "id", "")
                  == "SHIPPED_FILES")
    assert sorted(copied) == sorted(SHIPPED_FILES.values())


def test_a_name_resolves_from_anywhere_and_a_path_that_exists_wins(elsewhere):
    assert resolve_library("plane2d") == ROOT / "libraries" / "plane2d.h5"
    assert resolve_config("quad2d") == ROOT / "configs" / "quad2d.yaml"
    write_tiny_library(elsewhere / "plane2d")  # a file named like the shipped library
    assert resolve_library("plane2d") == Path("plane2d")
    assert len(funnelkit.load("plane2d")) == 2  # the tiny one, not the shipped 11
    assert len(funnelkit.load("quad2d")) == len(funnelkit.load(ROOT / "libraries/quad2d.h5"))
    assert funnelkit.load("quad2d").path == ROOT / "libraries" / "quad2d.h5"


def test_unknown_names_list_the_shipped_ones(elsewhere):
    with pytest.raises(LibraryFormatError) as info:
        funnelkit.load("nope")
    assert all(name in str(info.value) for name in LIBRARIES)
    with pytest.raises(LibraryFormatError, match="no such file"):
        funnelkit.load("libraries/plane2d.h5")  # a path, relative to this directory
    with pytest.raises(ConfigError) as info:
        resolve_config("nope")
    assert all(name in str(info.value) for name in CONFIGS)


#: Each command that reads a library, with an unknown name in the library's place.
UNKNOWN_LIBRARY = [
    ["inspect", "nope"],
    ["plot", "nope", "-o", "x.png"],
    ["verify", "nope", "--samples", "1"],
    ["forest", "seed1", "-o", "f.json", "--library", "nope"],
    ["fly", "--library", "nope", "--out", "run"],
    ["evaluate", "--library", "nope", "--forests", "1", "-o", "ev"],
    ["figures", "--library", "nope", "-o", "figs"],
]


@pytest.mark.parametrize("args", UNKNOWN_LIBRARY, ids=lambda a: a[0])
def test_every_library_command_refuses_an_unknown_name_listing_the_shipped(capsys, elsewhere,
                                                                         args):
    code, _, err = run_cli(capsys, *args)
    assert_refused(code, err, 2, "nope", *LIBRARIES)
    assert list(elsewhere.iterdir()) == []  # nothing written


def test_inspect_plot_and_verify_take_names(capsys, elsewhere):
    code, out, err = run_cli(capsys, "inspect", "quad2d")
    assert code == 0, err
    assert str(ROOT / "libraries" / "quad2d.h5") in out and "composable" in out
    code, _, err = run_cli(capsys, "plot", "quad2d", "-o", "q.png")
    assert code == 0 and (elsewhere / "q.png").stat().st_size > 0, err
    code, out, err = run_cli(capsys, "verify", "quad2d", "--samples", "1")
    assert code == 0 and "no escapes" in out, err


def test_forest_and_fly_need_no_library_option(capsys, elsewhere):
    code, out, err = run_cli(capsys, "forest", "seed42", "-o", "f.json")
    assert code == 0, err
    code, out, err = run_cli(capsys, "fly", "--forest", "seed42", "--no-plot", "--out", "run")
    assert code == 0 and out.startswith("goal"), err
    metrics = json.loads((elsewhere / "run" / "metrics.json").read_text())
    assert metrics["library"] == str(ROOT / "libraries" / "plane2d.h5")
    code, out, err = run_cli(capsys, "fly", "--library", "quad2d", "--config", "quad2d",
                             "--forest", "seed3", "--no-plot", "--out", "q")
    assert code in (0, 4), err  # a shipped config by name for --config too


def test_evaluate_and_figures_resolve_names_and_shipped_scenarios(capsys, elsewhere,
                                                                  monkeypatch):
    import funnelkit.online.experiment.evaluate
    import funnelkit.plots.paper

    seen = {}

    def stop(key):
        def stub(*args, **kwargs):
            seen[key] = args
            raise ConfigError("stub", "stopped here")
        return stub

    monkeypatch.setattr(funnelkit.online.experiment.evaluate, "make_plan", stop("evaluate"))
    monkeypatch.setattr(funnelkit.plots.paper, "make_figures", stop("figures"))
    run_cli(capsys, "evaluate", "--library", "plane2d", "--library", "quad2d", "-o", "ev")
    assert seen["evaluate"][0] == [ROOT / "libraries/plane2d.h5", ROOT / "libraries/quad2d.h5"]
    run_cli(capsys, "evaluate", "-o", "ev")
    assert seen["evaluate"][0] == [ROOT / "libraries/plane2d.h5"]
    run_cli(capsys, "figures", "-o", "figs")
    assert seen["figures"][1:] == (ROOT / "libraries/plane2d.h5", ROOT / "configs/scenarios")


def test_build_takes_a_shipped_config_name(capsys, elsewhere):
    # An unwritable output stops the build before any solve, after the config is read.
    code, _, err = run_cli(capsys, "build", "small", "-o", "no/such/folder/x.h5")
    assert_refused(code, err, 2, "no/such/folder")
    code, _, err = run_cli(capsys, "build", "nope", "-o", "x.h5")
    assert_refused(code, err, 2, "nope", *CONFIGS)


def test_libraries_lists_model_funnels_and_config(capsys, elsewhere):
    from funnelkit.library.io import read_library

    code, out, err = run_cli(capsys, "libraries")
    assert code == 0, err
    rows = {line.split()[0]: line.split() for line in out.splitlines()[1:] if line.strip()}
    assert out.splitlines()[-1].endswith(", ".join(CONFIGS))
    for name, path in shipped_files("library").items():
        library = read_library(path)
        assert rows[name][1:4] == [library.model, str(len(library.funnels)), name]


def test_config_writes_a_shipped_config_and_refuses_to_overwrite(capsys, elsewhere):
    text = (ROOT / "configs" / "plane2d.yaml").read_text()
    code, out, err = run_cli(capsys, "config", "plane2d")
    assert code == 0 and out == text, err
    code, _, err = run_cli(capsys, "config", "plane2d", "-o", "mine.yaml")
    assert code == 0 and (elsewhere / "mine.yaml").read_text() == text, err
    (elsewhere / "mine.yaml").write_text("# my edits\n")
    code, _, err = run_cli(capsys, "config", "quad2d", "-o", "mine.yaml")
    assert_refused(code, err, 2, "mine.yaml", "--force")
    assert (elsewhere / "mine.yaml").read_text() == "# my edits\n"
    code, _, err = run_cli(capsys, "config", "quad2d", "-o", "mine.yaml", "--force")
    assert code == 0 and "model: quad2d" in (elsewhere / "mine.yaml").read_text(), err
    code, _, err = run_cli(capsys, "config", "plane2d", "-o", "no/such/x.yaml")
    assert_refused(code, err, 2, "no/such")
    code, out, err = run_cli(capsys, "config", "nope")
    assert_refused(code, err, 2, "nope", *CONFIGS)
    assert out == ""


def test_version_comes_from_the_package_metadata(capsys):
    code, out, err = run_cli(capsys, "--version")
    assert code == 0, err
    assert out.strip() == f"funnelkit {importlib.metadata.version('funnelkit')}"
    pyproject = re.search(r'^version = "(.+)"$', (ROOT / "pyproject.toml").read_text(), re.M)
    assert funnelkit.__version__ == pyproject.group(1)  # the one written into libraries
