"""``funnelkit capacity``: library capacity (the paper's sec. 6.4), on one forest
or on seeded forests beside both planners' goal rates (logic:
:mod:`funnelkit.online.experiment.capacity` and :mod:`capacity_runs`)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import List, Optional

import typer

from funnelkit.cli.common import app, ascii_int, guarded
from funnelkit.cli.online import LIBRARY_HELP
from funnelkit.core.errors import ConfigError, shown
from funnelkit.core.limits import MAX_JOBS, MAX_SEED
from funnelkit.online.experiment.capacity import (
    DEFAULT_CELL_DEG,
    DEFAULT_CELL_M,
    DEFAULT_DEPTH,
    DEFAULT_NODES,
    SearchBound,
)

#: The largest node budget and depth accepted (a search keeps every node).
MAX_NODES = 10_000_000
MAX_DEPTH = 10_000


def _number(option: str, text: str, low: float, high: float) -> float:
    from funnelkit.config.numtext import parse_float

    try:
        value = parse_float(text)
    except ValueError:
        raise ConfigError(option, f"expected a number in ASCII digits, found {shown(text)}") \
            from None
    if not low <= value <= high:
        raise ConfigError(option, f"expected {low:g} <= value <= {high:g}, found {shown(text)}")
    return value


def _densities(values) -> Optional[list[float]]:
    if not values:
        return None
    texts = [v.strip() for value in values for v in value.split(",")]
    return [_number("--density", t, 0.0, float("inf")) for t in texts]


@app.command("capacity")
def capacity_command(
    library: Path = typer.Argument(..., help=LIBRARY_HELP),
    forest: Optional[str] = typer.Option(
        None, "--forest", help="One forest: seedN or a forest .json file (as fly takes them)."),
    density: Optional[List[str]] = typer.Option(
        None, "--density", help="Seeded forests at this density (trees/m^2); repeat it, or "
        "give a comma-separated list."),
    forests: int = typer.Option(10, "--forests", parser=ascii_int(1),
                                help="Seeded forests per density (evaluate's seeds)."),
    wind: str = typer.Option("random", "--wind", help="The flights' wind (one mode): zero, "
                             "random, right, left, adversarial. Capacity does not depend on it."),
    seed: int = typer.Option(0, "--seed", parser=ascii_int(0, MAX_SEED),
                             help="Seed of the forests and winds, as evaluate's --seed."),
    evaluation: Optional[Path] = typer.Option(
        None, "--evaluation", help="Read the flights from this evaluate folder instead of "
        "flying them."),
    fly: bool = typer.Option(True, "--fly/--no-fly", help="With --density and --out: fly both "
                             "planners on the same forests (into OUT/evaluation)."),
    jobs: int = typer.Option(1, "--jobs", "-j", parser=ascii_int(1, MAX_JOBS),
                             help="Worker processes for the flights."),
    nodes: int = typer.Option(DEFAULT_NODES, "--nodes", parser=ascii_int(1, MAX_NODES),
                              help="Search bound: funnels expanded per forest."),
    depth: int = typer.Option(DEFAULT_DEPTH, "--depth", parser=ascii_int(1, MAX_DEPTH),
                              help="Search bound: the longest chain (funnels)."),
    cell_m: str = typer.Option(str(DEFAULT_CELL_M), "--cell-m",
                               help="Pose pruning cell, position (m); 0: no pruning."),
    cell_deg: str = typer.Option(str(DEFAULT_CELL_DEG), "--cell-deg",
                                 help="Pose pruning cell, heading (degrees)."),
    out: Optional[Path] = typer.Option(None, "-o", "--out", help="Output folder."),
    allow_unverified: bool = typer.Option(False, "--allow-unverified",
                                          help="Search a library with unverified funnels."),
    force: bool = typer.Option(False, "--force",
                               help="Write into --out even if it is not a capacity folder."),
) -> None:
    """Does a chain of composable, placed funnels reach the goal, the forest known?

    One forest (--forest): prints the verdict; --out writes capacity.json (traversable,
    chain, bound_hit, the search's statistics). Seeded forests (--density D --forests N):
    capacity with Wilson 95% intervals beside both planners' goal rates on the same
    forests; --out writes capacity.json, capacity.csv and capacity_vs_density.png.
    Exit code: 0 done (whatever the verdict); 2 bad input; 3 numerical failure.
    """
    with guarded():
        bound = SearchBound(nodes, depth, _number("--cell-m", cell_m, 0.0, 1e3),
                            _number("--cell-deg", cell_deg, 0.0, 180.0))
        densities = _densities(density)
        if (forest is None) == (densities is None):
            raise ConfigError("--forest", "expected either --forest SPEC (one forest) or "
                              "--density D (seeded forests), not both or neither")
        if out is not None:
            from funnelkit.library.outputs import check_output_folder

            check_output_folder(out, "capacity", force)
        if forest is not None:
            if evaluation is not None:
                raise ConfigError("--evaluation", "goes with --density, not --forest")
            _one_forest(library, forest, bound, out, allow_unverified)
        else:
            _seeded(library, densities, forests, wind, seed, evaluation, fly, jobs, bound, out,
                    allow_unverified)


def _write_json(path: Path, record: dict) -> None:
    from funnelkit.library.io import atomic_writer

    text = json.dumps(record, indent=1, allow_nan=False) + "\n"
    atomic_writer(path, lambda tmp: Path(tmp).write_text(text))


def _one_forest(library_path, spec: str, bound: SearchBound, out, allow_unverified) -> None:
    from funnelkit.cli.online import _forest, _settings, _unverified_funnels
    from funnelkit.library.io import file_sha256, read_library
    from funnelkit.library.shipped import resolve_library
    from funnelkit.models import MODELS
    from funnelkit.online.experiment.capacity import ChainSearch, validate_chain
    from funnelkit.online.planning.funnels import FunnelGeometry
    from funnelkit.online.simulation.simulate import start_state

    library_path = resolve_library(library_path)
    library = read_library(library_path)
    _unverified_funnels(library, library_path, allow_unverified)
    forest_settings, _ = _settings(library_path, None, library)
    model = MODELS[library.model]
    forest, label = _forest(spec, forest_settings, model.progress_axis, len(model.position))
    geometry = FunnelGeometry(library)
    search = ChainSearch(geometry)
    x = start_state(library)
    result = search.search(forest, x, bound)
    check = validate_chain(geometry, forest, result.chain, x, search.checker)
    if result.chain and not check.ok:  # the search and the re-check disagree: a bug
        raise RuntimeError(f"the chain found does not pass its re-check ({check})")
    names = " ".join(link.name for link in result.chain)
    verdict = (f"traversable: a chain of {len(result.chain)} funnels ({names})"
               if result.traversable else "not traversable: no chain found"
               + (" (bound hit: the search was cut, see --nodes/--depth)" if result.bound_hit
                  else " (search exhausted)"))
    stats = (f"{result.expanded} expanded, {result.checked} checked, {result.merged} merged by "
             f"pose, deepest {result.deepest}, {result.seconds:.2f} s")
    where = ""
    if out is not None:
        from funnelkit.library.outputs import output_folder

        with output_folder(out) as folder:
            _write_json(folder / "capacity.json", {
                "library": str(library_path), "library_sha256": file_sha256(library_path),
                "forest": label, **result.as_record(),
                "chain_valid": bool(check.ok) if result.chain else None})
        where = f" -> {out}/capacity.json"
    typer.echo(f"{label}: {verdict}; {stats}{where}")


def _percent(rate) -> str:
    if rate is None:
        return "-"
    interval = f"[{100 * rate.lo:.0f}, {100 * rate.hi:.0f}]"
    return f"{rate.count}/{rate.n} = {100 * rate.value:.0f}% {interval}"


def print_capacity(summary, title: str) -> None:
    from rich.console import Console
    from rich.table import Table

    table = Table(title=title)
    for header in ("density", "capacity [95% CI]", "bound hit", "pruned", "funnel: goal",
                   "baseline: goal", "crashes (funnel, baseline)"):
        table.add_column(header, justify="right")
    for row in summary:
        crashes = ", ".join(f"{row.crash[p].count}/{row.crash[p].n}" for p in row.crash) or "-"
        table.add_row(f"{row.density:g}", _percent(row.capacity), str(row.bound_hits),
                      str(row.merged_forests), _percent(row.goal.get("funnel")),
                      _percent(row.goal.get("nominal")), crashes)
    Console(width=None if Console().is_terminal else 160).print(table)


def _flights(plan, evaluation, fly: bool, jobs: int, out) -> list[dict]:
    """Both planners' flights on the plan's forests: read, flown, or none."""
    from funnelkit.online.experiment.capacity_runs import paired_rows

    if evaluation is not None:
        return paired_rows(plan, evaluation)
    if out is None or not fly:
        return []
    from funnelkit.library.outputs import check_output_folder
    from funnelkit.online.experiment.evaluate import run_evaluation

    folder = Path(out) / "evaluation"
    check_output_folder(folder, "evaluation")
    typer.echo(f"flying {len(plan.jobs())} flights into {folder} ...")
    return list(run_evaluation(plan, folder, jobs=jobs, resume=True).rows)


def _seeded(library, densities, forests, wind, seed, evaluation, fly, jobs, bound, out,
            allow_unverified) -> None:
    from funnelkit.library.shipped import resolve_library
    from funnelkit.online.experiment.capacity_runs import (
        PLANNERS,
        capacity_exceeded,
        run_capacity,
        summarize_capacity,
    )
    from funnelkit.online.experiment.evaluate import make_plan

    library = resolve_library(library)
    plan = make_plan([library], densities, forests, [wind], PLANNERS, seed, allow_unverified)
    verdicts = run_capacity(plan, bound)
    if not all(v.valid for v in verdicts):  # the search and the re-check disagree: a bug
        raise RuntimeError("a chain found does not pass its re-check")
    rows = [r for r in _flights(plan, evaluation, fly, jobs, out) if r["wind"] == wind]
    summary = summarize_capacity(verdicts, rows)
    label = plan.libraries[0].label
    print_capacity(summary, f"capacity of {label} ({forests} forests per density, seed {seed}"
                   + (f", flights in wind {wind})" if rows else ")"))
    if not rows:
        typer.echo("no flights beside it: give --out DIR to fly both planners on these "
                   "forests, or --evaluation DIR to read them")
    exceeded = capacity_exceeded(verdicts, rows)
    if exceeded:
        typer.echo(f"note: on {len(exceeded)} forest(s) the funnel planner reached the goal "
                   "without a chain found (it switched funnels before their ends, or the "
                   f"bound lost the chain): {exceeded[:5]}")
    if out is not None:
        _write_seeded(out, plan, bound, verdicts, summary, wind if rows else None, exceeded)
        typer.echo(f"-> {out}/capacity.json, capacity.csv, capacity_vs_density.png")


def _write_seeded(out, plan, bound, verdicts, summary, wind, exceeded) -> None:
    import csv
    import io

    from funnelkit.library.outputs import output_folder
    from funnelkit.plots.capacity import plot_capacity

    spec = plan.libraries[0]
    records = [v.as_record() for v in verdicts]
    with output_folder(out) as folder:
        _write_json(folder / "capacity.json", {
            "library": spec.path, "library_sha256": spec.sha256, "seed": plan.seed,
            "forests": plan.forests, "wind": wind, "bound": bound.as_record(),
            "summary": [row.as_record() for row in summary],
            "goal_without_chain": [list(e) for e in exceeded], "per_forest": records})
        text = io.StringIO()
        writer = csv.DictWriter(text, fieldnames=list(records[0]), lineterminator="\n")
        writer.writeheader()
        writer.writerows(records)
        from funnelkit.library.io import atomic_writer

        atomic_writer(folder / "capacity.csv", lambda tmp: Path(tmp).write_text(text.getvalue()))
        plot_capacity(summary, folder / "capacity_vs_density.png",
                      f"{spec.label}: capacity and online goal rates"
                      + (f" (wind {wind})" if wind else ""))
