"""Commands about what ships with funnelkit: ``libraries`` (list them) and
``config`` (write a shipped config to start from)."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Optional

import typer

from funnelkit.cli.common import app, guarded
from funnelkit.core.errors import OutputError


def _config_column(config_yaml: str, name: str, configs: dict[str, Path]) -> str:
    """The shipped config a library was built from: the one whose text is the
    library's stored config."""
    same = [n for n, path in configs.items() if path.read_text(encoding="utf-8") == config_yaml]
    if same:
        return name if name in same else same[0]
    if name in configs:
        return f"{name} (changed since the build)"
    return "-"


@app.command("libraries")
def libraries_command() -> None:
    """List the shipped libraries: name, model, funnels and the config they were built from."""
    with guarded():
        from funnelkit.library.io import read_library
        from funnelkit.library.shipped import shipped_files, shipped_root

        configs = shipped_files("config")
        rows = [("name", "model", "funnels", "config")]
        for name, path in shipped_files("library").items():
            library = read_library(path)
            rows.append((name, library.model, str(len(library.funnels)),
                         _config_column(library.config_yaml, name, configs)))
        widths = [max(len(row[k]) for row in rows) for k in range(len(rows[0]))]
        for row in rows:
            typer.echo("  ".join(cell.ljust(w) for cell, w in zip(row, widths)).rstrip())
        root = shipped_root()
        typer.echo(f"{len(rows) - 1} shipped libraries in {root / 'libraries' if root else '-'}; "
                   "give one by name, e.g. funnelkit inspect plane2d")
        typer.echo(f"shipped configs (funnelkit config NAME): {', '.join(configs) or '-'}")


@app.command("config")
def config_command(
    name: str = typer.Argument(..., help="A shipped config's name, e.g. plane2d."),
    output: Optional[Path] = typer.Option(
        None, "-o", "--output", help="Write it to this file (default: stdout)."
    ),
    force: bool = typer.Option(False, "--force", help="Overwrite OUTPUT if it exists."),
) -> None:
    """Write a shipped build config, to edit and pass to funnelkit build."""
    with guarded():
        from funnelkit.library.outputs import probe_writable
        from funnelkit.library.shipped import shipped_config_text

        text = shipped_config_text(name)
        if output is None:
            sys.stdout.write(text)
            sys.stdout.flush()
            return
        folder = output.parent if str(output.parent) else Path(".")
        if output.is_dir():
            raise OutputError(f"{output}: is a folder; give a file name")
        if output.exists() and not force:
            raise OutputError(f"{output}: exists; refusing to overwrite it (it may hold your "
                              "edits; choose another path, or pass --force)")
        if not folder.is_dir():
            raise OutputError(f"{output}: cannot write, folder {folder} does not exist")
        probe_writable(folder, output)
        try:
            output.write_text(text, encoding="utf-8")
        except OSError as exc:
            raise OutputError(f"{output}: cannot write ({exc.strerror})") from None
        typer.echo(f"wrote {output} (shipped config {name}); build it with "
                   f"funnelkit build {output}", err=True)
