"""Outputs are safe: a command overwrites only its own kind of file or folder
unless ``--force``, refuses an unwritable path before the work, and a failure
leaves no partial output behind.

Classes covered: an output path that holds someone else's file (notes, a
config, a library given to ``forest -o``), a folder given as a file, a file
given as a folder, a folder with foreign files, an unwritable location, and a
command that fails after it started writing.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from hostile_helpers import assert_refused, run_cli, snapshot, write_tiny_library

from funnelkit.core.errors import OutputError
from funnelkit.library.outputs import check_output_file, check_output_folder

ROOT = Path(__file__).resolve().parents[1]
SMALL = ROOT / "configs" / "small.yaml"


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    path = tmp_path_factory.mktemp("tiny") / "tiny.h5"
    write_tiny_library(path)
    return path


@pytest.fixture
def notes(tmp_path):
    path = tmp_path / "notes.txt"
    path.write_text("three weeks of field notes\n")
    return path


@pytest.mark.parametrize("command, words", [
    (["build", SMALL, "-o", "{notes}"], ["not a funnelkit library", "--force"]),
    (["forest", "seed1", "-o", "{notes}", "--library", "{lib}"], ["not a funnelkit forest"]),
    (["forest", "seed1", "-o", "{lib_copy}", "--library", "{lib}"], ["not a funnelkit forest"]),
    (["plot", "{lib}", "-o", "{notes}"], ["not a PNG"]),
    (["fly", "--library", "{lib}", "--out", "{notes}"], ["not a folder"]),
    (["fly", "--library", "{lib}", "--out", "{folder}"], ["not a flight's run folder", "--force"]),
    (["evaluate", "--library", "{lib}", "--forests", "1", "-o", "{folder}"],
     ["not an evaluation folder"]),
    (["figures", "--library", "{lib}", "-o", "{notes}"], ["not a folder"]),
    (["build", SMALL, "-o", "{folder}"], ["is a folder"]),
    (["build", SMALL, "-o", "{notes}/x.h5"], ["cannot write"]),
    (["build", SMALL, "-o", "/proc/funnelkit-test.h5"], ["cannot write"]),
])
def test_a_file_or_folder_of_another_kind_is_not_overwritten(tiny, tmp_path, notes, capsys,
                                                             command, words):
    (tmp_path / "lib_copy.h5").write_bytes(Path(tiny).read_bytes())
    values = {"notes": notes, "lib": tiny, "folder": tmp_path,
              "lib_copy": tmp_path / "lib_copy.h5"}
    before = snapshot(tmp_path)
    code, _, err = run_cli(capsys, *[str(a).format(**values) for a in command])
    assert_refused(code, err, 2, *words)
    assert snapshot(tmp_path) == before


def test_figures_will_not_overwrite_a_non_png_in_its_folder(tiny, tmp_path, capsys):
    (tmp_path / "fig4.png").write_text("not a picture")
    before = snapshot(tmp_path)
    code, _, err = run_cli(capsys, "figures", "--library", tiny, "-o", tmp_path)
    assert_refused(code, err, 2, "fig4.png", "not a PNG")
    assert snapshot(tmp_path) == before


def test_force_overwrites_and_its_own_kind_is_overwritten_without_it(tiny, tmp_path, notes,
                                                                    capsys):
    code, _, err = run_cli(capsys, "forest", "seed1", "-o", notes, "--library", tiny, "--force")
    assert code == 0, err
    assert json.loads(notes.read_text())["format"] == "funnelkit.forest"
    code, _, err = run_cli(capsys, "forest", "seed2", "-o", notes, "--library", tiny)
    assert code == 0, err  # now a forest: its own kind
    for kind, path in (("library", tiny), ("forest", notes)):
        assert check_output_file(path, kind) == Path(path)
    with pytest.raises(OutputError):
        check_output_file(notes, "library")
    assert check_output_file(notes, "library", force=True) == notes


def test_a_run_folder_is_recognised_and_a_foreign_one_needs_force(tiny, tmp_path, capsys):
    run = tmp_path / "run"
    code, _, err = run_cli(capsys, "fly", "--library", tiny, "--out", run, "--no-plot")
    assert code == 0, err
    assert check_output_folder(run, "run") == run  # a second flight may overwrite it
    (run / "diary.txt").write_text("mine")
    with pytest.raises(OutputError, match="diary.txt"):
        check_output_folder(run, "run")
    assert check_output_folder(run, "run", force=True) == run
    (tmp_path / "empty").mkdir()
    assert check_output_folder(tmp_path / "empty", "evaluation") == tmp_path / "empty"


def test_a_flight_whose_picture_fails_leaves_no_partial_run_folder(tiny, tmp_path, capsys,
                                                                   monkeypatch):
    from funnelkit.plots import flight

    def broken(path, *args, **kwargs):
        raise OutputError(f"{path}: cannot write (disk full)")

    monkeypatch.setattr(flight, "plot_flight", broken)
    code, _, err = run_cli(capsys, "fly", "--library", tiny, "--out", tmp_path / "run")
    assert_refused(code, err, 2, "disk full")
    assert not (tmp_path / "run").exists()


def test_an_evaluation_that_fails_before_its_first_flight_leaves_no_trace(tiny, tmp_path, capsys,
                                                                         monkeypatch):
    from funnelkit.online.experiment import evaluate

    def broken(job):
        raise RuntimeError("worker lost")

    monkeypatch.setattr(evaluate, "fly_once", broken)
    args = ["evaluate", "--library", tiny, "--forests", "1", "--density", "0.01", "--jobs", "1",
            "--planner", "funnel", "--no-plot"]
    code, _, err = run_cli(capsys, *args, "-o", tmp_path / "new")
    assert_refused(code, err, 70, "worker lost")
    assert snapshot(tmp_path) == {}  # no folder, no run.json, no lock
    monkeypatch.undo()
    code, _, err = run_cli(capsys, *args, "-o", tmp_path / "old")
    assert code == 0, err
    before = snapshot(tmp_path)
    monkeypatch.setattr(evaluate, "fly_once", broken)
    code, _, err = run_cli(capsys, *args, "--forests", "2", "--resume", "-o", tmp_path / "old")
    assert_refused(code, err, 70, "worker lost")
    assert snapshot(tmp_path) == before  # run.json and results.csv as they were
