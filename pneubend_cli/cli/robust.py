"""Command `robust`."""

from pathlib import Path
from typing import Annotated

import typer

from pneubend_cli.cli.app import (
    CommandProgress,
    ConfigArgument,
    OutOption,
    PlantOption,
    ReferencesOption,
    SchedulerOption,
    SetOption,
    YesOption,
    app,
    load,
    reported,
)
from pneubend_cli.config.controller import Method


@app.command()
def robust(
    config_path: ConfigArgument,
    samples: Annotated[int, typer.Option("--samples", "-n", help="Plants to draw around the config's twin.")],
    vary: Annotated[
        list[str] | None,
        typer.Option(
            "--vary",
            help="PATH=DIST on a plant parameter: normal(mean,sd), uniform(lo,hi), lognormal(mu,sigma), +-20%, "
            "normal(+-5%), lognormal(+-10%) (default: the twin's documented variation).",
        ),
    ] = None,
    method: Annotated[
        list[str] | None, typer.Option("--method", "-m", help="A method to run, by name (default: the paper's five).")
    ] = None,
    references: ReferencesOption = None,
    scheduler: SchedulerOption = None,
    jobs: Annotated[
        int | None, typer.Option("--jobs", "-j", help="Local worker processes, 1 up to the cores (default: the cores).")
    ] = None,
    seed: Annotated[
        int | None, typer.Option("--seed", help="Seeds the plants and their noise (default: the config's).")
    ] = None,
    out: OutOption = Path("results"),
    plant: PlantOption = None,
    overrides: SetOption = None,
    yes: YesOption = False,
) -> None:
    """Monte Carlo over plant variation: every method on the same sampled plants, medians and paired ratios with CIs."""
    progress = CommandProgress(yes=yes)
    with reported(progress):
        from pneubend_cli.api.studies import robust as robust_study  # numba and the rest: once the config is valid

        config = load(config_path, overrides, plant, methods=method)
        result = robust_study(
            config, samples=samples, vary=vary, methods=method, references=references, jobs=jobs,
            scheduler=scheduler, seed=seed, out=out, progress=progress,
        )  # fmt: skip
    from pneubend_cli.analysis.robustness import markdown_summary  # pandas: not for --help

    labels = {name: Method(name).label for name in result.table["method"].unique()}
    typer.echo(markdown_summary(result.table, labels))
    typer.echo(f"robust directory: {progress.directory}")
