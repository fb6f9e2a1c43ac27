"""Command `sweep`."""

from pathlib import Path
from typing import Annotated

import typer

from pneubend_cli.cli.app import (
    CommandProgress,
    ConfigArgument,
    MethodsOption,
    OutOption,
    PlantOption,
    ReferencesOption,
    SchedulerOption,
    SeedOption,
    ThreadsOption,
    YesOption,
    app,
    reported,
    reported_errors,
)
from pneubend_cli.config.controller import PAPER_METHODS, Method
from pneubend_cli.config.yaml_files import read_once
from pneubend_cli.core.errors import InputError
from pneubend_cli.core.rundir import new_run_dir, timestamp
from pneubend_cli.core.sizes import check_study_runs


@app.command()
def sweep(
    config_path: ConfigArgument,
    settings: Annotated[
        list[str],
        typer.Option(
            "--set",
            help="A setting to sweep: PATH=V1,V2,... (any config path); several --set give their Cartesian product.",
        ),
    ],
    method: MethodsOption = None,
    reference: ReferencesOption = None,
    jobs: ThreadsOption = None,
    seed: SeedOption = None,
    out: OutOption = Path("results"),
    plant: PlantOption = None,
    fixed: Annotated[
        list[str] | None, typer.Option("--fix", help="A setting held for every point: PATH=VALUE.")
    ] = None,
    yes: YesOption = False,
    scheduler: SchedulerOption = None,
) -> None:
    """Every method on every reference at each point of a grid of config settings, in parallel."""
    from pneubend_cli.experiment.sweep import (  # numpy, pandas, numba: not for --help
        check_jobs,
        check_method_not_set,
        default_jobs,
        parse_axis,
        run_sweep,
        sweep_size,
        sweep_tasks,
    )
    from pneubend_cli.experiment.workers import DaskRunner

    with reported_errors():
        axes = [parse_axis(text) for text in settings]
        check_method_not_set(axes, fixed or [], method)
        methods = list(dict.fromkeys(method or PAPER_METHODS))
        if scheduler is not None and jobs is not None:
            raise InputError("--jobs sets this machine's threads; with --scheduler the cluster's workers run the tasks")
        jobs = check_jobs(default_jobs() if jobs is None else jobs)
        fixed = fixed or []
        read = read_once()  # the config and its fragments, read once for the sweep's every point
        points, references, runs = sweep_size(config_path, fixed, plant or [], axes, methods, reference, read)
        typer.echo(f"sweep: {points} points x {references} references x {len(methods)} methods = {runs} runs", err=True)
        check_study_runs(runs, yes, "sweep")
        # Every point is validated here, before any directory is made.
        first, tasks = sweep_tasks(config_path, fixed, plant or [], axes, methods, reference, seed, read)
        runner = DaskRunner(scheduler) if scheduler else None
        sweep_dir = new_run_dir(out, f"{timestamp()}_sweep")
    progress = CommandProgress()
    progress.started(sweep_dir, kept=f"finished runs are in {sweep_dir / 'partial_summary.csv'}")
    try:
        with reported(progress):
            frame, failed = run_sweep(
                first, tasks, axes, methods, fixed, jobs, sweep_dir, lambda total: progress.bar("sweep", total), runner
            )
    finally:
        if runner:
            runner.close()
    if not failed.empty:
        typer.echo(f"{len(failed)} of {len(tasks)} runs diverged; they are listed in {sweep_dir / 'failed.csv'}")
    typer.echo(f"{len(tasks)} runs; lowest RMSE per reference and method:")
    if not frame.empty:
        best = frame.loc[frame.groupby(["reference", "method"], sort=False)["rmse_deg"].idxmin()]
        for row in best.itertuples(index=False):
            point = ", ".join(f"{a.path}={row[i]}" for i, a in enumerate(axes))
            typer.echo(f"  {row.reference:>12s} {Method(row.method).label:12s} {row.rmse_deg:.3g} deg at {point}")
    typer.echo(f"sweep directory: {sweep_dir}")
