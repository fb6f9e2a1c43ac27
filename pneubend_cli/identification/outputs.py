"""The files an identification writes (deadzones.csv, fit.csv, families.csv, hysteresis_model.json and, when
the twin's family was fitted, fit.json and plant_fit.yaml), their columns, and the tables `identify` prints.

The analysis and the figures work on the backend's column names (`t_s`, `pressure_kpa`,
...); a CSV's files use its own names and units ("time [ms]", "stroke [mm]"):
`TableColumns.to_files` renames a table for its file, `from_files` reads one back.
"""

import math
from pathlib import Path
from typing import NamedTuple

import numpy as np
import pandas as pd
import yaml
from rich.markup import escape
from rich.table import Table

from pneubend_cli.config.plant import HysteresisConfig, PlantConfig
from pneubend_cli.core.errors import InputError
from pneubend_cli.core.logfile import LogWriter
from pneubend_cli.core.rundir import write_json
from pneubend_cli.identification.deadzones import DEAD_ZONE_COLUMNS, DeadZone
from pneubend_cli.identification.families import FamilyFits, FamilyResult, Signals, table_records
from pneubend_cli.identification.modelfile import file_sha256, write_model_file
from pneubend_cli.identification.models.twin import HysteresisFit
from pneubend_cli.identification.record import TIME_UNITS_S, IdentificationRecord

SIGNIFICANT_DIGITS = 6
FAMILIES_FILE = "families.csv"
BACKEND_SIGNALS = Signals("pressure", "kPa", "angle", "deg")
SEGMENT, DIRECTION = "segment", "direction"  # the same in every table
_ROLES = ("time", "input", "output", "model", "width", "rate")


class TableColumns(NamedTuple):
    """The header of each quantity in the tables, and the unit of the time column's values."""

    time: str = "t_s"
    input: str = "pressure_kpa"
    output: str = "angle_deg"
    model: str = "model_deg"  # the chosen family's prediction (fit.csv)
    width: str = "width_kpa"  # a dead zone's width, in the input's unit (deadzones.csv)
    rate: str = "rate_kpa_s"  # the input's rate into a reversal, per second (deadzones.csv)
    family_format: str = "model_{family}"  # each family's prediction (fit.csv)
    time_unit: str = "s"  # of the time column's values: s, ms, us, or "sample" (a row index)

    def family(self, name: str) -> str:
        return self.family_format.format(family=name)

    def to_files(self, table: pd.DataFrame) -> pd.DataFrame:
        """`table` (in the backend's names, its time in s) with these headers and this time unit."""
        roles = {getattr(BACKEND_COLUMNS, role): getattr(self, role) for role in _ROLES}
        prefix = BACKEND_COLUMNS.family("")
        renames = {
            name: roles[name] if name in roles else self.family(name.removeprefix(prefix))
            for name in table.columns
            if name in roles or name.startswith(prefix)
        }
        renamed = table.rename(columns=renames)
        if self.time in renamed.columns and TIME_UNITS_S.get(self.time_unit, 1.0) != 1.0:
            in_unit = renamed[self.time].to_numpy(dtype=float) / TIME_UNITS_S[self.time_unit]
            # To the 15 digits a float always keeps: the CSV's own times, not 4020.0000000000005 ms for 4020.
            renamed[self.time] = [float(f"{value:.15g}") for value in in_unit]
        return renamed

    def from_files(self, table: pd.DataFrame) -> pd.DataFrame:
        """A table read from its file, in the backend's names and its time in s (the inverse of `to_files`)."""
        roles = {getattr(self, role): getattr(BACKEND_COLUMNS, role) for role in _ROLES}
        before, _, after = self.family_format.partition("{family}")
        renames = {}
        for header in table.columns:
            if header in roles:
                renames[header] = roles[header]
            elif header.startswith(before) and header.endswith(after) and len(header) > len(before) + len(after):
                renames[header] = BACKEND_COLUMNS.family(header[len(before) : len(header) - len(after)])
        back = table.rename(columns=renames)
        if BACKEND_COLUMNS.time in back.columns and self.time_unit in TIME_UNITS_S:
            back[BACKEND_COLUMNS.time] = back[BACKEND_COLUMNS.time] * TIME_UNITS_S[self.time_unit]
        return back

    def units(self, signals: Signals) -> dict[str, str]:
        """Each header's unit (for a result's `units`); a quantity without a unit is left out."""
        time_unit = None if self.time_unit == "sample" else self.time_unit
        rate_unit = f"{signals.input_unit}/s" if signals.input_unit else "1/s"
        units = {self.time: time_unit, self.input: signals.input_unit, self.output: signals.output_unit,
                 self.model: signals.output_unit, self.width: signals.input_unit, self.rate: rate_unit}  # fmt: skip
        return {header: unit for header, unit in units.items() if unit}


BACKEND_COLUMNS = TableColumns()


def csv_columns(signals: Signals, time_name: str | None, time_unit: str) -> TableColumns:
    """The tables' headers for a CSV's pair ("voltage [V]"), its time column ("time [ms]", or "sample"
    without one); refused, before anything is written, when two of them would be one header."""
    output = _label(signals.output_name, signals.output_unit)
    unit = f" [{signals.output_unit}]" if signals.output_unit else ""
    columns = TableColumns(
        time=_label(time_name, time_unit) if time_name else "sample",
        input=_label(signals.input_name, signals.input_unit),
        output=output,
        model=f"model {output}",
        width=_label("width", signals.input_unit),
        rate=_label("rate", f"{signals.input_unit}/s" if signals.input_unit else "1/s"),
        family_format="model_{family}" + unit,
        time_unit=time_unit if time_name else "sample",
    )
    headers = [getattr(columns, role) for role in _ROLES] + [SEGMENT, DIRECTION]
    twice = sorted({header for header in headers if headers.count(header) > 1})
    if twice:
        raise InputError(
            f"columns {signals.input_name!r}, {signals.output_name!r}"
            f"{f', {time_name!r}' if time_name else ''}: the identification tables would name two columns "
            f"{', '.join(map(repr, twice))}; rename one"
        )
    return columns


def _label(name: str, unit: str | None) -> str:
    return f"{name} [{unit}]" if unit else name


def dead_zone_table(zones: list[DeadZone]) -> pd.DataFrame:
    """One row per reversal, in the backend's names (`columns`): direction, angle and pressure at it, width
    (NaN: the angle never moved back)."""
    return pd.DataFrame([zone[: len(DEAD_ZONE_COLUMNS)] for zone in zones], columns=list(DEAD_ZONE_COLUMNS))


def fit_table(record: IdentificationRecord, chosen: FamilyResult, results: list[FamilyResult]) -> pd.DataFrame:
    """In the backend's names (`columns`): measured output and the chosen model's (`model_deg`) at every
    sample, which segment (0 fitted, > 0 held out), then every family's prediction (`model_<family>`)."""
    time = record.time_s if record.time_s is not None else np.arange(record.pressure_kpa.size, dtype=float)
    table = {
        "t_s": time,
        "pressure_kpa": record.pressure_kpa,
        "angle_deg": record.angle_deg,
        "model_deg": chosen.prediction,
        "segment": record.segment,
    }
    return pd.DataFrame(table | {f"model_{r.family}": r.prediction for r in results})


def write_hysteresis_model(
    path: Path,
    chosen: FamilyResult,
    fitting: FamilyFits,
    record: IdentificationRecord,
    signals: Signals,
    data_file: Path,
    dead_zone_threshold: float,
    smoothing_samples: int,
) -> None:
    """hysteresis_model.json for the chosen family (format in `modelfile`)."""
    output_range = float(np.ptp(record.angle_deg))
    row = fitting.table[fitting.table["family"] == chosen.family].iloc[0]
    held_out = chosen.validation == "held-out"
    write_model_file(
        path,
        chosen.model,
        {
            "input": {"name": signals.input_name, "unit": signals.input_unit},
            "output": {"name": signals.output_name, "unit": signals.output_unit},
            "fit": {
                "validation": chosen.validation,
                "output_range": output_range,
                "rmse_fitted": chosen.rmse_fitted,
                "rmse_fitted_percent": float(row["rmse_fitted_percent"]),
                "rmse_held_out": chosen.rmse_validation if held_out else None,
                "rmse_held_out_percent": float(row["rmse_validation_percent"]) if held_out else None,
                "rmse_cross_validation": None if held_out else chosen.rmse_validation,
                "rmse_cross_validation_percent": None if held_out else float(row["rmse_validation_percent"]),
                "max_error_validation": chosen.max_error_validation,
                "input_smoothing_samples": smoothing_samples,
                "dead_zone_threshold": dead_zone_threshold,
            },
            "data": {
                "file": data_file.name,
                "sha256": file_sha256(data_file),
                "rows": int(record.pressure_kpa.size),
                "held_out_rows": int(record.held_out.sum()),
            },
            "warnings": fitting.warnings,
            "families": table_records(fitting.table),
        },
    )


def write_tables(run_dir: Path, dead_zones: pd.DataFrame, fits: pd.DataFrame, columns: TableColumns) -> None:
    """deadzones.csv and fit.csv, headed with `columns` (the data's own names and units)."""
    columns.to_files(dead_zones).to_csv(run_dir / "deadzones.csv", index=False, float_format="%.6g")
    fits = columns.to_files(fits)
    with LogWriter(run_dir / "fit.csv", tuple(fits.columns)) as fit_csv:  # as log.csv: exact, shortest text
        fit_csv.append(fits.to_numpy(dtype=float))


def plant_fragment(fit: HysteresisFit) -> dict:
    """The fitted twin as a `plant:` fragment that `run --plant` and `compare --plant` merge over a config."""
    hysteresis = {key: _rounded(value) for key, value in fit.hysteresis.model_dump().items()}
    plant: dict = {"hysteresis": hysteresis, "sensors": {"pressure_offset_kpa": _rounded(fit.pressure_offset_kpa)}}
    if fit.mechanical_lag == "fit":
        plant["mechanics"] = {"natural_frequency_hz": _rounded(fit.natural_frequency_hz)}
    return {"plant": plant}


def plant_fit_refusal(signals: Signals) -> str | None:
    """Why the twin's fit cannot be a plant fragment (kPa in, deg out, as the plant's parameters are), or None."""
    if (signals.input_unit, signals.output_unit) == (BACKEND_SIGNALS.input_unit, BACKEND_SIGNALS.output_unit):
        return None
    given = f"{_named(signals.input_name, signals.input_unit)} to {_named(signals.output_name, signals.output_unit)}"
    return (
        f"plant_fit.yaml not written: the data map {given}; a plant fragment maps a pressure in kPa to an angle "
        "in deg (hysteresis_model.json holds the fit in the data's own units)"
    )


def write_plant_fit(path: Path, fit: HysteresisFit, source: str, signals: Signals) -> None:
    """plant_fit.yaml: the fitted twin as a `plant:` fragment, with the units it was identified in."""
    unit = signals.output_unit
    held_out = "none held out" if fit.rmse_held_out_deg is None else f"held out {fit.rmse_held_out_deg:.3g} {unit}"
    header = (
        f"# Fitted twin, identified from {source}.\n"
        f"# Play bank and static map fitted by least squares: RMSE fitted {fit.rmse_fitted_deg:.3g} {unit}, "
        f"{held_out}.\n"
        f"# Mechanical lag: {_lag_note(fit)}.\n"
        "# Use it over a config: pneubend compare CONFIG --plant plant_fit.yaml\n"
    )
    units = {
        "identified_from": {
            "input": {"name": signals.input_name, "unit": signals.input_unit},
            "output": {"name": signals.output_name, "unit": signals.output_unit},
        }
    }
    body = yaml.safe_dump({**plant_fragment(fit), **units}, sort_keys=False, default_flow_style=None)
    path.write_text(header + body)


def _named(name: str, unit: str | None) -> str:
    return f"{name} [{unit}]" if unit else f"{name} (no unit)"


def write_fit_summary(path: Path, fit: HysteresisFit, twin: HysteresisConfig | None) -> None:
    """fit.json: the fitted parameters, RMSEs (per segment too), and the twin's true values when known."""
    write_json(
        path,
        {
            "model": "generalised Prandtl-Ishlinskii play bank (bands band_i p/(1+p/p_sat)), static map "
            "gain S (1-exp(-z/S)), second-order mechanical lag",
            "hysteresis": fit.hysteresis.model_dump(),
            "pressure_offset_kpa": fit.pressure_offset_kpa,
            "mechanical_lag": fit.mechanical_lag,
            "natural_frequency_hz": fit.natural_frequency_hz,
            "damping_ratio": fit.damping_ratio,
            "rmse_fitted_deg": fit.rmse_fitted_deg,
            "rmse_held_out_deg": fit.rmse_held_out_deg,
            "rmse_by_segment_deg": {str(k): v for k, v in fit.rmse_by_segment_deg.items()},
            "evaluations": fit.evaluations,
            "optimiser_message": fit.message,
            "twin_hysteresis": twin.model_dump() if twin is not None else None,
        },
    )


def _lag_note(fit: HysteresisFit) -> str:
    if fit.mechanical_lag == "fit":
        return f"natural frequency fitted ({fit.natural_frequency_hz:.3g} Hz), damping {fit.damping_ratio:g} held"
    if fit.mechanical_lag == "config":
        return f"taken from the config ({fit.natural_frequency_hz:g} Hz, damping {fit.damping_ratio:g})"
    return "none (a rate-independent fit)"


def _rounded(value):
    if isinstance(value, list):
        return [_rounded(v) for v in value]
    return float(f"{value:.{SIGNIFICANT_DIGITS}g}")


def _with_unit(name: str, unit: str | None) -> str:
    """A column heading with its unit, escaped: rich would take a bare ``[deg]`` for a style and drop it."""
    return escape(f"{name} [{unit}]") if unit else name


def dead_zone_console_table(zones: list[DeadZone], threshold: float, signals: Signals) -> Table:
    out_unit = f" {signals.output_unit}" if signals.output_unit else ""
    title = f"dead zones ({signals.output_name} moved back {threshold:.3g}{out_unit})"
    table = Table(title=title, title_justify="left")
    rate_unit = f"{signals.input_unit}/s" if signals.input_unit else "per s"
    names = ("direction", _with_unit(signals.output_name, signals.output_unit),
             _with_unit(signals.input_name, signals.input_unit), _with_unit("width", signals.input_unit),
             _with_unit("rate", rate_unit))  # fmt: skip
    for name in names:
        table.add_column(name, justify="left" if name == "direction" else "right")
    for zone in zones:
        width = "-" if math.isnan(zone.width_kpa) else f"{zone.width_kpa:.4g}"
        rate = "-" if math.isnan(zone.rate_kpa_s) else f"{zone.rate_kpa_s:.3g}"
        table.add_row(zone.direction, f"{zone.angle_deg:.4g}", f"{zone.pressure_kpa:.4g}", width, rate)
    return table


def family_console_table(fitting: FamilyFits, signals: Signals) -> Table:
    """Fitted and validation RMSE of every family, absolute and in % of the output's range."""
    unit = escape(f" [{signals.output_unit}]") if signals.output_unit else ""
    validation = fitting.chosen.validation
    title = f"model families (val.: {validation}; % of the output's range; * chosen)"
    table = Table(title=title, title_justify="left")
    for name in ("family", f"fit RMSE{unit}", "fit %", f"val. RMSE{unit}", "val. %", f"val. max{unit}", "s",
                 "warn."):  # fmt: skip
        table.add_column(name, justify="left" if name == "family" else "right")
    for row in fitting.table.itertuples():
        table.add_row(
            f"{row.family}{' *' if row.chosen else ''}", f"{row.rmse_fitted:.3g}", f"{row.rmse_fitted_percent:.2f}",
            f"{row.rmse_validation:.3g}", f"{row.rmse_validation_percent:.2f}", f"{row.max_error_validation:.3g}",
            f"{row.fit_time_s:.2f}", str(row.warnings),
        )  # fmt: skip
    return table


def fit_console_table(fit: HysteresisFit, twin: PlantConfig | None) -> Table:
    """Fitted parameters; with the sim, the twin's true values beside them."""
    table = Table(title="fitted twin family", title_justify="left")
    table.add_column("parameter")
    table.add_column("fitted", justify="right")
    if twin is not None:
        table.add_column("twin (true)", justify="right")
    h, true = fit.hysteresis, twin.hysteresis if twin else None
    rows = []
    for i, (band, weight) in enumerate(zip(h.band_fractions, h.weights)):
        # Operators are sorted by band in both; the twin may have another count.
        known = true is not None and i < len(true.band_fractions)
        rows.append((f"band_fractions[{i}]", f"{band:.3f}", known and f"{true.band_fractions[i]:.3f}"))
        rows.append((f"weights[{i}] (normalised)", f"{weight:.3f}", known and f"{_normalised(true.weights)[i]:.3f}"))
    for field in ("band_saturation_pressure_kpa", "angle_gain_deg_per_kpa", "saturation_pressure_kpa"):
        rows.append((field, f"{getattr(h, field):.4g}", true and f"{getattr(true, field):.4g}"))
    offset = twin and f"{twin.sensors.pressure_offset_kpa:.3g}"
    rows.append(("sensors.pressure_offset_kpa", f"{fit.pressure_offset_kpa:.3g}", offset))
    if fit.natural_frequency_hz is not None:
        kind = "fitted" if fit.mechanical_lag == "fit" else "config"
        frequency = twin and f"{twin.mechanics.natural_frequency_hz:.3g}"
        rows.append((f"mechanics.natural_frequency_hz ({kind})", f"{fit.natural_frequency_hz:.3g}", frequency))
    for name, fitted, known in rows:
        table.add_row(name, fitted, *([known or "-"] if twin is not None else []))
    return table


def _normalised(weights: list[float]) -> list[float]:
    total = sum(weights)
    return [w / total for w in weights]
