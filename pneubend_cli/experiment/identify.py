"""Identify: probe the actuator's hysteresis with the pressure loop alone, measure its dead zones, fit the models.

On a backend (paper Sec. II.B): the inner pressure loop follows a slow triangle over the
full range (segment 0, the major loop, which is fitted), then first-order reversal curves
at the configured angles, once per rate (segments 1, 2, ..., held out). From a CSV: the
recorded pair, its tail held out if asked. Either way the run directory holds
config.yaml, manifest.json, log.csv (with a `segment` column), deadzones.csv, fit.csv,
fit.json, plant_fit.yaml (only for a pressure in kPa and an angle in deg: otherwise the
manifest says why not) and the figures hysteresis.png (paper Fig. 3), deadzones.png and
fit.png, labelled with a CSV's own names and units.

As in `run`, the manifest is written first ("running") and last, with how it ended
(`endings`); log.csv grows chunk by chunk; a stop signal is taken between chunks of the
loop and between evaluations of the fit, never inside compiled code.
"""

import dataclasses
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from pneubend_cli import plots
from pneubend_cli.backends.base import Backend
from pneubend_cli.config.experiment import ExperimentConfig
from pneubend_cli.config.plant import PlantConfig
from pneubend_cli.control.cascade import ControllerParams, controller_params
from pneubend_cli.core.endings import recorded
from pneubend_cli.core.errors import InputError
from pneubend_cli.core.limits import (
    IDENTIFY_BYTES_PER_SAMPLE,
    MAX_IDENTIFY_CSV_BYTES,
    MAX_IDENTIFY_SAMPLES,
    MIN_IDENTIFY_RAMP_TICKS,
)
from pneubend_cli.core.log_schema import PRESSURE_LOG_COLUMNS
from pneubend_cli.core.logfile import LogWriter
from pneubend_cli.core.progress import LazyProgress
from pneubend_cli.core.rundir import provenance, write_json, write_resolved_config
from pneubend_cli.core.sizes import check_log_fits, check_memory, planned_ticks
from pneubend_cli.core.stop_signals import StopFlag
from pneubend_cli.core.text_files import regular_file_size
from pneubend_cli.evaluation.pressure_loop import run_pressure_loop
from pneubend_cli.identification import outputs
from pneubend_cli.identification.deadzones import MAX_AUTO_SMOOTHING, DeadZone, threshold_from_range
from pneubend_cli.identification.families import FamilyFits, fit_families, table_records
from pneubend_cli.identification.modelfile import MODEL_FILE, name_and_unit
from pneubend_cli.identification.models.twin import HysteresisFit
from pneubend_cli.identification.outputs import BACKEND_COLUMNS, SEGMENT, TableColumns, csv_columns
from pneubend_cli.identification.record import TIME_UNITS_S, IdentificationRecord
from pneubend_cli.identification.waveforms import (
    major_loop,
    ramps_through,
    reversal_curve_turning_points,
    triangle_cycles,
)

IDENTIFY_FIGURES = ("hysteresis", "deadzones", "fit")
# Columns a backend adds to the pressure loop's log, at most (both backends add two).
IDENTIFY_EXTRA_COLUMNS = 2
_PRESSURE_REF, _PRESSURE, _ANGLE = (
    PRESSURE_LOG_COLUMNS.index(c) for c in ("pressure_ref_kpa", "pressure_kpa", "angle_deg")
)


@dataclass(frozen=True)
class CsvSource:
    """Where a CSV record came from, for the manifest and the figures' axis labels."""

    path: Path
    input_column: str
    output_column: str
    time_column: str | None
    held_out_from: float | None
    time_unit: str = "s"

    # The tables' headers: the CSV's own names and units ("voltage [V]"), its time in its unit; two quantities
    # the tables would head alike are refused here, before anything is written.
    columns: TableColumns = dataclasses.field(init=False)

    def __post_init__(self) -> None:
        time_name = name_and_unit(self.time_column)[0] if self.time_column else None
        object.__setattr__(self, "columns", csv_columns(csv_signals(self), time_name, self.time_unit))


@dataclass(frozen=True)
class IdentifyResult:
    run_dir: Path
    record: IdentificationRecord
    dead_zones: list[DeadZone]
    fit: HysteresisFit | None  # the twin family's fit; None when that family was not fitted
    skipped_angles_deg: list[float]  # reversal-curve angles the major loop never reached
    twin: PlantConfig | None  # the sim's true plant, to set the fit beside; None for a rig or a CSV
    wall_time_s: float
    fitting: FamilyFits
    dead_zone_threshold: float  # in output units
    smoothing_samples: int
    fit_wall_time_s: float
    signals: outputs.Signals
    plant_fit_not_written: str | None  # why plant_fit.yaml was not written; None when it was
    columns: TableColumns  # the headers of its tables


def identify_on_backend(
    config: ExperimentConfig, backend: Backend, run_dir: Path, show_progress: bool = True
) -> IdentifyResult:
    """Run the identification waveform on `backend` (the caller opens and closes it) and analyse it."""
    write_resolved_config(run_dir / "config.yaml", config)
    manifest = {
        **provenance(),
        "kind": "identify",
        "source": "backend",
        "status": "running",
        "backend": config.backend,
        "seed": config.seed,
        "sample_rate_hz": config.controller.sample_rate_hz,
        "log_columns_units": "s, kPa (gauge), kPa, deg, V; segment 0 = major loop (fitted), k > 0 = reversal "
        "curves at identify.reversal_curves.rates_kpa_s[k-1] (held out)",
        "table_columns": BACKEND_COLUMNS._asdict(),
    }
    write_json(run_dir / "manifest.json", manifest)
    wall_start = time.perf_counter()
    columns = PRESSURE_LOG_COLUMNS + backend.extra_columns + (SEGMENT,)
    csv_log = LogWriter(run_dir / "log.csv", columns)

    def final() -> dict:
        return {
            "ticks_logged": csv_log.rows_written,
            "wall_time_s": time.perf_counter() - wall_start,
            **backend.run_report(),
        }

    with recorded(manifest, run_dir / "manifest.json", final, prune_unfinished=True):
        with csv_log:
            record, skipped, protocol = _record_on_backend(config, backend, csv_log, show_progress)
        loop_wall_s = time.perf_counter() - wall_start
        simulated_s = csv_log.rows_written * config.controller.dt_s
        manifest.update(
            protocol=protocol,
            reversal_angles_skipped_deg=skipped,
            simulated_time_s=simulated_s,
            loop_wall_time_s=loop_wall_s,
            realtime_factor=simulated_s / loop_wall_s if loop_wall_s > 0 else None,
        )
        twin = config.plant if config.backend == "sim" else None
        source = f"the {config.backend} backend's pressure loop"
        return _analyse(
            config, record, run_dir, manifest, wall_start,
            labels=plots.AxisLabels(), source=source, twin=twin, skipped=skipped, show_progress=show_progress,
        )  # fmt: skip


def identify_from_csv(
    config: ExperimentConfig, record: IdentificationRecord, source: CsvSource, run_dir: Path
) -> IdentifyResult:
    """Analyse a record read from a CSV (already validated) as if the pressure loop had recorded it."""
    write_resolved_config(run_dir / "config.yaml", config)
    columns = source.columns
    time_note = (
        f"{source.time_column!r} in {source.time_unit}" if source.time_column else "the row index (no time column)"
    )
    manifest = {
        **provenance(),
        "kind": "identify",
        "source": "csv",
        "status": "running",
        "csv": str(source.path.resolve()),
        "input_column": source.input_column,
        "output_column": source.output_column,
        "time_column": source.time_column,
        "time_unit": source.time_unit if source.time_column else None,
        "held_out_from": source.held_out_from,
        "log_columns_units": f"{columns.time!r} is {time_note}; {columns.input!r} and {columns.output!r} are the "
        f"CSV's {source.input_column!r} and {source.output_column!r} in their own units; segment 1 is held out",
        "axis_labels": _csv_labels(source)._asdict(),
        "table_columns": columns._asdict(),
    }
    write_json(run_dir / "manifest.json", manifest)
    wall_start = time.perf_counter()

    def final() -> dict:
        return {"wall_time_s": time.perf_counter() - wall_start}

    with recorded(manifest, run_dir / "manifest.json", final, prune_unfinished=True):
        log = columns.to_files(_log_frame(record).assign(segment=record.segment))
        with LogWriter(run_dir / "log.csv", tuple(log.columns)) as csv_log:
            csv_log.append(log.to_numpy(dtype=float))
        return _analyse(
            config, record, run_dir, manifest, wall_start,
            labels=_csv_labels(source), source=source.path.name, twin=None, skipped=[], show_progress=True,
            signals=csv_signals(source), data_file=source.path, columns=columns,
        )  # fmt: skip


def planned_identify_ticks(config: ExperimentConfig) -> int:
    """An upper bound of the ticks the waveform on a backend runs, from the config alone (refused past the limit):
    the major loop, then each reversal-curve rate travelling at most twice the full range per angle."""
    settings, dt_s = config.identify, config.controller.dt_s
    rates = [("rate_kpa_s", settings.rate_kpa_s)]
    rates += [("reversal_curves.rates_kpa_s", rate) for rate in settings.reversal_curves.rates_kpa_s]
    for field, rate in rates:
        ramp_ticks = settings.max_pressure_kpa / rate / dt_s
        if ramp_ticks < MIN_IDENTIFY_RAMP_TICKS:
            raise InputError(
                f"identify.{field}={rate:g} kPa/s ramps to max_pressure_kpa={settings.max_pressure_kpa:g} in "
                f"{ramp_ticks:.3g} ticks; at least {MIN_IDENTIFY_RAMP_TICKS} are needed to fit a loop (a lower rate, "
                "or a higher max_pressure_kpa)"
            )
    span_kpa = 2 * settings.max_pressure_kpa
    ticks = planned_ticks(span_kpa * settings.cycles / settings.rate_kpa_s, dt_s, "identify: the major loop")
    for rate in settings.reversal_curves.rates_kpa_s:
        sweep_s = (2 * len(settings.reversal_curves.angles_deg) + 1) * span_kpa / rate
        ticks += planned_ticks(sweep_s, dt_s, f"identify: reversal curves at {rate:g} kPa/s")
    return planned_ticks((ticks - 1) * dt_s, dt_s, "identify: the whole waveform")


def check_identify_size(config: ExperimentConfig, out_dir: Path) -> None:
    """Refuse, before anything is written, an identification the memory (it keeps its whole record) or the
    disk (its log) cannot hold."""
    ticks = planned_identify_ticks(config)
    check_identify_samples(ticks, f"identify: its waveform of {ticks:,} ticks")
    columns = len(PRESSURE_LOG_COLUMNS) + IDENTIFY_EXTRA_COLUMNS + 1
    check_log_fits(ticks, columns, out_dir, "identify")


def check_identify_csv_file(path: Path) -> None:
    """Refuse, before it is read, an identification CSV larger than any of MAX_IDENTIFY_SAMPLES rows is."""
    size = regular_file_size(path, "identification CSV")
    if size > MAX_IDENTIFY_CSV_BYTES:
        raise InputError(
            f"{path}: {size:,} bytes, more than an identification CSV of at most {MAX_IDENTIFY_SAMPLES:,} rows "
            f"takes (limit {MAX_IDENTIFY_CSV_BYTES:,} bytes)"
        )


def check_identify_samples(samples: int, what: str) -> None:
    """One limit for every identification, of a backend's waveform or of a CSV's rows: at most
    MAX_IDENTIFY_SAMPLES samples, and memory for IDENTIFY_BYTES_PER_SAMPLE each."""
    if samples > MAX_IDENTIFY_SAMPLES:
        raise InputError(
            f"{what}: more than the limit of {MAX_IDENTIFY_SAMPLES:,} samples an identification takes "
            "(fewer cycles or a higher rate; or decimate the CSV)"
        )
    check_memory(samples * IDENTIFY_BYTES_PER_SAMPLE, what)


def _record_on_backend(
    config: ExperimentConfig, backend: Backend, csv_log: LogWriter, show_progress: bool
) -> tuple[IdentificationRecord, list[float], dict]:
    """The major loop, then the reversal curves at the angles it reached; one record of both."""
    settings = config.identify
    params = controller_params(config.controller)
    dt_s = params.dt_s
    major_ref = triangle_cycles(settings.max_pressure_kpa, settings.cycles, settings.rate_kpa_s, dt_s)
    curves = settings.reversal_curves
    # Each reversal curve travels at most twice the full range; the bar's total is raised to the truth later.
    estimate = major_ref.size + sum(
        int((2 * len(curves.angles_deg) + 1) * 2 * settings.max_pressure_kpa / rate / dt_s)
        for rate in curves.rates_kpa_s
    )
    protocol = {
        "major_loop": {"max_pressure_kpa": settings.max_pressure_kpa, "rate_kpa_s": settings.rate_kpa_s,
                       "cycles": settings.cycles, "segment": 0},
        "reversal_curves": [],
    }  # fmt: skip
    with LazyProgress("identify: major loop", estimate, enabled=show_progress) as progress:
        logs = [_run_segment(backend, params, major_ref, np.zeros(major_ref.size), config.seed, 0.0, csv_log, progress)]
        major = logs[0]
        loop = major_loop(major[:, _PRESSURE], major[:, _ANGLE], major[:, _PRESSURE_REF], settings.cycles)
        reached = [a for a in curves.angles_deg if loop.reaches(a)]
        skipped = [a for a in curves.angles_deg if not loop.reaches(a)]
        if reached:
            turning_points = reversal_curve_turning_points(loop, reached, settings.max_pressure_kpa)
            waves = [ramps_through(turning_points, rate, dt_s) for rate in curves.rates_kpa_s]
            segments = np.concatenate([np.full(w.size, k + 1) for k, w in enumerate(waves)])
            progress.total = major_ref.size + segments.size
            progress.advance(0, "identify: reversal curves")
            start_s = major_ref.size * dt_s
            logs.append(
                _run_segment(
                    backend, params, np.concatenate(waves), segments, config.seed + 1, start_s, csv_log, progress
                )
            )
            for k, rate in enumerate(curves.rates_kpa_s):
                protocol["reversal_curves"].append(
                    {"segment": k + 1, "rate_kpa_s": rate, "angles_deg": reached, "turning_points_kpa": turning_points}
                )
    log = np.concatenate(logs)
    record = IdentificationRecord(
        time_s=log[:, 0],
        pressure_kpa=log[:, _PRESSURE],
        angle_deg=log[:, _ANGLE],
        pressure_ref_kpa=log[:, _PRESSURE_REF],
        segment=log[:, -1].astype(int),
        run_starts=np.cumsum([0] + [part.shape[0] for part in logs[:-1]]).astype(np.int64),
    )
    protocol["backend_reset_before_rows"] = record.run_starts.tolist()
    return record, skipped, protocol


def _run_segment(
    backend: Backend,
    params: ControllerParams,
    pressure_ref_kpa: np.ndarray,
    segments: np.ndarray,
    seed: int,
    start_s: float,
    csv_log: LogWriter,
    progress: LazyProgress,
) -> np.ndarray:
    """One pressure-loop run, its time shifted to follow the previous one, a segment column appended."""

    def on_chunk(chunk: np.ndarray, start: int, stop: int) -> None:
        rows = np.column_stack([chunk, segments[start:stop]])
        rows[:, 0] += start_s
        csv_log.append(rows)
        progress.advance(stop - start)

    log = run_pressure_loop(backend, params, pressure_ref_kpa, seed, on_chunk)
    log[:, 0] += start_s
    return np.column_stack([log, segments])


def _analyse(
    config: ExperimentConfig,
    record: IdentificationRecord,
    run_dir: Path,
    manifest: dict,
    wall_start: float,
    *,
    labels: plots.AxisLabels,
    source: str,
    twin: PlantConfig | None,
    skipped: list[float],
    show_progress: bool,
    signals: outputs.Signals = outputs.BACKEND_SIGNALS,
    data_file: Path | None = None,
    columns: TableColumns = BACKEND_COLUMNS,
) -> IdentifyResult:
    """Dead zones, every model family's fit and the choice among them, their files and figures, and what
    the manifest records of them."""
    settings = config.identify
    min_swing = settings.min_reversal_swing_fraction
    smoothing = (
        record.smoothing(min_swing, MAX_AUTO_SMOOTHING)
        if settings.smoothing_samples == "auto"
        else settings.smoothing_samples
    )
    threshold = settings.dead_zone_threshold or threshold_from_range(
        record.angle_deg, settings.dead_zone_threshold_fraction
    )
    zones = record.dead_zones(threshold, min_swing, smoothing)
    fit_start = time.perf_counter()
    with LazyProgress("identify: fitting", None, enabled=show_progress) as progress, StopFlag() as stop_flag:

        def on_evaluation() -> None:
            stop_flag.check()
            progress.advance(1)

        fitting = fit_families(record, settings, config.plant.mechanics, smoothing, signals, on_evaluation)
    fit_wall_s = time.perf_counter() - fit_start
    chosen, fit = fitting.chosen, fitting.twin_fit
    zone_table = outputs.dead_zone_table(zones)
    fits = outputs.fit_table(record, chosen, fitting.results)
    outputs.write_tables(run_dir, zone_table, fits, columns)
    fitting.table.to_csv(run_dir / outputs.FAMILIES_FILE, index=False, float_format="%.6g")
    plant_fit_note = outputs.plant_fit_refusal(signals) or (
        None if fit is not None else "plant_fit.yaml not written: the twin family was not fitted"
    )
    if fit is not None:
        outputs.write_fit_summary(run_dir / "fit.json", fit, twin.hysteresis if twin else None)
        if plant_fit_note is None:
            outputs.write_plant_fit(run_dir / "plant_fit.yaml", fit, f"{source}, run {run_dir.name}", signals)
    data_path = data_file or run_dir / "log.csv"
    outputs.write_hysteresis_model(
        run_dir / MODEL_FILE, chosen, fitting, record, signals, data_path, threshold, smoothing
    )
    trace = plots.Trace("identification", None, _log_frame(record))
    identification = plots.Identification(trace, zone_table, fits, labels)
    plots.write_identify_figures(identification, IDENTIFY_FIGURES, run_dir)
    manifest.update(
        dead_zone_threshold=threshold,
        dead_zone_threshold_rule=(
            "absolute (identify.dead_zone_threshold)"
            if settings.dead_zone_threshold
            else f"{settings.dead_zone_threshold_fraction:g} of the output range"
        ),
        smoothing_samples=smoothing,
        reversals=len(zones),
        model_family=chosen.family,
        model_validation=chosen.validation,
        rmse_fitted=chosen.rmse_fitted,
        rmse_validation=chosen.rmse_validation,
        families=table_records(fitting.table),
        warnings=fitting.warnings,
        rmse_fitted_deg=fit.rmse_fitted_deg if fit else None,
        rmse_held_out_deg=fit.rmse_held_out_deg if fit else None,
        fit_wall_time_s=fit_wall_s,
        fit_evaluations=fit.evaluations if fit else None,
        plant_fit="plant_fit.yaml" if plant_fit_note is None else None,
        plant_fit_not_written=plant_fit_note,
    )
    wall_s = time.perf_counter() - wall_start
    return IdentifyResult(
        run_dir, record, zones, fit, skipped, twin, wall_s, fitting, threshold, smoothing, fit_wall_s, signals,
        plant_fit_note, columns,
    )  # fmt: skip


def _log_frame(record: IdentificationRecord) -> pd.DataFrame:
    frame = {
        "t_s": record.time_s if record.time_s is not None else np.arange(record.pressure_kpa.size, dtype=float),
        "pressure_kpa": record.pressure_kpa,
        "angle_deg": record.angle_deg,
    }
    if record.pressure_ref_kpa is not None:
        frame["pressure_ref_kpa"] = record.pressure_ref_kpa
    return pd.DataFrame(frame)


def time_unit_of(time_column: str, given: str | None) -> str:
    """The time column's unit: `given` (--time-unit), else the one its name carries (`time_ms`, `t [us]`), else s.

    A given unit that contradicts the name's is refused: one of them is wrong.
    """
    named = name_and_unit(time_column)[1]
    named = named if named in TIME_UNITS_S else None
    if given is not None and named is not None and given != named:
        raise InputError(f"--time-unit {given}: the time column {time_column!r} says {named}")
    return given or named or "s"


def csv_signals(source: CsvSource) -> outputs.Signals:
    """Names and units of a CSV's pair, read from its column names."""
    input_name, input_unit = name_and_unit(source.input_column)
    output_name, output_unit = name_and_unit(source.output_column)
    return outputs.Signals(input_name, input_unit, output_name, output_unit)


def _csv_labels(source: CsvSource) -> plots.AxisLabels:
    """The CSV's own names and units ("voltage [V]"), and its time in the unit it was given in."""
    signals = csv_signals(source)
    time_name = name_and_unit(source.time_column)[0] if source.time_column else None
    return plots.AxisLabels(
        pressure=_label(signals.input_name, signals.input_unit),
        angle=_label(signals.output_name, signals.output_unit),
        time=f"{time_name} [{source.time_unit}]" if time_name else "sample",
        input_name=signals.input_name,
        output_name=signals.output_name,
        time_unit=source.time_unit if source.time_column else "s",
    )


def _label(name: str, unit: str | None) -> str:
    return f"{name} [{unit}]" if unit else name
