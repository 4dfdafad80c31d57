"""``funnelkit figures``: the paper's Figures 3-5 into docs/figures/."""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer

from funnelkit.cli.common import app, guarded
from funnelkit.core.errors import OutputError
from funnelkit.library.shipped import DEFAULT_LIBRARY

DEFAULT_OUT = Path("docs/figures")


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
) -> None:
    """Fly the Figure 4 and 5 scenarios and draw Figures 3, 4 and 5 (PNG)."""
    with guarded():
        from funnelkit.library.outputs import check_output_file
        from funnelkit.library.shipped import resolve_library, scenarios_dir
        from funnelkit.plots.paper import FIGURE_FILES, make_figures

        library = resolve_library(library)
        scenarios = scenarios_dir() if scenarios is None else scenarios
        if out.exists() and not out.is_dir():
            raise OutputError(f"{out}: exists and is not a folder")
        if out.is_dir():
            for name in FIGURE_FILES:
                check_output_file(out / name, "png", force)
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
