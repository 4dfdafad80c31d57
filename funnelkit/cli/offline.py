"""Offline commands: build, inspect, plot, verify."""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer

from funnelkit.cli.common import app, ascii_int, fail, guarded
from funnelkit.core.limits import MAX_JOBS, MAX_SEED, MAX_VERIFY_SAMPLES

EXIT_ESCAPES = 1
LIBRARY_HELP = "funnel library: a .h5 path, or a shipped name (funnelkit libraries)"


class RichReporter:
    """Progress bars per pipeline stage, through rich (shipped with typer)."""

    def __init__(self, progress):
        self.progress = progress

    def stage(self, name: str, total: int):
        self.progress.start()  # shown from the first stage on (again: no effect)
        task = self.progress.add_task(name, total=total)
        return lambda advance=1: self.progress.advance(task, advance)

    def log(self, message: str) -> None:
        self.progress.console.print(message)


def _progress():
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    return Progress(
        TextColumn("{task.description:<40}"),
        BarColumn(),
        MofNCompleteColumn(),
        TimeElapsedColumn(),
        transient=False,
    )


def print_summary(library, title: str) -> None:
    from rich.console import Console
    from rich.markup import escape
    from rich.table import Table

    from funnelkit.library.summary import format_row, summary_headers, summary_rows

    table = Table(title=title)
    for header in summary_headers(library):  # escaped: rich would take the units "[s]" for markup
        table.add_column(escape(header), justify="left" if header == "funnel" else "right")
    for row in summary_rows(library):
        table.add_row(*format_row(row), style=None if row.verified else "red")
    console = Console(width=None if Console().is_terminal else 160)
    console.print(table)
    n = len(library.funnels)
    console.print(
        f"model {library.model}, placement {library.placement}, "
        + ", ".join(f"{k} {v:g}" if isinstance(v, float) else f"{k} {v}"
                    for k, v in library.parameters.items())
        + "; "
        f"{int(library.composable.sum())} of {n * n} ordered pairs composable"
    )
    from funnelkit.core.choices import YAW_PLACEMENTS

    if library.placement in YAW_PLACEMENTS:
        from funnelkit.models import model_for_library

        h = model_for_library(library).heading_index
        turns = ", ".join(f"{f.name} {float(f.x0[-1][h] - f.x0[0][h]):+.3g}"
                          for f in library.funnels)
        console.print(f"{library.placement}: a successor is turned by its predecessor's "
                      f"nominal yaw change ({library.inlet_set} over translations); yaw "
                      f"change (rad): {turns}")


@app.command()
def build(
    config: Path = typer.Argument(
        ..., help="YAML build config (a path, or a shipped name: funnelkit config)"
    ),
    output: Optional[Path] = typer.Option(
        None, "-o", "--output", help="output .h5 (default: libraries/<config name>.h5)"
    ),
    jobs: int = typer.Option(
        1, "--jobs", "-j", parser=ascii_int(1, MAX_JOBS),
        help="build funnels in N parallel processes",
    ),
    resume: bool = typer.Option(
        False, "--resume", help="reuse funnels an interrupted build finished"
    ),
    allow_unverified: bool = typer.Option(
        False, "--allow-unverified", help="write and exit 0 even if a certificate check fails"
    ),
    scheduler: Optional[str] = typer.Option(
        None, "--scheduler", help="Dask scheduler address: build funnels on that cluster"
    ),
    force: bool = typer.Option(
        False, "--force", help="overwrite OUT even if it is not a funnelkit library"
    ),
):
    """Build a verified funnel library from a YAML config."""
    with guarded():
        from funnelkit.api import build_library_file
        from funnelkit.library.shipped import resolve_config

        config = resolve_config(config)
        output = output or Path("libraries") / f"{config.stem}.h5"
        progress = _progress()  # started by the first stage, once the inputs are checked

        def show(library):  # below the finished progress bars, before it is judged
            progress.stop()
            print_summary(library, f"{output}")

        try:
            written = build_library_file(
                config,
                output,
                jobs=jobs,
                resume=resume,
                allow_unverified=allow_unverified,
                force=force,
                reporter=RichReporter(progress),
                scheduler=scheduler,
                on_built=show,
            )
        finally:
            progress.stop()
        timings = written.timings
        typer.echo(
            f"wrote {written.path}  (funnels {timings['funnels_wall']:.1f} s wall, "
            f"composability {timings['composability']:.2f} s)"
        )
        if written.unverified:
            typer.echo(f"warning: unverified funnel(s): {', '.join(written.unverified)}", err=True)


@app.command()
def inspect(library: Path = typer.Argument(..., help=LIBRARY_HELP)):
    """Print the summary table of a library file."""
    with guarded():
        from funnelkit.library.io import read_library
        from funnelkit.library.shipped import resolve_library

        library = resolve_library(library)
        print_summary(read_library(library), str(library))


@app.command()
def plot(
    library: Path = typer.Argument(..., help=LIBRARY_HELP),
    output: Path = typer.Option(..., "-o", "--output", help="output .png"),
    force: bool = typer.Option(False, "--force", help="overwrite OUTPUT even if not a PNG"),
):
    """Draw the paper's Figure 3: trajectories and funnels projected onto x-y."""
    with guarded():
        from funnelkit.library.io import read_library
        from funnelkit.library.outputs import check_output_file
        from funnelkit.library.shipped import resolve_library
        from funnelkit.plots.library import plot_library

        library = resolve_library(library)
        check_output_file(output, "png", force)
        plot_library(read_library(library), output)
        typer.echo(f"wrote {output}")


@app.command()
def verify(
    library: Path = typer.Argument(..., help=LIBRARY_HELP),
    samples: int = typer.Option(
        1000, "--samples", parser=ascii_int(1, MAX_VERIFY_SAMPLES), help="simulations per funnel"
    ),
    seed: int = typer.Option(0, "--seed", parser=ascii_int(0, MAX_SEED), help="random seed (>= 0)"),
):
    """Monte Carlo check of every funnel against the true nonlinear dynamics."""
    with guarded():
        from rich.console import Console
        from rich.table import Table

        from funnelkit.library.io import read_library
        from funnelkit.library.shipped import resolve_library
        from funnelkit.library.summary import format_limits
        from funnelkit.offline.verify import verify_library

        library = resolve_library(library)
        lib = read_library(library)
        with _progress() as progress:
            advance = RichReporter(progress).stage(
                f"simulating {samples} per funnel", len(lib.funnels)
            )
            checks = verify_library(lib, samples=samples, seed=seed, progress=lambda *a: advance())
        table = Table(
            title=f"Monte Carlo check of {library} ({samples} samples per funnel, seed {seed})"
        )
        for header in ("funnel", "escapes", "max V/rho", "worst strategy", "saturated steps",
                       "max |u|"):
            table.add_column(header)
        for c in checks:
            table.add_row(
                c.name,
                str(c.escapes),
                f"{c.max_ratio:.4f}",
                str(c.worst_strategy),
                f"{c.saturated_steps} ({100.0 * c.saturated_steps / (c.samples * c.steps):.2g}%)",
                ", ".join(f"{v:.3g}" for v in c.max_abs_input),
                style="red" if c.escapes else None,
            )
        console = Console()
        console.print(table)
        console.print(f"input limits {format_limits(lib.input_min, lib.input_max)}; the plant's "
                      "input is clipped to them")
        escapes = sum(c.escapes for c in checks)
        if escapes:
            fail(f"{escapes} simulated trajectories left their funnel", EXIT_ESCAPES)
        typer.echo("no escapes")
