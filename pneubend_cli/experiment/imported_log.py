"""Logs recorded by a loop pneubend did not run (its own `Controller`, ROS 2, LabVIEW), as pneubend runs.

A column mapping names which of the log's columns is which quantity, with its unit:

    t=time[ms],reference=theta_d[deg],angle=theta[rad],pressure=p_kpa,valve=u

A unit is given in brackets after the column's name, or read from the column's own name:
a bracketed unit (`angle [deg]`, `p (kPa)`) or a suffix (`_deg`, `_rad`, `_kpa`, `_pa`,
`_bar`, `_psi`, `_s`, `_ms`, `_us`, `_v`, `_mv`). A column whose unit is neither given nor
found is refused, naming it: a log in radians read as degrees would give plausible nonsense.

The sample rate is inferred from the mean interval of the time column. The rule for
irregular sampling: every interval must lie within 1 % of that mean (a real-time loop's
jitter); a log with a longer or shorter interval (a dropped sample, a pause, a restart) is
refused at the first such row, never resampled silently. Non-finite values are refused at
their row. The metrics are those of every run (analysis/metrics.py): e = reference - angle.
"""

import hashlib
import math
import re
from dataclasses import dataclass
from pathlib import Path
from typing import NamedTuple

import numpy as np
import pandas as pd

from pneubend_cli.analysis.metrics import ABS_AVE_DEFINITION, TrackingMetrics, tracking_metrics
from pneubend_cli.core.errors import InputError
from pneubend_cli.core.logfile import LogWriter
from pneubend_cli.core.rundir import new_run_dir, provenance, timestamp, write_json

ROLES = ("t", "reference", "angle", "pressure", "valve")
REQUIRED = ("t", "reference", "angle", "pressure")
# Role -> (pneubend's log column, {unit: factor to that column's unit}).
TARGETS: dict[str, tuple[str, dict[str, float]]] = {
    "t": ("t_s", {"s": 1.0, "ms": 1e-3, "us": 1e-6}),
    "reference": ("ref_deg", {"deg": 1.0, "rad": 180.0 / math.pi}),
    "angle": ("angle_deg", {"deg": 1.0, "rad": 180.0 / math.pi}),
    "pressure": ("pressure_kpa", {"kpa": 1.0, "pa": 1e-3, "mpa": 1e3, "bar": 100.0, "psi": 6.894757293168361}),
    "valve": ("valve_v", {"v": 1.0, "mv": 1e-3}),
}
# Intervals within this fraction of the mean interval count as regular sampling.
JITTER_FRACTION = 0.01
_GIVEN_UNIT = re.compile(r"(.+?)\[([A-Za-z]+)\]")
_SUFFIX = re.compile(r"_([a-z]+)$")
_BRACKETED = re.compile(r"[\[(]\s*([A-Za-z]+)\s*[\])]\s*$")


class ColumnSpec(NamedTuple):
    role: str
    column: str  # the log's column name
    unit: str  # lower-case, one of the role's units
    unit_source: str  # "given" or "column name"


@dataclass(frozen=True)
class ImportedRun:
    """A log from elsewhere in pneubend's terms: `log` has pneubend's columns (t_s from 0, ref_deg,
    angle_deg, err_deg, pressure_kpa, and valve_v if mapped)."""

    label: str
    log: pd.DataFrame
    metrics: TrackingMetrics
    dt_s: float
    columns: tuple[ColumnSpec, ...]

    @property
    def sample_rate_hz(self) -> float:
        return 1.0 / self.dt_s


def parse_columns(text: str) -> dict[str, str]:
    """`t=time[ms],angle=theta,...` -> {role: "time[ms]", ...}; an InputError naming the part.

    What follows `=` is a column's name, or a name and a unit in brackets: which, is decided
    against the log's columns (`angle [deg]` may be a column of that name)."""
    mapping: dict[str, str] = {}
    for part in (p.strip() for p in text.split(",")):
        role, sep, column = part.partition("=")
        role = role.strip()
        if not sep or not column.strip():
            raise InputError(f"--columns {part!r}: expected ROLE=COLUMN, e.g. angle=theta_deg")
        if role not in ROLES:
            raise InputError(f"--columns {part!r}: unknown role {role!r}; expected one of {', '.join(ROLES)}")
        if role in mapping:
            raise InputError(f"--columns: {role} given twice")
        mapping[role] = column.strip()
    missing = [r for r in REQUIRED if r not in mapping]
    if missing:
        raise InputError(
            f"--columns: {', '.join(missing)} not mapped; give {', '.join(f'{r}=COLUMN' for r in missing)}"
        )
    return mapping


def imported_run(data: pd.DataFrame, columns: dict[str, str], label: str, source: str) -> ImportedRun:
    """Convert a log (one row per sample) to pneubend's columns and units, check its sampling, and score it.

    `source` names the log in errors (a file's path; rows are counted as a CSV file's lines).
    """
    specs = tuple(_spec(role, given, data, source) for role, given in columns.items())
    if len(data) < 2:
        raise InputError(f"{source}: {len(data)} row(s); a log needs two samples at least")
    converted = {}
    for spec in specs:
        values = pd.to_numeric(data[spec.column], errors="coerce").to_numpy(dtype=float)
        bad = np.flatnonzero(~np.isfinite(values))
        if bad.size:
            row = int(bad[0])
            raise InputError(
                f"{source}:{row + 2}: {spec.column}={data[spec.column].iloc[row]!r} is not a finite number"
            )
        converted[TARGETS[spec.role][0]] = values * TARGETS[spec.role][1][spec.unit]
    t = converted["t_s"]
    dt_s = _regular_interval(t, source, next(s.column for s in specs if s.role == "t"))
    log = pd.DataFrame(
        {
            "t_s": t - t[0],
            "ref_deg": converted["ref_deg"],
            "angle_deg": converted["angle_deg"],
            "err_deg": converted["ref_deg"] - converted["angle_deg"],
            "pressure_kpa": converted["pressure_kpa"],
            **({"valve_v": converted["valve_v"]} if "valve_v" in converted else {}),
        }
    )
    metrics = tracking_metrics(log["ref_deg"].to_numpy(), log["angle_deg"].to_numpy())
    return ImportedRun(label, log, metrics, dt_s, specs)


def write_imported(runs: list[ImportedRun], sources: list[Path], out_parent: Path) -> Path:
    """An `imported` directory: one run directory per log (log.csv, metrics.json, manifest.json, figures),
    summary.csv across them, the figures of all overlaid, and a manifest; returns its path."""
    from pneubend_cli import plots  # matplotlib: only once there is something to draw

    directory = new_run_dir(out_parent, f"{timestamp()}_imported")
    rows = []
    for run, source in zip(runs, sources):
        run_dir = directory / run.label
        run_dir.mkdir()
        with LogWriter(run_dir / "log.csv", tuple(run.log.columns)) as log:
            log.append(run.log.to_numpy())
        write_json(run_dir / "metrics.json", {**run.metrics._asdict(), "undefined": run.metrics.undefined(),
                                              "e_definition": "e = theta_d - theta_measured",
                                              "e_abs_ave_definition": ABS_AVE_DEFINITION})  # fmt: skip
        write_json(run_dir / "manifest.json", {**_run_manifest(run, source), "status": "completed"})
        plots.write_trace_figures([plots.Trace(run.label, None, run.log)], ("tracking", "pressure"), run_dir)
        rows.append({"label": run.label, "source": str(source), "sample_rate_hz": run.sample_rate_hz,
                     "rows": len(run.log), **run.metrics._asdict()})  # fmt: skip
    pd.DataFrame(rows).to_csv(directory / "summary.csv", index=False)
    traces = [plots.Trace(run.label, None, run.log) for run in runs]
    plots.write_trace_figures(traces, ("tracking", "error", "pressure"), directory)
    write_json(
        directory / "manifest.json",
        {
            "kind": "imported",
            **provenance(),
            "status": "completed",
            "runs": [run.label for run in runs],
            "sources": [_run_manifest(run, source) for run, source in zip(runs, sources)],
            "e_abs_ave_definition": ABS_AVE_DEFINITION,
        },
    )
    return directory


def file_sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _spec(role: str, given: str, data: pd.DataFrame, source: str) -> ColumnSpec:
    column, unit = given, None
    split = _GIVEN_UNIT.fullmatch(given)
    if given not in data.columns and split:
        column, unit = split.group(1).strip(), split.group(2)
    if column not in data.columns:
        raise InputError(
            f"{source}: --columns {role}={column}: no column {column!r}; it has {', '.join(map(str, data.columns))}"
        )
    units = TARGETS[role][1]
    if unit is not None:
        if unit.lower() not in units:
            raise InputError(f"--columns {role}={column}[{unit}]: unit {unit!r}; expected one of {', '.join(units)}")
        return ColumnSpec(role, column, unit.lower(), "given")
    found = _BRACKETED.search(column) or _SUFFIX.search(column.lower())
    if found and found.group(1).lower() in units:
        return ColumnSpec(role, column, found.group(1).lower(), "column name")
    raise InputError(
        f"--columns {role}={column}: no unit in the column's name; give it, e.g. {role}={column}[{next(iter(units))}] "
        f"(one of {', '.join(units)})"
    )


def _regular_interval(t: np.ndarray, source: str, column: str) -> float:
    intervals = np.diff(t)
    not_after = np.flatnonzero(intervals <= 0)
    if not_after.size:
        row = int(not_after[0]) + 1
        raise InputError(f"{source}:{row + 2}: {column} does not increase (from {t[row - 1]!r} to {t[row]!r})")
    dt_s = float((t[-1] - t[0]) / intervals.size)  # the mean: a clock's rounding averages out
    irregular = np.flatnonzero(np.abs(intervals - dt_s) > JITTER_FRACTION * dt_s)
    if irregular.size:
        row = int(irregular[0]) + 1
        raise InputError(
            f"{source}:{row + 2}: an interval of {intervals[row - 1] * 1e3:.6g} ms where the log samples every "
            f"{dt_s * 1e3:.6g} ms (its mean); irregular sampling is refused (intervals must lie within "
            f"{JITTER_FRACTION:.0%} of the mean): resample the log at a fixed rate first"
        )
    return dt_s


def _run_manifest(run: ImportedRun, source: Path | str) -> dict:
    path = Path(source)
    return {
        "backend": "imported",
        "label": run.label,
        "source": str(source),
        "source_sha256": file_sha256(path) if path.is_file() else None,
        "columns": {s.role: {"column": s.column, "unit": s.unit, "unit_from": s.unit_source} for s in run.columns},
        "sample_rate_hz": run.sample_rate_hz,
        "rows": len(run.log),
        "duration_s": float(run.log["t_s"].iloc[-1]),
    }
