"""One run: a method tracking a reference on a backend, written to its own run directory.

The directory holds config.yaml (resolved, every default filled), manifest.json,
log.csv, metrics.json and figures (design reference §4). The manifest is written first
with status "running" and rewritten at the end with "completed", "interrupted"
(Ctrl-C), "fault" (the rig's safety logic stopped the run) or "failed" (any other
error), plus what the backend reports (for the rig: timing, the fault, the vent);
log.csv grows chunk by chunk, so whatever ran is kept.
"""

import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from pneubend_cli import plots
from pneubend_cli.analysis.metrics import ABS_AVE_DEFINITION, TrackingMetrics, tracking_metrics
from pneubend_cli.backends.base import Backend
from pneubend_cli.config.controller import Method
from pneubend_cli.config.experiment import ExperimentConfig
from pneubend_cli.config.references import ReferenceConfig
from pneubend_cli.control.cascade import controller_params
from pneubend_cli.errors import RigFault
from pneubend_cli.experiment.closed_loop import prepare_loop, run_closed_loop
from pneubend_cli.experiment.log_schema import LOG_COLUMNS
from pneubend_cli.experiment.logfile import CsvLog
from pneubend_cli.experiment.progress import LazyProgress
from pneubend_cli.experiment.rundir import provenance, write_json, write_resolved_config
from pneubend_cli.references.resolve import Reference

# Figures each run writes; `pneubend plot` draws these and more from the saved log.
RUN_FIGURES = ("tracking", "pressure", "gains")


@dataclass(frozen=True)
class RunResult:
    run_dir: Path
    method: Method
    reference: str
    metrics: TrackingMetrics
    log: pd.DataFrame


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
    run_dir: Path,
    progress: LazyProgress,
    figures: bool = True,
) -> RunResult:
    """Run `config` (already resolved: its method and seed) on `reference`, writing `run_dir`.

    The caller owns the backend (opens it before, closes it after); the loop vents it
    however it ends. KeyboardInterrupt, RigFault and other errors propagate after the
    manifest records them.
    """
    method = config.controller.method
    write_resolved_config(run_dir / "config.yaml", config)
    manifest = {
        **provenance(),
        "status": "running",
        "backend": config.backend,
        "method": method.value,
        "reference": reference.name,
        "reference_source": reference.source,
        "seed": config.seed,
        "sample_rate_hz": config.controller.sample_rate_hz,
        "log_columns_units": "deg, deg/s, deg/s^2, kPa (gauge), V, kp_fb kPa/deg, kff kPa s/deg",
    }
    write_json(run_dir / "manifest.json", manifest)
    wall_start = time.perf_counter()
    params = controller_params(config.controller)
    columns = LOG_COLUMNS + backend.extra_columns
    dt_s = config.controller.dt_s
    loop_time = {"chunk_s": []}
    compile_s = prepare_loop(backend, params)

    with CsvLog(run_dir / "log.csv", columns) as csv_log:
        chunk_clock = [time.perf_counter()]

        def on_chunk(log: np.ndarray, start: int, stop: int) -> None:
            now = time.perf_counter()
            loop_time["chunk_s"].append(now - chunk_clock[0])
            csv_log.append(log[start:stop])
            progress.advance(stop - start, f"{method.label} on {reference.name}")
            chunk_clock[0] = time.perf_counter()

        status, error = "completed", None
        try:
            chunk_clock[0] = time.perf_counter()
            log = run_closed_loop(backend, params, reference.angle_deg, config.seed, on_chunk)
        except KeyboardInterrupt:
            status = "interrupted"
            raise
        except RigFault as exc:
            status, error = "fault", str(exc)
            raise
        except Exception as exc:
            status, error = "failed", f"{type(exc).__name__}: {exc}"
            raise
        finally:
            loop_s = float(sum(loop_time["chunk_s"]))
            simulated_s = csv_log.rows_written * dt_s
            manifest.update(
                status=status,
                error=error,
                ticks_planned=int(reference.angle_deg.size),
                ticks_logged=csv_log.rows_written,
                simulated_time_s=simulated_s,
                wall_time_s=time.perf_counter() - wall_start,
                timing={
                    "compile_or_cache_load_s": compile_s,
                    "loop_wall_time_s": loop_s,
                    "realtime_factor": simulated_s / loop_s if loop_s > 0 else None,
                    "chunk_wall_time_max_s": max(loop_time["chunk_s"], default=None),
                    # Wall time of the loop per tick: compute on the sim; on a paced backend, the period
                    # (its compute time is in the backend's own report, `realtime.compute_us`).
                    "loop_wall_time_per_tick_us": loop_s / csv_log.rows_written * 1e6 if csv_log.rows_written else None,
                },
            )
            manifest["realtime_factor"] = manifest["timing"]["realtime_factor"]
            manifest.update(backend.run_report())
            if status != "completed":
                write_json(run_dir / "manifest.json", manifest)

    frame = pd.DataFrame(log, columns=columns)
    metrics = tracking_metrics(frame["ref_deg"].to_numpy(), frame["angle_deg"].to_numpy())
    write_json(
        run_dir / "metrics.json",
        {
            **metrics._asdict(),
            "e_definition": "e = theta_d - theta_measured",
            "e_abs_ave_definition": ABS_AVE_DEFINITION,
        },
    )
    if figures:
        trace = plots.Trace(method.label, method.label, frame)
        plots.write_trace_figures([trace], RUN_FIGURES, run_dir, title=f"{method.label}, {reference.name}")
    manifest["wall_time_s"] = time.perf_counter() - wall_start
    write_json(run_dir / "manifest.json", manifest)
    return RunResult(run_dir, method, reference.name, metrics, frame)
