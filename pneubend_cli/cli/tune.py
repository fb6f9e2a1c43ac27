"""Command `tune`."""

from pathlib import Path
from typing import Annotated

import typer

from pneubend_cli.cli.app import (
    BackendOption,
    CommandProgress,
    ConfigArgument,
    MethodsOption,
    OutOption,
    ParamsOption,
    PlantOption,
    SeedOption,
    SetOption,
    ThreadsOption,
    app,
    console,
    load,
    reported,
)

RefsOption = Annotated[list[str] | None, typer.Option(help="A reference name (config or tune.train) or a CSV file.")]


@app.command()
def tune(
    config_path: ConfigArgument,
    method: MethodsOption = None,
    trials: Annotated[
        int | None, typer.Option("--trials", help="Trials per method in this process (default: tune.trials).")
    ] = None,
    budget_s: Annotated[
        float | None, typer.Option("--budget-s", help="Instead of --trials: wall seconds per method.")
    ] = None,
    train: RefsOption = None,
    test: RefsOption = None,
    storage: Annotated[
        str | None,
        typer.Option(
            help="Study storage: postgresql://USER@HOST/DB, sqlite:///FILE or journal:FILE "
            "(default: study.db in the tune directory)."
        ),
    ] = None,  # fmt: skip
    study: Annotated[
        str | None, typer.Option(help="Study name; the same name resumes it (default: a new one).")
    ] = None,
    jobs: ThreadsOption = None,
    seed: SeedOption = None,
    out: OutOption = Path("results"),
    backend_name: BackendOption = None,
    allow_rig: Annotated[
        bool, typer.Option("--allow-rig", help="With the daq backend: run the trials on the real rig.")
    ] = False,
    repeats: Annotated[
        int, typer.Option("--repeats", help="Independent studies per method (sampler seeds derived from --seed).")
    ] = 1,
    plant: PlantOption = None,
    params: ParamsOption = None,
    overrides: SetOption = None,
) -> None:
    """Tune every method with the same budget (Optuna), then compare paper and tuned gains on held-out references.

    Each study's first trial is the config's gains. With --repeats N each method is tuned N times
    (other sampler seeds) and every held-out figure is given as a mean with its 95 % interval.

    On the rig (--backend daq) only with --allow-rig: one trial at a time through the interlocks, vented
    after every run, at most 20 trials per method, on the --train references named (required).
    """
    progress = CommandProgress()
    with reported(progress):
        config = load(config_path, overrides, plant, backend_name, params_files=params, methods=method)
        from pneubend_cli.api.studies import tune as tune_methods  # Optuna and the rest: once the config is valid

        result = tune_methods(
            config, methods=method, trials=trials, budget_s=budget_s, train=train, test=test, storage=storage,
            study=study, jobs=jobs, seed=seed, out=out, allow_rig=allow_rig, repeats=repeats, progress=progress,
        )  # fmt: skip
    from pneubend_cli.tuning.report import UNITS, formatted_table  # Optuna: not for --help

    console.print(formatted_table(result.table).to_string(), soft_wrap=True, highlight=False)
    console.print(UNITS, highlight=False, soft_wrap=True)
    for line in result.lines:
        console.print(line, soft_wrap=True, highlight=False)
    console.print(f"tune directory: {result.directory}")
