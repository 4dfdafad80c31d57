"""``evaluate`` exits 1 when a flight crashed (issue 16), like ``fly`` for a
collision: 3 stays the numerical-failure code of a command, so a script can tell
the two apart."""

from __future__ import annotations

from hostile_helpers import run_cli, write_tiny_library

from funnelkit.online.experiment.results import RESULTS_NAME, read_results
from funnelkit.online.simulation.simulate import Flight


def test_a_crashed_flight_makes_evaluate_exit_1_and_its_row_says_why(tmp_path, capsys,
                                                                     monkeypatch):
    library = tmp_path / "tiny.h5"
    write_tiny_library(library)
    run = Flight.run
    calls = {"n": 0}

    def crash_the_second(self):
        calls["n"] += 1
        if calls["n"] == 2:
            raise FloatingPointError("the plant diverged")
        return run(self)

    monkeypatch.setattr(Flight, "run", crash_the_second)
    out = tmp_path / "eval"
    code, _, err = run_cli(capsys, "evaluate", "--library", library, "--forests", "2",
                           "--density", "0.01", "--wind", "zero", "--planner", "funnel",
                           "--jobs", "1", "--no-plot", "-o", out)
    assert code == 1, err
    assert "Traceback" not in err and "1 flight(s) crashed" in err and "diverged" in err
    rows = read_results(out / RESULTS_NAME)
    assert sorted(r["outcome"] == "error" for r in rows) == [False, True]


def test_an_evaluation_without_crashes_exits_0(tmp_path, capsys):
    library = tmp_path / "tiny.h5"
    write_tiny_library(library)
    code, _, err = run_cli(capsys, "evaluate", "--library", library, "--forests", "1",
                           "--density", "0.01", "--wind", "zero", "--planner", "funnel",
                           "--jobs", "1", "--no-plot", "-o", tmp_path / "eval")
    assert code == 0, err
