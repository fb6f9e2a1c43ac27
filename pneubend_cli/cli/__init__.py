"""The `pneubend` command line: one module per group of commands, all on one Typer app."""

from pneubend_cli.cli import (  # noqa: F401  (register the commands)
    backends,
    daq,
    experiment,
    figures,
    identification,
    logs,
    report,
    robust,
    starter,
    sweep,
    tune,
)
from pneubend_cli.cli.app import app, main

__all__ = ["app", "main"]
