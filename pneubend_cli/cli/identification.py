"""Command `identify`: probe the actuator's hysteresis (or read a CSV), measure its dead zones, fit the models."""

from pathlib import Path
from typing import Annotated

import typer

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
    reported,
)
from pneubend_cli.config.loading import OptionValue
from pneubend_cli.config.shipped import DEFAULT_CONFIG_NAME, config_file
from pneubend_cli.core.errors import InputError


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
        if threshold is not None and threshold_fraction is not None:
            raise InputError("--dead-zone-threshold and --dead-zone-fraction: give one (absolute or relative)")
        analysis = [("--model", "model", model), ("--smoothing", "smoothing_samples", smoothing),
                    ("--dead-zone-threshold", "dead_zone_threshold", threshold),
                    ("--dead-zone-fraction", "dead_zone_threshold_fraction", threshold_fraction)]  # fmt: skip
        options = [OptionValue(flag, f"identify.{field}", v) for flag, field, v in analysis if v is not None]
        if threshold_fraction is not None:  # the fraction given replaces the config's absolute threshold
            options.append(OptionValue("--dead-zone-fraction", "identify.dead_zone_threshold", None))
        loaded = load(config_path or config_file(DEFAULT_CONFIG_NAME), overrides, plant, backend_name, seed,
                      options=options)  # fmt: skip
        if from_csv is not None and (backend_name or seed is not None):
            raise InputError("--backend and --seed drive a backend; --from-csv fits recorded data instead")
        # numba, pandas, scipy and matplotlib load once the config is valid, so an input error answers at once.
        from pneubend_cli.api.studies import identify as identify_hysteresis

        result = identify_hysteresis(
            loaded, out=out, from_csv=from_csv, input_col=input_col, output_col=output_col, time_col=time_col,
            time_unit=time_unit, held_out_from=held_out_from, progress=progress,
        )  # fmt: skip
    _report(result.analysis)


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
