"""The inner pressure loop alone, tracking a pressure reference: how `identify` probes hysteresis.

As the paper does (Sec. II.B), the outer angle loop is off; the inner PID drives the
valve to follow a pressure waveform while pressure and angle are recorded.
"""

import numpy as np

from pneubend_cli.backends.base import Backend, SensorReading
from pneubend_cli.backends.sim import SimBackend
from pneubend_cli.control.cascade import ControllerParams, pressure_loop_step
from pneubend_cli.core.compiled import njit
from pneubend_cli.evaluation.closed_loop import (
    CHUNK_TICKS,
    ChunkCallback,
    realtime_chunk_ticks,
    run_in_chunks,
    warm_up_tick_path,
)
from pneubend_cli.plant import actuator
from pneubend_cli.plant.sensors import write_valve_v

PRESSURE_LOG_COLUMNS = ("t_s", "pressure_ref_kpa", "pressure_kpa", "angle_deg", "valve_v")
_EXTRA_START = len(PRESSURE_LOG_COLUMNS)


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
    if not isinstance(backend, SimBackend):
        warm_up_tick_path(params)
        chunk_ticks = min(chunk_ticks, realtime_chunk_ticks(backend.dt_s))
    loop: dict = {}

    def run_chunk(log: np.ndarray, start: int, stop: int) -> None:
        if not loop:  # first chunk: inside the loop's signal guard, since resetting may vent and wait
            loop.update(reading=backend.reset(seed), integral=0.0, error=0.0)
        if isinstance(backend, SimBackend):
            noise = backend.draw_noise(stop - start)
            integral, error, angle, pressure = _simulate_ticks(
                params,
                loop["integral"],
                loop["error"],
                backend.params,
                backend.state,
                *loop["reading"],
                pressure_ref_kpa,
                noise,
                log,
                start,
                stop,
            )
            loop.update(integral=integral, error=error, reading=SensorReading(angle, pressure))
            return
        dt = params.dt_s
        for k in range(start, stop):
            reading = loop["reading"]
            valve_v, loop["integral"], loop["error"] = pressure_loop_step(
                params, loop["integral"], loop["error"], pressure_ref_kpa[k], reading.pressure_kpa
            )
            row = log[k - start]
            row[:_EXTRA_START] = (k * dt, pressure_ref_kpa[k], reading.pressure_kpa, reading.angle_deg, valve_v)
            loop["reading"] = backend.step(valve_v)
            row[_EXTRA_START:] = backend.extra_values()

    columns = PRESSURE_LOG_COLUMNS + backend.extra_columns
    return run_in_chunks(pressure_ref_kpa.size, columns, run_chunk, on_chunk, chunk_ticks, backend.vent)


@njit(cache=True)
def _simulate_ticks(
    params, integral, error, plant, plant_state, angle, pressure, pressure_ref, noise, log, start, stop
):
    dt = params.dt_s
    for k in range(start, stop):
        valve_v, integral, error = pressure_loop_step(params, integral, error, pressure_ref[k], pressure)
        row = log[k - start]
        row[0] = k * dt
        row[1] = pressure_ref[k]
        row[2] = pressure
        row[3] = angle
        row[4] = valve_v
        row[_EXTRA_START] = plant_state[actuator.ANGLE_DEG]
        row[_EXTRA_START + 1] = plant_state[actuator.PRESSURE_KPA]
        actuator.advance(plant, plant_state, write_valve_v(plant.sensors, valve_v), dt)
        angle, pressure = actuator.read_sensors(plant, plant_state, noise[k - start, 0], noise[k - start, 1])
    return integral, error, angle, pressure
