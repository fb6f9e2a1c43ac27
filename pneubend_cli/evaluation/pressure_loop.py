"""The inner pressure loop alone, tracking a pressure reference: how `identify` probes hysteresis.

As the paper does (Sec. II.B), the outer angle loop is off; the inner PID drives the
valve to follow a pressure waveform while pressure and angle are recorded.
"""

from operator import attrgetter

import numpy as np

from pneubend_cli.backends.base import Backend
from pneubend_cli.control.cascade import ControllerParams, pressure_loop_step
from pneubend_cli.core.log_schema import PRESSURE_EXTRA_START, PRESSURE_LOG_COLUMNS
from pneubend_cli.evaluation.closed_loop import CHUNK_TICKS, ChunkCallback, run_on_backend


def run_pressure_loop(
    backend: Backend,
    params: ControllerParams,
    pressure_ref_kpa: np.ndarray,
    seed: int,
    on_chunk: ChunkCallback,
    chunk_ticks: int = CHUNK_TICKS,
) -> np.ndarray:
    """Follow `pressure_ref_kpa` (one value per tick); returns the log (ticks x PRESSURE_LOG_COLUMNS + extras).

    As in the closed loop, a backend other than the sim gets short chunks, and the
    backend is vented however the loop ends.
    """
    return run_on_backend(
        backend, params, pressure_ref_kpa, seed, lambda: (0.0, 0.0), attrgetter("pressure_loop_chunk"), _step_ticks,
        PRESSURE_LOG_COLUMNS, on_chunk, chunk_ticks,
    )  # fmt: skip


def _step_ticks(backend, params, state, reading, pressure_ref_kpa, log, start, stop):
    """Ticks [start, stop) through the backend's `step`; `state` is the inner loop's (integral, error)."""
    integral, error = state
    dt = params.dt_s
    for k in range(start, stop):
        valve_v, integral, error = pressure_loop_step(
            params, integral, error, pressure_ref_kpa[k], reading.pressure_kpa
        )
        row = log[k - start]
        row[:PRESSURE_EXTRA_START] = (k * dt, pressure_ref_kpa[k], reading.pressure_kpa, reading.angle_deg, valve_v)
        reading = backend.step(valve_v)
        row[PRESSURE_EXTRA_START:] = backend.extra_values()
    return (integral, error), reading
