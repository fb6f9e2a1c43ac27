"""Command `init`: an editable copy of the shipped configs and references, to start a project from."""

from pathlib import Path
from typing import Annotated

import typer

from pneubend_cli.cli.app import app, console, output_dir, reported_errors
from pneubend_cli.config.shipped import write_starter


@app.command()
def init(
    directory: Annotated[
        Path,
        typer.Argument(
            parser=output_dir,
            help="Directory to write configs/ and trajectories/ into (made if missing).",
            show_default=False,
        ),
    ],
) -> None:
    """Write the shipped configs (paper, rig_example) and references into DIRECTORY, to edit and run from there."""
    with reported_errors():
        written = write_starter(directory)
    for path in written:
        console.print(str(path))
    console.print(f"next: pneubend compare {directory / 'configs' / 'paper.yaml'}")
