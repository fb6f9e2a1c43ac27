"""Command `identify`: probe the actuator's hysteresis (or read a CSV), measure its dead zones, fit the models."""

from pathlib import Path
from typing import Annotated

import typer
from pydantic import ValidationError

from pneubend_cli.api.configs import LoadedConfig
from pneubend_cli.cli.app import (
    BackendOption,
    CommandProgress,
    OptionalConfigArgument,
    OutOption,
    PlantOption,
    SeedOption,
    SetOption,
    app,
    console,
    load,
    only_with,
    reported,
)
from pneubend_cli.config.identify import IdentifyConfig
from pneubend_cli.config.shipped import DEFAULT_CONFIG_NAME, config_file
from pneubend_cli.core.errors import InputError
from pneubend_cli.core.number_text import number_problem, parse_int


@app.command()
def identify(
    config_path: OptionalConfigArgument = None,
    from_csv: Annotated[
        Path | None,
        typer.Option("--from-csv", help="Fit a CSV recorded elsewhere instead of driving a backend."),
    ] = None,
    input_col: Annotated[
        str | None, typer.Option("--input-col", help="With --from-csv: the input column (pressure; any unit).")
    ] = None,
    output_col: Annotated[
        str | None, typer.Option("--output-col", help="With --from-csv: the output column (angle; any unit).")
    ] = None,
    time_col: Annotated[
        str | None,
        typer.Option(
            "--time-col", help="With --from-csv: a time column (without one: samples by index, no mechanical lag)."
        ),
    ] = None,
    time_unit: Annotated[
        str | None,
        typer.Option(
            "--time-unit", help="With --time-col: its unit, s, ms or us (default: the column name's, time_ms, else s)."
        ),
    ] = None,
    held_out_from: Annotated[
        float | None,
        typer.Option(
            "--held-out-from", help="With --from-csv: hold out the rows from this time (time column's unit) or row on."
        ),
    ] = None,
    model: Annotated[
        str | None,
        typer.Option("--model", help="auto (default: every family, best on held-out data), twin, pi, gpi or preisach."),
    ] = None,
    smoothing: Annotated[
        str | None,
        typer.Option("--smoothing", help="Moving-average width in samples (1: none) or auto (from the sampling)."),
    ] = None,
    threshold: Annotated[
        float | None,
        typer.Option("--dead-zone-threshold", help="Dead-zone threshold in the output's units (default 2 % of range)"),
    ] = None,
    threshold_fraction: Annotated[
        float | None,
        typer.Option("--dead-zone-fraction", help="Dead-zone threshold as a fraction of the output's range."),
    ] = None,
    seed: SeedOption = None,
    out: OutOption = Path("results"),
    backend_name: BackendOption = None,
    plant: PlantOption = None,
    overrides: SetOption = None,
) -> None:
    """Drive the pressure loop alone through a slow triangle and reversal curves, tabulate the dead zones,
    fit every hysteresis model family and keep the best on held-out data; writes a run directory with
    hysteresis_model.json and (twin family) plant_fit.yaml for `run/compare --plant`."""
    progress = CommandProgress()
    with reported(progress):
        loaded = load(config_path or config_file(DEFAULT_CONFIG_NAME), overrides, plant, backend_name, seed)
        config = _with_analysis_options(loaded.config, model, smoothing, threshold, threshold_fraction)
        if from_csv is None:
            csv_options = {"--input-col": input_col, "--output-col": output_col, "--time-col": time_col,
                           "--time-unit": time_unit, "--held-out-from": held_out_from}  # fmt: skip
            only_with("--from-csv FILE", False, csv_options)
        else:
            if backend_name or seed is not None:
                raise InputError("--backend and --seed drive a backend; --from-csv fits recorded data instead")
            if time_unit and not time_col:
                raise InputError(
                    "--time-unit gives the unit of --time-col NAME; without a time column rows are samples"
                )
        # numba, pandas, scipy and matplotlib load once the config is valid, so an input error answers at once.
        from pneubend_cli.api.studies import identify as identify_hysteresis

        result = identify_hysteresis(
            LoadedConfig(config, loaded.anchor), out=out, from_csv=from_csv, input_col=input_col,
            output_col=output_col, time_col=time_col, time_unit=time_unit, held_out_from=held_out_from,
            progress=progress,
        )  # fmt: skip
    _report(result.analysis)


def _with_analysis_options(config, model, smoothing, threshold, threshold_fraction):
    """The config with identify's analysis options applied, validated as the config's own fields."""
    update = {}
    if model is not None:
        update["model"] = model
    if smoothing is not None:
        update["smoothing_samples"] = smoothing if smoothing == "auto" else _integer("--smoothing", smoothing)
    if threshold is not None and threshold_fraction is not None:
        raise InputError("--dead-zone-threshold and --dead-zone-fraction: give one (absolute or relative)")
    if threshold is not None:
        update["dead_zone_threshold"] = threshold
    if threshold_fraction is not None:
        update |= {"dead_zone_threshold_fraction": threshold_fraction, "dead_zone_threshold": None}
    if not update:
        return config
    options = {"model": "--model", "smoothing_samples": "--smoothing", "dead_zone_threshold": "--dead-zone-threshold",
               "dead_zone_threshold_fraction": "--dead-zone-fraction"}  # fmt: skip
    try:
        identify = IdentifyConfig.model_validate(config.identify.model_dump() | update)
    except ValidationError as exc:
        error = exc.errors()[0]
        option = options.get(str(error["loc"][0]), str(error["loc"][0]))
        raise InputError(f"{option}: {error['msg']}") from None
    return config.model_copy(update={"identify": identify})


def _integer(option: str, text: str) -> int:
    try:
        return parse_int(text)
    except ValueError:
        problem = number_problem(text) or f"{text!r}: expected a whole number of samples or auto"
        raise InputError(f"{option} {problem}") from None


def _report(result) -> None:
    # numpy and pandas: not for --help
    from pneubend_cli.identification.outputs import dead_zone_console_table, family_console_table, fit_console_table

    if result.skipped_angles_deg:
        skipped = ", ".join(f"{a:g}" for a in result.skipped_angles_deg)
        typer.echo(f"warning: reversal angles {skipped} deg lie outside the major loop; skipped", err=True)
    for note in result.fitting.warnings:
        typer.echo(f"warning: {note}", err=True)
    console.print(dead_zone_console_table(result.dead_zones, result.dead_zone_threshold, result.signals))
    console.print(family_console_table(result.fitting, result.signals))
    chosen = result.fitting.chosen
    console.print(
        f"chosen family: {chosen.family} (lowest {chosen.validation} RMSE); smoothing {result.smoothing_samples} "
        f"sample(s); families fitted in {result.fit_wall_time_s:.2f} s",
        soft_wrap=True,
    )
    fit = result.fit
    if fit is not None:
        held_out = "nothing held out" if fit.rmse_held_out_deg is None else f"held out {fit.rmse_held_out_deg:.3g}"
        unit = result.signals.output_unit or "in the output's units"
        console.print(
            f"twin fit RMSE: fitted {fit.rmse_fitted_deg:.3g}, {held_out} ({unit})",
            soft_wrap=True,
        )
        console.print(fit_console_table(fit, result.twin))
    console.print(f"identified in {result.wall_time_s:.2f} s; run directory: {result.run_dir}", soft_wrap=True)
    console.print(f"model: {result.run_dir / 'hysteresis_model.json'} ({chosen.family})", soft_wrap=True)
    if result.plant_fit_not_written is None:
        console.print(
            f"fitted twin: {result.run_dir / 'plant_fit.yaml'} (use with run/compare --plant)", soft_wrap=True
        )
    else:
        console.print(result.plant_fit_not_written, soft_wrap=True, markup=False)
