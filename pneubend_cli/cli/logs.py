"""Command `import-log`: logs recorded by another loop into an `imported` directory (metrics, figures, report)."""

from pathlib import Path
from typing import Annotated

import typer

from pneubend_cli.cli.app import OutOption, app, console, reported_errors


@app.command("import-log")
def import_log(
    files: Annotated[list[Path], typer.Argument(help="CSV logs, one row per sample.", show_default=False)],
    columns: Annotated[
        str,
        typer.Option(
            "--columns",
            help="Which column is which: t=...,reference=...,angle=...,pressure=...[,valve=...]; a unit in "
            "brackets (t=time[ms]) or read from the column's name (theta_deg, p_kpa, time_s).",
            show_default=False,
        ),
    ],
    labels: Annotated[
        list[str] | None, typer.Option("--label", help="A name per file, in order (default: the files' names).")
    ] = None,
    out: OutOption = Path("results"),
) -> None:
    """Score logs from any loop with pneubend's metrics; write their figures, a summary.csv across them and
    report.html. The sample rate is inferred; irregular sampling (an interval more than 1 % off the mean)
    is refused at its row."""
    from pneubend_cli.api.logs import import_logs  # pandas: not for --help

    with reported_errors():
        directory = import_logs(files, columns, labels or (), out)
    summary = (directory / "summary.csv").read_text().splitlines()
    for line in summary:
        console.print(line, highlight=False, soft_wrap=True)
    typer.echo(f"imported directory: {directory}")
