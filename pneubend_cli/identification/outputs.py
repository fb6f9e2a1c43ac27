"""The files an identification writes: deadzones.csv, fit.csv, families.csv, hysteresis_model.json,
and, when the twin's family was fitted, fit.json and plant_fit.yaml.

Data first: the figures are drawn from these tables (and log.csv), and `pneubend plot`
redraws them from the files alone.
"""

from pathlib import Path

import numpy as np
import pandas as pd
import yaml

from pneubend_cli.config.plant import HysteresisConfig
from pneubend_cli.core.logfile import LogWriter
from pneubend_cli.core.rundir import write_json
from pneubend_cli.identification.columns import TableColumns
from pneubend_cli.identification.deadzones import DEAD_ZONE_COLUMNS, DeadZone
from pneubend_cli.identification.families import FamilyFits, Signals
from pneubend_cli.identification.fit import HysteresisFit
from pneubend_cli.identification.modelfile import file_sha256, write_model_file
from pneubend_cli.identification.record import IdentificationRecord
from pneubend_cli.identification.selection import FamilyResult, table_records

SIGNIFICANT_DIGITS = 6
FAMILIES_FILE = "families.csv"
BACKEND_SIGNALS = Signals("pressure", "kPa", "angle", "deg")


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
