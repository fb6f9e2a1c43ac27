"""Command `report`: rebuild report.html in compare, sweep, tune, robust and imported-log directories."""

from pathlib import Path
from typing import Annotated

import typer

from pneubend_cli.cli.app import app, reported_errors


@app.command()
def report(
    directories: Annotated[
        list[Path],
        typer.Argument(
            help="Directories written by compare, sweep, tune, robust, or import-log (imported logs).",
            show_default=False,
        ),
    ],
) -> None:
    """Rebuild each directory's report.html (tables beside the paper's, figures, config, provenance) from its files
    alone: one self-contained page to open in a browser or print."""
    from pneubend_cli.report import write_report  # matplotlib: not for --help

    with reported_errors():
        for directory in directories:
            typer.echo(f"wrote {write_report(directory)}")
