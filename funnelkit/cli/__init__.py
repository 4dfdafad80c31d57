"""The command-line interface: a thin typer layer over the stages."""
