"""The files an identification writes: deadzones.csv, fit.csv, fit.json and plant_fit.yaml.

Data first: the figures are drawn from these tables (and log.csv), and `pneubend plot`
redraws them from the files alone.
"""

from pathlib import Path

import numpy as np
import pandas as pd
import yaml

from pneubend_cli.config.plant import HysteresisConfig
from pneubend_cli.experiment.logfile import CsvLog
from pneubend_cli.experiment.rundir import write_json
from pneubend_cli.identification.deadzones import DEAD_ZONE_COLUMNS, DeadZone
from pneubend_cli.identification.fit import HysteresisFit
from pneubend_cli.identification.record import IdentificationRecord

SIGNIFICANT_DIGITS = 6


def dead_zone_table(zones: list[DeadZone]) -> pd.DataFrame:
    """One row per reversal: direction, angle and pressure at it, width (NaN: the angle never moved back)."""
    return pd.DataFrame([zone[: len(DEAD_ZONE_COLUMNS)] for zone in zones], columns=list(DEAD_ZONE_COLUMNS))


def fit_table(record: IdentificationRecord, fit: HysteresisFit) -> pd.DataFrame:
    """Measured and model angle at every sample, and which segment (0 fitted, > 0 held out)."""
    time = record.time_s if record.time_s is not None else np.arange(record.pressure_kpa.size, dtype=float)
    return pd.DataFrame(
        {
            "t_s": time,
            "pressure_kpa": record.pressure_kpa,
            "angle_deg": record.angle_deg,
            "model_deg": fit.model_angle_deg,
            "segment": record.segment,
        }
    )


def write_tables(run_dir: Path, dead_zones: pd.DataFrame, fits: pd.DataFrame) -> None:
    dead_zones.to_csv(run_dir / "deadzones.csv", index=False, float_format="%.6g")
    with CsvLog(run_dir / "fit.csv", tuple(fits.columns)) as fit_csv:  # as log.csv: fast, %.6g
        fit_csv.append(fits.to_numpy(dtype=float))


def plant_fragment(fit: HysteresisFit) -> dict:
    """The fitted twin as a `plant:` fragment that `run --plant` and `compare --plant` merge over a config."""
    hysteresis = {key: _rounded(value) for key, value in fit.hysteresis.model_dump().items()}
    plant: dict = {"hysteresis": hysteresis, "sensors": {"pressure_offset_kpa": _rounded(fit.pressure_offset_kpa)}}
    if fit.mechanical_lag == "fit":
        plant["mechanics"] = {"natural_frequency_hz": _rounded(fit.natural_frequency_hz)}
    return {"plant": plant}


def write_plant_fit(path: Path, fit: HysteresisFit, source: str, unit: str) -> None:
    held_out = "none held out" if fit.rmse_held_out_deg is None else f"held out {fit.rmse_held_out_deg:.3g} {unit}"
    header = (
        f"# Fitted twin, identified from {source}.\n"
        f"# Play bank and static map fitted by least squares: RMSE fitted {fit.rmse_fitted_deg:.3g} {unit}, "
        f"{held_out}.\n"
        f"# Mechanical lag: {_lag_note(fit)}.\n"
        "# Use it over a config: pneubend compare CONFIG --plant plant_fit.yaml\n"
    )
    path.write_text(header + yaml.safe_dump(plant_fragment(fit), sort_keys=False, default_flow_style=None))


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
