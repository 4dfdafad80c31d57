"""``funnelkit figures``: the paper's Figures 3-5 into docs/figures/, and the 3-D
figures (the quad3d library, a flight through a seeded 3-D forest, its GIF)."""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer

from funnelkit.cli.common import app, guarded
from funnelkit.core.errors import OutputError
from funnelkit.library.shipped import DEFAULT_LIBRARY

DEFAULT_OUT = Path("docs/figures")
DEFAULT_LIBRARY3D = "quad3d"


@app.command("figures")
def figures_command(
    library: Path = typer.Option(DEFAULT_LIBRARY, "--library",
                                 help="The funnel library: a .h5 path, or a shipped name."),
    scenarios: Optional[Path] = typer.Option(
        None, "--scenarios", help="Folder holding fig4.json and fig5.json (default: the "
        "shipped scenarios, configs/scenarios in the repository)."),
    out: Path = typer.Option(DEFAULT_OUT, "-o", "--out", help="Output folder."),
    force: bool = typer.Option(False, "--force",
                               help="Overwrite fig3-5.png in OUT even if they are not PNGs."),
    library3d: Path = typer.Option(
        DEFAULT_LIBRARY3D, "--library3d", help="The 3-D library of the 3-D figures (a .h5 "
        "path, or a shipped name)."),
    three_d: bool = typer.Option(True, "--3d/--no-3d", help="Also draw the 3-D figures: "
                                 "quad3d_library.png, quad3d_flight.png, quad3d_flight.gif."),
) -> None:
    """Fly the Figure 4 and 5 scenarios and draw Figures 3, 4 and 5 (PNG); fly the 3-D
    library through a seeded 3-D forest and draw it (PNG, GIF)."""
    with guarded():
        from funnelkit.library.outputs import check_output_file
        from funnelkit.library.shipped import resolve_library, scenarios_dir
        from funnelkit.plots.figures3d import FIGURES3D_FILES
        from funnelkit.plots.paper import FIGURE_FILES, make_figures

        library = resolve_library(library)
        library3d = _checked_library3d(resolve_library(library3d)) if three_d else None
        scenarios = scenarios_dir() if scenarios is None else scenarios
        if out.exists() and not out.is_dir():
            raise OutputError(f"{out}: exists and is not a folder")
        if out.is_dir():
            for name in FIGURE_FILES + (FIGURES3D_FILES if three_d else ()):
                check_output_file(out / name, Path(name).suffix[1:], force)
        report = make_figures(out, library, scenarios)
        for name, facts in report.facts.items():
            for label, f in facts.items():
                offsets = ", ".join("-" if o is None else f"{o:+.2f} m" for o in f.marked_offsets)
                typer.echo(f"{name} {label}: {f.outcome}; offset from marked trees {offsets}; "
                           f"{'between' if f.between_marked else 'not between'} them; "
                           f"{sum(f.certified)}/{len(f.certified)} funnels certified; "
                           f"min clearance {f.min_clearance_m:.2f} m, to the walls "
                           f"{f.min_wall_clearance_m:.2f} m; exits {f.funnel_exits}")
        typer.echo("wrote " + ", ".join(str(p) for p in report.paths))
        if library3d is not None:
            from funnelkit.plots.figures3d import make_figures3d

            made = make_figures3d(out, library3d)
            log = made.log
            typer.echo(f"3-D flight: {log.outcome} at t = {log.time:.2f} s, {len(log.flown)} "
                       f"funnels flown{' one at a time' if made.one_at_a_time else ''}, "
                       f"min clearance {log.min_clearance:.2f} m; funnel exits "
                       f"{log.funnel_exits}")
            typer.echo("wrote " + ", ".join(str(p) for p in made.paths))


def _checked_library3d(path: Path) -> Path:
    """``path`` if it is a library whose model flies in 3-D (read to know)."""
    from funnelkit.core.errors import LibraryFormatError
    from funnelkit.library.io import read_library
    from funnelkit.models import MODELS

    model = MODELS[read_library(path).model]
    if len(model.position) != 3:
        raise LibraryFormatError(path, f"a {model.name} library flies in "
                                       f"{len(model.position)}-D; --library3d takes a 3-D "
                                       "library (or pass --no-3d)")
    return path
