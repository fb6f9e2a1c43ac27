"""Command `plot`: redraw figures from saved run, compare and identify directories."""

from enum import Enum
from pathlib import Path
from typing import Annotated, Literal

import typer

from pneubend_cli.cli.app import app, output_dir, reported_errors
from pneubend_cli.plots.names import ALL_KINDS

Kind = Enum("Kind", {name: name for name in (*ALL_KINDS, "all")}, type=str)


@app.command()
def plot(
    directories: Annotated[
        list[Path], typer.Argument(help="Run, compare or identify directories.", show_default=False)
    ],
    kind: Annotated[
        list[Kind] | None,
        typer.Option("--kind", "-k", help="Figures to draw (repeatable); default all the directories support."),
    ] = None,
    out: Annotated[
        Path | None,
        typer.Option(
            "--out", "-o", parser=output_dir, help="Directory for the figures (default: the one directory given)."
        ),
    ] = None,
    fmt: Annotated[Literal["png", "pdf", "svg"], typer.Option("--format", "-f", help="File format.")] = "png",
    model: Annotated[
        Path | None,
        typer.Option("--model", help="With --kind loop: draw this hysteresis_model.json over the measured loop."),
    ] = None,
) -> None:
    """Regenerate figures from saved logs alone: tracking (Figs. 5, 7), error, pressure (Fig. 6), gains (Fig. 8),
    loop (Fig. 3b); for identify directories also hysteresis (Fig. 3), deadzones and fit; with --model, a
    fitted hysteresis model driven by each log's measured input over its loop."""
    from pneubend_cli.plots.saved import regenerate_figures  # matplotlib: not for --help

    target = out if out is not None or len(directories) != 1 else directories[0]
    existing = _files_in(target)
    with reported_errors():
        paths = regenerate_figures(directories, [k.value for k in kind] if kind else ["all"], out, fmt, model)
    for path in paths:
        typer.echo(f"wrote {path}")
    replaced = [path.name for path in paths if path in existing]
    if replaced:
        typer.echo(
            f"replaced {len(replaced)} existing figure(s) in {target}: {', '.join(replaced)}"
            " (pass --out DIR to keep them)",
            err=True,
        )


def _files_in(directory: Path | None) -> set[Path]:
    """The files in `directory` before any figure is drawn, to name those a figure replaces."""
    if directory is None or not directory.is_dir():
        return set()
    try:
        return {path for path in directory.iterdir() if path.is_file()}
    except OSError:  # unreadable: regenerate_figures names the problem
        return set()
