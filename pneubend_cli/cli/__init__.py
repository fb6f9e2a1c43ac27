"""The `pneubend` command line: one module per group of commands, all on one Typer app."""

from pneubend_cli.cli import (
    experiment,  # noqa: F401  (registers run, compare, references)
    sweep,  # noqa: F401  (registers sweep)
)
from pneubend_cli.cli.app import app, main

__all__ = ["app", "main"]
