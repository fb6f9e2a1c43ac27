"""Commands `run`, `compare` and `references`."""

from pathlib import Path
from typing import Annotated

import typer

from pneubend_cli.cli.app import (
    BackendOption,
    CommandProgress,
    ConfigArgument,
    MethodsOption,
    OptionalConfigArgument,
    OutOption,
    ParamsOption,
    PlantOption,
    ReferencesOption,
    SeedOption,
    SetOption,
    app,
    console,
    load,
    output_dir,
    reported,
    reported_errors,
)
from pneubend_cli.config.controller import Method
from pneubend_cli.config.shipped import DEFAULT_CONFIG_NAME, config_file

NoLogOption = Annotated[
    bool,
    typer.Option(
        "--no-log",
        help="Keep no log (nor figures) in the run directories, only config, manifest and metrics; "
        "the metrics still use every tick.",
    ),
]


@app.command()
def run(
    config_path: ConfigArgument,
    method: Annotated[
        Method | None, typer.Option("--method", "-m", help="Control method (default: the config's).")
    ] = None,
    reference: Annotated[
        str | None,
        typer.Option(
            "--reference",
            "--trajectory",
            "-t",
            help="A reference name from the config, or a CSV file; --trajectory is the former name.",
        ),
    ] = None,  # fmt: skip
    seed: SeedOption = None,
    out: OutOption = Path("results"),
    backend_name: BackendOption = None,
    plant: PlantOption = None,
    params: ParamsOption = None,
    overrides: SetOption = None,
    no_log: NoLogOption = False,
) -> None:
    """Track one reference with one method; writes a new run directory under --out."""
    progress = CommandProgress()
    with reported(progress):
        config = load(config_path, overrides, plant, backend_name, seed, params, [method] if method else None)
        from pneubend_cli.api.simulation import simulate  # numpy, pandas and the rest: once the config is valid

        result = simulate(config, method=method, reference=reference, out=out, progress=progress, keep_log=not no_log)
    m = result.metrics
    abs_ave = "undefined" if m.e_abs_ave_pct is None else f"{m.e_abs_ave_pct:.3g} %"
    console.print(
        f"{Method(result.method).label} on {result.reference}: RMSE {m.rmse_deg:.3g} deg, e_max {m.e_max_deg:.3g}, "
        f"e_min {m.e_min_deg:.3g} deg, |e|_ave {abs_ave}, Var {m.var_deg2:.3g} deg^2"
    )
    warn_undefined([m])
    warn_start([result.manifest])
    console.print(f"run directory: {result.directory}")


@app.command()
def compare(
    config_path: OptionalConfigArgument = None,
    references: ReferencesOption = None,
    method: MethodsOption = None,
    model: Annotated[
        Path | None,
        typer.Option(
            "--model",
            help="A hysteresis_model.json (from identify): adds the inverse-model methods beside the five.",
        ),
    ] = None,
    seed: SeedOption = None,
    out: OutOption = Path("results"),
    backend_name: BackendOption = None,
    plant: PlantOption = None,
    params: ParamsOption = None,
    overrides: SetOption = None,
    no_log: NoLogOption = False,
) -> None:
    """Every method on every reference, with the paper's Tables III/IV beside the twin's; with --model, the
    inverse-model methods beside the paper's five."""
    progress = CommandProgress()
    with reported(progress):
        config = load(
            config_path or config_file(DEFAULT_CONFIG_NAME), overrides, plant, backend_name, seed, params, method
        )
        from pneubend_cli.api.simulation import compare as compare_methods  # likewise

        result = compare_methods(
            config, methods=method, references=references, model=model, out=out, progress=progress, keep_log=not no_log
        )
    from pneubend_cli.analysis.metrics import ABS_AVE_DEFINITION  # numpy: not for --help
    from pneubend_cli.analysis.paper_tables import PAPER_TABLES
    from pneubend_cli.analysis.tables import console_table

    for reference in dict.fromkeys(name for name, _ in result.runs):
        table = {Method(m): run.metrics for (name, m), run in result.runs.items() if name == reference}
        console.print(console_table(reference, table, PAPER_TABLES.get(reference)))
    console.print(f"{ABS_AVE_DEFINITION}; e = theta_d - theta_measured; best in bold.")
    warn_undefined([run.metrics for run in result.runs.values()])
    warn_start([run.manifest for run in result.runs.values()])
    console.print(f"compare directory: {result.directory}")


@app.command()
def references(
    config_path: ConfigArgument,
    out: Annotated[Path, typer.Option("--out", "-o", parser=output_dir, help="Directory for the CSV files.")] = Path(
        "."
    ),
    force: Annotated[bool, typer.Option("--force", help="Overwrite existing CSV files.")] = False,
) -> None:
    """Write every reference of a config (generators included) as a `t_s,angle_deg` CSV at the control rate."""
    from pneubend_cli.references.resolve import export_references, tracked_references  # numpy: not for --help

    with reported_errors():
        config = load(config_path, None).config
        dt_s, theta_max_deg = config.controller.dt_s, config.controller.tuner.theta_max_deg
        built = [built for _, built in tracked_references(config.references, config_path.resolve().parent, None,
                                                           dt_s, theta_max_deg)]  # fmt: skip
        for path in export_references(built, dt_s, out, force):
            console.print(f"wrote {path}")


def warn_undefined(metrics: list) -> None:
    """One warning per metric that is undefined for some run, with why (never a `nan` in a table)."""
    reasons = {name: why for m in metrics for name, why in m.undefined().items()}
    for name, why in reasons.items():
        typer.echo(f"warning: {name} is undefined ({why}); shown as 'undefined'", err=True)


def warn_start(manifests: list[dict]) -> None:
    """The runs' warnings (a reference that starts away from rest), each once."""
    for warning in dict.fromkeys(w for manifest in manifests for w in manifest.get("warnings", [])):
        typer.echo(f"warning: {warning}", err=True)
