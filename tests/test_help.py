"""What `--help` shows: flags as flags, and each command's arguments as they are."""

import re

import click
import pytest
import typer
from typer.testing import CliRunner

from pneubend_cli.cli import app
from pneubend_cli.report import KINDS

COMMANDS = sorted(typer.main.get_command(app).commands)


def help_of(*args: str) -> str:
    done = CliRunner().invoke(app, [*args, "--help"], terminal_width=200, env={"COLUMNS": "200"})
    assert done.exit_code == 0, done.output
    return done.output


@pytest.mark.parametrize("command", [None, *COMMANDS])
def test_a_flag_is_shown_without_a_value(command):
    """A flag takes no value: what follows it on its help line is its help (or its short form), never a type."""
    group = typer.main.get_command(app)
    params = group.get_params(click.Context(group)) if command is None else group.commands[command].params
    flags = ["--help", *(p.opts[0] for p in params if isinstance(p, click.Option) and p.is_flag)]
    output = help_of(*([] if command is None else [command]))
    for flag in flags:
        (following,) = re.findall(rf"│[ *]*{re.escape(flag)}\s+((?:-\w\s+)?\S+)", output)
        assert not following.split()[-1].startswith("<"), f"{flag}: {following}"
    assert "<bool>" not in output


def test_report_help_names_every_kind_of_directory_it_reports_on():
    output = help_of("report")
    for kind in KINDS:
        assert kind in output
