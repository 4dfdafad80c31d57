"""``funnelkit evaluate`` end to end on a tiny case: paired forests, rows that
do not depend on --jobs, the journal, --resume, the summary and plots, and
bad options as one line with exit code 2."""

from __future__ import annotations

import csv
import dataclasses
from pathlib import Path

import pytest
from conftest_online import write_synthetic
from typer.testing import CliRunner

from funnelkit.cli import evaluate as _evaluate  # noqa: F401  (register)
from funnelkit.cli.common import app
from funnelkit.config.flight import settings_from_config_text
from funnelkit.library.io import read_library
from funnelkit.online.experiment.evaluate import make_plan, pending_jobs
from funnelkit.online.experiment.results import RESULTS_NAME, read_results
from funnelkit.online.experiment.runner import MEASURED_COLUMNS, RESULT_COLUMNS, flight_seeds
from funnelkit.online.simulation.simulate import Flight
from funnelkit.online.world.forest import generate_forest

#: A 20 m corridor flown at a coarse (but allowed) integration step: ~0.1 s a flight.
TINY = """
forest: {length_m: 20.0, corridor_width_m: 12.0, density_per_m2: 0.02, clear_zone_m: 6.0}
flight: {max_time_s: 4.0, sim_step_s: 0.01, sensor_range_m: 15.0}
"""
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def library(tmp_path_factory):
    path = tmp_path_factory.mktemp("lib") / "tiny.h5"
    write_synthetic(path, config_yaml=TINY)
    return path


def evaluate(*args):
    result = CliRunner().invoke(app, ["evaluate", *map(str, args)])
    return result


def deterministic(rows):
    """The columns that do not depend on the wall clock."""
    return [{c: r[c] for c in RESULT_COLUMNS if c not in MEASURED_COLUMNS} for r in rows]


def base_args(library, out, *extra):
    return ["--library", library, "--forests", 3, "--density", "0.01,0.03",
            "--wind", "random", "--planner", "funnel,nominal", "--seed", 7, "-o", out, *extra]


def test_forests_are_paired_across_planners_and_densities(library):
    plan = make_plan([library], [0.01, 0.03], 3, ["random", "adversarial"],
                     ["funnel", "nominal"], seed=7)
    jobs = plan.jobs()
    assert len(jobs) == 2 * 2 * 2 * 3
    for job in jobs:
        assert (job.forest_seed, job.wind_seed) == flight_seeds(7, job.forest)
        assert job.forest_settings.density_per_m2 == job.density
    seeds = {(j.forest, j.forest_seed) for j in jobs}
    assert len(seeds) == 3  # one forest seed per index, whatever else varies
    assert len({j.key for j in jobs}) == len(jobs)
    assert flight_seeds(7, 0) != flight_seeds(8, 0)


def test_rows_do_not_depend_on_jobs_and_summary_and_plots_are_written(library, tmp_path):
    one, two = tmp_path / "one", tmp_path / "two"
    first = evaluate(*base_args(library, one, "--jobs", 1))
    assert first.exit_code == 0, first.output
    second = evaluate(*base_args(library, two, "--jobs", 2))
    assert second.exit_code == 0, second.output
    rows_one, rows_two = read_results(one / RESULTS_NAME), read_results(two / RESULTS_NAME)
    assert len(rows_one) == 2 * 2 * 3
    assert deterministic(rows_one) == deterministic(rows_two)
    keys = [(r["density"], r["planner"], r["forest"]) for r in rows_one]
    assert keys == sorted(keys)
    # Paired: forest k has the same trees for both planners and the same seed at each density.
    trees = {}
    for r in rows_one:
        trees.setdefault((r["density"], r["forest"]), set()).add(r["trees"])
    assert all(len(v) == 1 for v in trees.values())
    # Each row is the flight its seeds give when flown directly, without evaluate's
    # workers and journal; the funnel planner keeps its promise on every one.
    library_data = read_library(library)
    forest_settings, flight_settings = settings_from_config_text(library_data.config_yaml)
    for r in rows_one:
        settings = dataclasses.replace(forest_settings, density_per_m2=float(r["density"]))
        forest = generate_forest(settings, int(r["forest_seed"]))
        log = Flight(library_data, forest, flight_settings, r["planner"], "random",
                     int(r["wind_seed"])).run()
        assert (r["outcome"], r["trees"]) == (log.outcome, len(forest))
        assert abs(float(r["sim_time_s"]) - log.time) < 1e-9
        if r["planner"] == "funnel":
            assert r["outcome"] in ("goal", "no_safe_plan") and int(r["funnel_exits"]) == 0
    with open(one / "summary.csv") as handle:
        summary = list(csv.DictReader(handle))
    assert [(s["density"], s["planner"]) for s in summary] == [
        ("0.01", "funnel"), ("0.01", "nominal"), ("0.03", "funnel"), ("0.03", "nominal")]
    for s in summary:
        assert s["flights"] == "3"
        goals = sum(r["outcome"] == "goal" for r in rows_one
                    if (str(r["density"]), r["planner"]) == (s["density"], s["planner"]))
        assert float(s["goal_rate"]) == goals / 3
        assert float(s["goal_lo95"]) <= float(s["goal_rate"]) <= float(s["goal_hi95"])
    for name in ("success_vs_density.png", "latency.png"):
        assert (one / name).read_bytes()[:8] == PNG_MAGIC
    assert "goal [95% CI]" in first.output and "flights/s" in first.output


def test_leaving_the_forest_is_counted_in_results_summary_and_table(tmp_path):
    """A corridor 8 cm wide: the baseline's planes drift across a wall."""
    path = tmp_path / "narrow.h5"
    write_synthetic(path, config_yaml=TINY.replace("corridor_width_m: 12.0",
                                                   "corridor_width_m: 0.08"))
    out = tmp_path / "run"
    result = evaluate("--library", path, "--forests", 2, "--density", "0.01", "--wind", "right",
                      "--planner", "funnel,nominal", "--jobs", 1, "--no-plot", "-o", out)
    assert result.exit_code == 0, result.output
    rows = read_results(out / RESULTS_NAME)
    outcomes = {(r["planner"], r["outcome"]) for r in rows}
    assert outcomes == {("funnel", "no_safe_plan"), ("nominal", "left_forest")}
    assert all(r["min_wall_clearance_m"] <= 0.0 for r in rows if r["planner"] == "nominal")
    with open(out / "summary.csv") as handle:
        summary = {s["planner"]: s for s in csv.DictReader(handle)}
    nominal = summary["nominal"]
    assert nominal["left_forest"] == "2" and float(nominal["left_forest_rate"]) == 1.0
    assert float(nominal["left_forest_lo95"]) < 1.0 == float(nominal["left_forest_hi95"])
    assert summary["funnel"]["left_forest"] == "0"
    assert "left forest" in result.output


def test_resume_skips_done_flights_and_drops_a_cut_line(library, tmp_path):
    out = tmp_path / "run"
    args = base_args(library, out, "--jobs", 1, "--no-plot")
    assert evaluate(*args).exit_code == 0
    complete = read_results(out / RESULTS_NAME)
    # Pretend a crash: the last four flights are missing and the one being written is cut.
    lines = (out / RESULTS_NAME).read_text().splitlines(keepends=True)
    (out / RESULTS_NAME).write_text("".join(lines[:-4]) + lines[-4][:25])
    assert len(read_results(out / RESULTS_NAME)) == len(complete) - 4
    again = evaluate(*args)
    assert again.exit_code == 2, again.output  # without --resume: refuses to overwrite
    resumed = evaluate(*args, "--resume")
    assert resumed.exit_code == 0, resumed.output
    assert "resume: 8 flights already" in resumed.output
    assert "4 flown, 8 skipped" in resumed.output
    assert deterministic(read_results(out / RESULTS_NAME)) == deterministic(complete)
    plan = make_plan([library], [0.01, 0.03], 3, ["random"], ["funnel", "nominal"], seed=7)
    assert pending_jobs(plan, read_results(out / RESULTS_NAME)) == []
    # More forests on resume: only the new ones fly.
    more = evaluate(*[a if a != 3 else 4 for a in args], "--resume")
    assert more.exit_code == 0 and "4 flown, 12 skipped" in more.output, more.output
    wrong_seed = evaluate(*[a if a != 7 else 8 for a in args], "--resume")
    assert wrong_seed.exit_code == 2 and "--seed 7" in wrong_seed.output
    # A run that died before its first flight (say, the scheduler was unreachable)
    # leaves only the header: nothing to protect, so no --resume is needed.
    fresh = tmp_path / "fresh"
    fresh.mkdir()
    (fresh / RESULTS_NAME).write_text(",".join(RESULT_COLUMNS) + "\n")
    assert evaluate(*base_args(library, fresh, "--jobs", 1, "--no-plot")).exit_code == 0


@pytest.mark.parametrize("args, words", [
    (["--wind", "gusty"], ["--wind", "gusty"]),
    (["--planner", "funnel,rrt"], ["--planner", "rrt"]),
    (["--density", "0.01,abc"], ["--density", "abc"]),
    (["--density", "-0.1"], ["--density"]),
    (["--forests", "0"], ["--forests"]),
    (["--jobs", "0"], ["--jobs"]),
    (["--library", "missing.h5"], ["missing.h5", "no such library"]),
])
def test_bad_options_are_one_line_errors(library, tmp_path, args, words):
    options = {"--library": library, "--forests": 1, "--density": "0.01", "--wind": "random",
               "--planner": "funnel", "-o": tmp_path / "bad"}
    for k in range(0, len(args), 2):
        options[args[k]] = args[k + 1]
    flat = [str(v) for item in options.items() for v in item]
    result = CliRunner().invoke(app, ["evaluate", *flat])
    assert result.exit_code == 2, result.output
    lines = [line for line in result.stderr.strip().splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("error:"), result.stderr
    for word in words:
        assert word in lines[0], lines[0]
    assert not (tmp_path / "bad" / RESULTS_NAME).exists()


def test_dask_cluster_gives_the_rows_of_one_process(library, tmp_path):
    distributed = pytest.importorskip("distributed")
    args = ["--forests", 2, "--density", "0.03", "--planner", "funnel,nominal", "--seed", 3,
            "--no-plot"]
    local = evaluate("--library", library, *args, "--jobs", 1, "-o", tmp_path / "local")
    assert local.exit_code == 0, local.output
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster:
        remote = evaluate("--library", library, *args, "--scheduler", cluster.scheduler_address,
                          "-o", tmp_path / "dask")
    assert remote.exit_code == 0, remote.output
    rows_local = read_results(tmp_path / "local" / RESULTS_NAME)
    rows_dask = read_results(tmp_path / "dask" / RESULTS_NAME)
    assert len(rows_local) == 4
    assert deterministic(rows_dask) == deterministic(rows_local)
    assert Path(tmp_path / "dask" / "run.json").exists()


def test_journal_rows_are_on_disk_before_the_run_ends(library, tmp_path):
    from funnelkit.online.experiment.results import ResultsJournal
    from funnelkit.online.experiment.runner import fly_once

    plan = make_plan([library], [0.03], 2, ["random"], ["funnel"], seed=1)
    rows = [fly_once(job) for job in plan.jobs()]
    path = tmp_path / RESULTS_NAME
    journal = ResultsJournal(path)
    journal.append(rows[1])
    assert deterministic(read_results(path)) == deterministic(rows[1:])  # flushed, not closed
    journal.append(rows[0])
    journal.close()
    assert deterministic(read_results(path)) == deterministic(rows)  # sorted at the end


def test_a_folder_being_written_is_refused_and_a_stale_lock_taken_over(library, tmp_path):
    import subprocess

    from funnelkit.online.experiment.results import LOCK_NAME

    out = tmp_path / "run"
    out.mkdir()
    args = ["--library", library, "--forests", 1, "--density", "0.01", "--planner", "funnel",
            "--no-plot", "--jobs", 1, "-o", out, "--resume"]
    other = subprocess.Popen(["sleep", "30"])
    try:
        (out / LOCK_NAME).write_text(f"{other.pid}\n")
        busy = evaluate(*args)
        assert busy.exit_code == 2 and f"pid {other.pid}" in busy.stderr, busy.output
    finally:
        other.kill()
        other.wait()
    done = evaluate(*args)  # the lock's process is gone: take it over
    assert done.exit_code == 0, done.output
    assert not (out / LOCK_NAME).exists()
    assert len(read_results(out / RESULTS_NAME)) == 1
