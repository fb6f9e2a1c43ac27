"""The `pneubend` command line: one module per group of commands, all on one Typer app."""

from pneubend_cli.cli import daq, experiment  # noqa: F401  (register check-daq, emulate-rig; run, compare, references)
from pneubend_cli.cli.app import app, main

__all__ = ["app", "main"]
