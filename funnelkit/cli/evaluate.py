"""Batch evaluation commands (issue 4): ``evaluate`` here, ``figures`` in
:mod:`funnelkit.cli.figures` (registered by importing it below, since
``funnelkit.cli.main`` imports this module)."""

from __future__ import annotations

from pathlib import Path
from typing import List, Optional

import typer

from funnelkit.cli import figures  # noqa: F401  (registers the `figures` command)
from funnelkit.cli.common import app, ascii_int, guarded
from funnelkit.core.errors import ConfigError, shown
from funnelkit.core.limits import MAX_JOBS, MAX_SEED
from funnelkit.library.shipped import DEFAULT_LIBRARY

#: Some flight crashed (outcome ``error``; its row says why): 1, like ``fly``'s
#: collision or left_forest, and not 3, which is a numerical failure of the command.
EXIT_FLIGHT_CRASHED = 1


def _split(option: str, text: str) -> list[str]:
    values = [v.strip() for v in text.split(",")]
    if not text.strip() or any(not v for v in values):
        raise ConfigError(option, f"expected a comma-separated list, found {shown(text)}")
    return values


def _densities(text: Optional[str]) -> Optional[list[float]]:
    if text is None:
        return None
    from funnelkit.config.numtext import parse_float

    out = []
    for value in _split("--density", text):
        try:
            out.append(parse_float(value))
        except ValueError:
            raise ConfigError("--density", f"expected numbers (per m^2 of floor) in ASCII "
                              f"digits, found {shown(value)}") from None
    return out


def _percent(rate) -> str:
    return f"{100 * rate.value:.0f}% [{100 * rate.lo:.0f}, {100 * rate.hi:.0f}]"


def print_table(summary, title: str) -> None:
    from rich.console import Console
    from rich.table import Table

    table = Table(title=title)
    for header in ("library", "density", "wind", "planner", "n", "goal [95% CI]",
                   "collision", "left forest", "no safe plan", "timeout/error",
                   "left funnel",
                   "mean dist (m)",
                   "replan p50 / p99 (ms)"):
        table.add_column(header, justify="left" if header in ("library", "wind", "planner")
                         else "right")
    for s in summary:
        latency = s.latency_ms
        table.add_row(
            s.library, f"{s.density:g}", s.wind, s.planner, str(s.flights),
            _percent(s.rates["goal"]), _percent(s.rates["collision"]),
            _percent(s.rates["left_forest"]), _percent(s.rates["no_safe_plan"]),
            f"{s.timeout}/{s.error}", _percent(s.left_funnel),
            f"{s.distance_mean_m:.1f}", f"{latency['p50']:.2f} / {latency['p99']:.1f}",
        )
    console = Console(width=None if Console().is_terminal else 200)
    console.print(table)


@app.command("evaluate")
def evaluate_command(
    library: Optional[List[Path]] = typer.Option(
        None, "--library", help="A funnel library: a .h5 path, or a shipped name; repeat to "
        f"compare libraries (default: {DEFAULT_LIBRARY})."),
    forests: int = typer.Option(20, "--forests", parser=ascii_int(),
                                help="Seeded forests per density."),
    density: Optional[str] = typer.Option(
        None, "--density", help="Densities, comma-separated: trees per m^2 (2-D), obstacles "
        "per m^2 of floor (3-D) (default: the first library's config)."),
    wind: str = typer.Option("random", "--wind",
                             help="Wind modes, comma-separated: zero, random, right, left, "
                                  "adversarial."),
    planner: str = typer.Option("funnel,nominal", "--planner",
                                help="Planners, comma-separated: funnel, nominal."),
    seed: int = typer.Option(0, "--seed", parser=ascii_int(0, MAX_SEED),
                             help="Seed of the forests and winds (>= 0)."),
    jobs: Optional[int] = typer.Option(None, "--jobs", "-j", parser=ascii_int(),
                                       help="Local worker processes (default: all cores)."),
    scheduler: Optional[str] = typer.Option(
        None, "--scheduler", help="Dask scheduler address (tcp://host:8786): fly there instead."),
    resume: bool = typer.Option(False, "--resume",
                                help="Continue the evaluation in -o: skip flights already done."),
    out: Path = typer.Option(..., "-o", "--out", help="Output folder."),
    allow_unverified: bool = typer.Option(False, "--allow-unverified",
                                          help="Fly libraries with unverified funnels."),
    plot: bool = typer.Option(True, "--plot/--no-plot",
                              help="Draw success_vs_density.png and latency.png."),
    force: bool = typer.Option(False, "--force",
                               help="Write into -o even if it is not an evaluation folder."),
) -> None:
    """Fly every library x density x wind x planner on the same seeded forests.

    Writes OUT/results.csv (one row per flight), OUT/summary.csv (rates with
    Wilson 95% intervals, distance, latency), OUT/run.json and the plots.
    Exit code: 0 done; 1 if a flight crashed (its row says why); 2 bad input; 3 numerical
    failure.
    """
    code = 0
    with guarded():
        code = _evaluate(library or [DEFAULT_LIBRARY], forests, density, wind, planner, seed,
                         jobs, scheduler, resume, out, allow_unverified, plot, force)
    raise typer.Exit(code)


def _evaluate(libraries, forests, density, wind, planner, seed, jobs, scheduler, resume, out,
              allow_unverified, plot, force=False) -> int:
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        Progress,
        TextColumn,
        TimeElapsedColumn,
        TimeRemainingColumn,
    )

    from funnelkit.core.executor import default_jobs
    from funnelkit.library.outputs import check_output_folder
    from funnelkit.library.shipped import resolve_library
    from funnelkit.online.experiment.evaluate import make_plan, run_evaluation

    libraries = [resolve_library(spec) for spec in libraries]
    jobs = default_jobs() if jobs is None else jobs
    if not 1 <= jobs <= MAX_JOBS:
        raise ConfigError("--jobs", f"expected 1 to {MAX_JOBS} processes, found {jobs}")
    if scheduler is not None and not scheduler.strip():
        raise ConfigError("--scheduler", "expected an address such as tcp://127.0.0.1:8786")
    plan = make_plan(libraries, _densities(density), forests, _split("--wind", wind),
                     _split("--planner", planner), seed, allow_unverified)
    check_output_folder(out, "evaluation", force)
    progress = Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(),
                        TextColumn("goal {task.fields[goal]}"), TimeElapsedColumn(),
                        TimeRemainingColumn())
    state = {"goal": 0}

    def on_start(pending, skipped):
        if skipped:
            progress.console.print(f"resume: {skipped} flights already in {out}, {pending} to fly")
        where = scheduler or f"{jobs} process{'es' if jobs > 1 else ''}"
        state["task"] = progress.add_task(f"flights ({where})", total=pending, goal=0)

    def on_row(row):
        state["goal"] += row["outcome"] == "goal"
        progress.update(state["task"], advance=1, goal=state["goal"])

    with progress:
        result = run_evaluation(plan, out, jobs=jobs, scheduler=scheduler, resume=resume,
                                on_start=on_start, on_row=on_row)
    print_table(result.summary, f"{out}: {len(result.rows)} flights")
    if plot:
        from funnelkit.plots.evaluation import plot_latency, plot_success_vs_density

        plot_success_vs_density(list(result.summary), Path(out) / "success_vs_density.png")
        plot_latency(result.rows, Path(out) / "latency.png")
    rate = result.flown / result.seconds if result.seconds > 0 else 0.0
    typer.echo(f"{result.flown} flown, {result.skipped} skipped in {result.seconds:.1f} s "
               f"({rate:.2f} flights/s) -> {out}/results.csv, summary.csv"
               + (", success_vs_density.png, latency.png" if plot else ""))
    crashed = [r for r in result.rows if r["outcome"] == "error"]
    if crashed:
        first = crashed[0]
        typer.echo(f"warning: {len(crashed)} flight(s) crashed (outcome error), e.g. "
                   f"{first['library']} {first['planner']} forest {first['forest']}: "
                   f"{first['error']}", err=True)
        return EXIT_FLIGHT_CRASHED
    return 0
