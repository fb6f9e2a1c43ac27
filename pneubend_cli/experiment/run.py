"""One run: a method tracking a reference on a backend, its log fed to a sink: its own run directory, or memory.

`execute_run` is the one wrapper of the loop, for `pneubend run`, `pneubend compare` and
the API's `simulate` and `compare` alike; only the sink differs. A run directory holds
config.yaml (resolved, every default filled), manifest.json, its log (log.csv, or as the
config's `log` section says: thinned, log.csv.gz or log.parquet; none with --no-log),
metrics.json and figures (design reference §4). The manifest is written first with status "running" and
rewritten at the end with how the run ended (`endings`), plus what the backend reports
(for the rig: timing, the fault, the vent).

In a directory memory stays flat whatever the run's length: the log is streamed chunk by chunk from
the loop's reused buffer (whatever ran is kept), the metrics are accumulated from the
same chunks, every tick whatever the log keeps, and the figures are drawn from the saved
log (its envelope if long). A run that did not complete keeps config.yaml, manifest.json
and its log, never metrics.json or figures (`endings.prune_unfinished_outputs`).
"""

import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from pneubend_cli import plots
from pneubend_cli.analysis.metrics import (
    ABS_AVE_DEFINITION,
    RunningMetrics,
    TrackingMetrics,
    check_skip,
    settling_ticks,
    start_warning,
)
from pneubend_cli.backends.base import Backend
from pneubend_cli.config.controller import Method
from pneubend_cli.config.experiment import ExperimentConfig
from pneubend_cli.control.cascade import ControllerParams, controller_params
from pneubend_cli.core.endings import recorded
from pneubend_cli.core.limits import FIGURE_MAX_POINTS
from pneubend_cli.core.log_formats import LOG_FILES
from pneubend_cli.core.log_schema import LOG_COLUMNS
from pneubend_cli.core.logfile import LogWriter
from pneubend_cli.core.progress import LazyProgress
from pneubend_cli.core.rundir import provenance, write_json, write_resolved_config
from pneubend_cli.core.saved_logs import log_file, read_log
from pneubend_cli.evaluation.closed_loop import prepare_loop, run_closed_loop
from pneubend_cli.identification.inverse import method_feedforward
from pneubend_cli.references.config import ReferenceConfig
from pneubend_cli.references.resolve import Reference

# Figures each run writes; `pneubend plot` draws these and more from the saved log.
RUN_FIGURES = ("tracking", "pressure", "gains")
# The log columns those figures read.
FIGURE_COLUMNS = ("t_s", "ref_deg", "angle_deg", "err_deg", "pressure_kpa", "pressure_ref_kpa", "kp_fb", "kff")


@dataclass(frozen=True)
class RunOutcome:
    """A completed run: its resolved config, metrics and manifest, and its log, kept in memory (`log`, ticks x
    `columns`) or streamed to `run_dir` (read back with `read_log`; `logged` is False for a run kept
    without its log)."""

    config: ExperimentConfig
    metrics: TrackingMetrics
    manifest: dict[str, Any]
    ticks: int
    columns: tuple[str, ...]
    log: np.ndarray | None = None
    run_dir: Path | None = None
    logged: bool = True

    @property
    def method(self) -> Method:
        return self.config.controller.method

    @property
    def reference(self) -> str:
        return self.config.references[0].name

    def read_log(self, columns: tuple[str, ...] = FIGURE_COLUMNS, max_points: int = FIGURE_MAX_POINTS) -> pd.DataFrame:
        """`columns` of the saved log (its envelope if long, see `saved_logs.read_log`)."""
        return read_log(log_file(self.run_dir), columns, max_points)


def resolve_run_config(
    config: ExperimentConfig, reference: ReferenceConfig, method: Method, seed: int
) -> ExperimentConfig:
    """The config of exactly this run: one method, one seed, one reference."""
    controller = config.controller.model_copy(update={"method": method})
    return config.model_copy(update={"controller": controller, "seed": seed, "references": [reference]})


def execute_run(
    config: ExperimentConfig,
    backend: Backend,
    reference: Reference,
    sink: "RunSink",
    progress: LazyProgress | None = None,
) -> RunOutcome:
    """Run `config` (already resolved: its method and seed) on `reference`, its log fed chunk by chunk to `sink`.

    The caller owns the backend (opens it before, closes it after); the loop vents it
    however it ends. The manifest records the ending (in the sink's directory, if it has
    one); any exception propagates after that.
    """
    method = config.controller.method
    skip_s = config.metrics.skip_s
    skip = settling_ticks(config)
    check_skip(skip, reference.angle_deg.size, reference.name, skip_s)
    manifest = run_manifest(config, reference)
    warning = start_warning(reference.name, reference.angle_deg, skip_s)
    if warning:
        manifest["warnings"] = [warning]
    host_check = getattr(backend, "host_check", None)  # a capability of backends paced in real time
    if host_check is not None:
        manifest["host_check"] = host_check(int(reference.angle_deg.size))
    columns = LOG_COLUMNS + backend.extra_columns
    sink.start(config, manifest)
    wall_start = time.perf_counter()
    loop_time = LoopTime()

    def final() -> dict:
        return {
            **run_final(loop_time, sink.rows, config.controller.dt_s, reference, wall_start, backend),
            **sink.log_record(),
        }

    with recorded(manifest, sink.manifest_path, final, prune_unfinished=True):
        with sink.log(columns):  # opened first: a log file even if the run is stopped now
            params = run_params(config, reference)
            loop_time.compile_s = prepare_loop(backend, params)
            running = RunningMetrics(skip)
            ref_col, angle_col = LOG_COLUMNS.index("ref_deg"), LOG_COLUMNS.index("angle_deg")
            chunk_clock = [time.perf_counter()]

            def on_chunk(rows: np.ndarray, start: int, stop: int) -> None:
                loop_time.chunk_s.append(time.perf_counter() - chunk_clock[0])
                sink.append(rows)
                running.add(rows[:, ref_col], rows[:, angle_col])
                if progress is not None:
                    progress.advance(stop - start, f"{method.label} on {reference.name}")
                chunk_clock[0] = time.perf_counter()

            chunk_clock[0] = time.perf_counter()
            run_closed_loop(backend, params, reference.angle_deg, config.seed, on_chunk, keep_log=False)
        outcome = RunOutcome(
            config, running.result(), manifest, sink.rows, columns, sink.kept(), sink.run_dir, sink.keeps_log
        )
        sink.complete(outcome)
    return outcome


class RunSink:
    """Where a run's chunks go (`MemorySink`, `DirectorySink`); this base keeps nothing."""

    run_dir: Path | None = None
    manifest_path: Path | None = None  # where the manifest records the ending (None: in memory only)
    rows = 0  # ticks handed on (for a log file: those written)
    keeps_log = True

    def start(self, config: ExperimentConfig, manifest: dict[str, Any]) -> None:
        """The run starts: its resolved config and its manifest (status "running")."""

    @contextmanager
    def log(self, columns: tuple[str, ...]) -> Iterator[None]:
        """Open for the loop's chunks of `columns`, closed however the loop ends."""
        yield

    def append(self, rows: np.ndarray) -> None:
        """One chunk (a view on the loop's reused buffer: copy what is kept)."""
        self.rows += len(rows)

    def kept(self) -> np.ndarray | None:
        """The whole log, if this sink keeps it."""
        return None

    def log_record(self) -> dict:
        """What the manifest records of the log kept (none for memory)."""
        return {}

    def complete(self, outcome: RunOutcome) -> None:
        """The run completed: write what follows from it."""


class MemorySink(RunSink):
    """The log kept in memory (ticks x columns); nothing written."""

    def __init__(self) -> None:
        self._chunks: list[np.ndarray] = []
        self._width = 0

    @contextmanager
    def log(self, columns: tuple[str, ...]) -> Iterator[None]:
        self._width = len(columns)
        yield

    def append(self, rows: np.ndarray) -> None:
        self._chunks.append(rows.copy())
        self.rows += len(rows)

    def kept(self) -> np.ndarray:
        return np.concatenate(self._chunks) if self._chunks else np.empty((0, self._width))


class DirectorySink(RunSink):
    """A run directory (design reference §4): config.yaml and manifest.json as the run starts, the log
    streamed chunk by chunk (memory stays flat) in the config's `log` format and thinning, unless `keep_log`
    is False (a run kept for its metrics alone: no log, no figures), metrics.json and figures once it completes.
    """

    def __init__(self, run_dir: Path, figures: bool = True, keep_log: bool = True) -> None:
        self.run_dir, self.manifest_path = run_dir, run_dir / "manifest.json"
        self.figures = figures and keep_log
        self.keeps_log = keep_log
        self._writer: LogWriter | None = None
        self._format, self._every = "csv", 1
        self._ticks = 0

    def start(self, config: ExperimentConfig, manifest: dict[str, Any]) -> None:
        write_resolved_config(self.run_dir / "config.yaml", config)
        write_json(self.manifest_path, manifest)
        self._format, self._every = config.log.format, config.log.every

    @contextmanager
    def log(self, columns: tuple[str, ...]) -> Iterator[None]:
        if not self.keeps_log:
            yield
            return
        path = self.run_dir / LOG_FILES[self._format]
        with LogWriter(path, columns, self._format, self._every) as self._writer:
            yield

    def append(self, rows: np.ndarray) -> None:
        if self._writer is None:
            self._ticks += len(rows)
        else:
            self._writer.append(rows)

    @property
    def rows(self) -> int:
        return self._ticks if self._writer is None else self._writer.ticks_written

    def log_record(self) -> dict:
        if self._writer is None:
            return {"log": None}
        kept = {"file": self._writer.path.name, "format": self._format, "every": self._every}
        return {"log": {**kept, "rows": self._writer.rows_written}}

    def complete(self, outcome: RunOutcome) -> None:
        write_json(self.run_dir / "metrics.json", metrics_document(outcome.metrics, outcome.config.metrics.skip_s))
        if self.figures:
            write_run_figures(outcome)


def run_params(config: ExperimentConfig, reference: Reference) -> ControllerParams:
    """The compiled step's parameters for this run: its method, and the inverse-model feedforward of its
    reference when the method has one (computed here, before the loop, from the whole reference)."""
    method = config.controller.method
    return controller_params(config.controller, method, method_feedforward(config, method, reference.angle_deg))


@dataclass
class LoopTime:
    """What a run's manifest reports of its loop's timing, gathered as it runs."""

    chunk_s: list[float] = field(default_factory=list)  # wall time of each chunk
    compile_s: float | None = None


def run_manifest(config: ExperimentConfig, reference: Reference) -> dict:
    """A run's manifest as it starts (status "running"); `run_final` adds how it went."""
    return {
        **provenance(),
        "status": "running",
        "backend": config.backend,
        "method": config.controller.method.value,
        "reference": reference.name,
        "reference_source": reference.source,
        "seed": config.seed,
        "sample_rate_hz": config.controller.sample_rate_hz,
        "log_columns_units": "deg, deg/s, deg/s^2, kPa (gauge), V, kp_fb kPa/deg, kff kPa s/deg",
    }


def run_final(
    loop_time: LoopTime, rows: int, dt_s: float, reference: Reference, wall_start: float, backend: Backend
) -> dict:
    """The manifest's fields known once a run ends: what ran, how long it took, the backend's report."""
    loop_s = float(sum(loop_time.chunk_s))
    simulated_s = rows * dt_s
    timing = {
        "compile_or_cache_load_s": loop_time.compile_s,
        "loop_wall_time_s": loop_s,
        "realtime_factor": simulated_s / loop_s if loop_s > 0 else None,
        "chunk_wall_time_max_s": max(loop_time.chunk_s, default=None),
        # Wall time of the loop per tick: compute on the sim; on a paced backend, the period
        # (its compute time is in the backend's own report, `realtime.compute_us`).
        "loop_wall_time_per_tick_us": loop_s / rows * 1e6 if rows else None,
    }
    return {
        "ticks_planned": int(reference.angle_deg.size),
        "ticks_logged": rows,
        "simulated_time_s": simulated_s,
        "wall_time_s": time.perf_counter() - wall_start,
        "timing": timing,
        "realtime_factor": timing["realtime_factor"],
        **backend.run_report(),
    }


def metrics_document(metrics: TrackingMetrics, skip_s: float = 0.0) -> dict:
    """metrics.json: the figures, why any is undefined, the settling window left out, and the definitions."""
    return {
        **metrics._asdict(),
        "undefined": metrics.undefined(),
        "skip_s": skip_s,
        "e_definition": "e = theta_d - theta_measured",
        "e_abs_ave_definition": ABS_AVE_DEFINITION,
    }


def write_run_figures(result: RunOutcome) -> None:
    """A run's figures (RUN_FIGURES), drawn from its saved log."""
    trace = plots.Trace(result.method.label, result.method.label, result.read_log())
    title = plots.figure_title(result.reference, [trace])
    plots.write_trace_figures([trace], RUN_FIGURES, result.run_dir, title=title)
