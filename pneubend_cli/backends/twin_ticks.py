"""The one tick of a loop on the twin, compiled, and the logged chunks of ticks built around it.

A tick: the controller acts on the current reading, the output board writes the valve
command, the plant advances one control period, the sensors read. `twin_tick` is that
tick for the closed loop, and `closed_loop_ticks` the one compiled loop of them: it
serves the logged run's chunks (`closed_loop_chunk`, the sim backend's fast path: a row
per tick) and the evaluation path's single tasks (one scratch row, and a tally of the
measured angles, clamp and saturation counts and the divergence rule). The evaluation
path's pairs run the same controller step and tally, the plant sub-steps interleaved for
two plants (`actuator.advance_pair`, bit for bit as alone).
`plant_tick` is the plant's half, which the pressure loop and the stepped backend share.
A log is a recorder around the tick: it writes a row from the tick's inputs and outputs.
"""

import math

import numpy as np

from pneubend_cli.control.cascade import controller_step, pressure_loop_step
from pneubend_cli.core.compiled import njit
from pneubend_cli.core.log_schema import EXTRA_START, PRESSURE_EXTRA_START, record_tick
from pneubend_cli.plant import actuator
from pneubend_cli.plant.sensors import write_valve_v


# Inlined into every loop that calls them (numba IR), as the controller step and the plant are.
@njit(cache=True, inline="always")
def plant_tick(plant, plant_state, valve_v, dt_s, angle_noise_deg, pressure_noise_kpa):
    """Hold `valve_v` (through the output board) for one control period; the sensors' next (angle, pressure)."""
    actuator.advance(plant, plant_state, write_valve_v(plant.sensors, valve_v), dt_s)
    return actuator.read_sensors(plant, plant_state, angle_noise_deg, pressure_noise_kpa)


@njit(cache=True, inline="always")
def twin_tick(params, state, plant, plant_state, ref_deg, angle, pressure, angle_noise_deg, pressure_noise_kpa):
    """One closed-loop tick on the reading (angle, pressure). Returns (state, output, angle, pressure) after it."""
    state, out = controller_step(params, state, ref_deg, angle, pressure)
    angle, pressure = plant_tick(plant, plant_state, out.valve_v, params.dt_s, angle_noise_deg, pressure_noise_kpa)
    return state, out, angle, pressure


# Layout of a tally's counters; DIVERGED_TICK is the tick of the first bad value (-1: none), DIVERGED_COLUMN its column.
CLAMP_TICKS, SATURATED_TICKS, DIVERGED_TICK, DIVERGED_COLUMN = range(4)
# What a logged chunk passes for the tally it does not keep (its log is checked for divergence chunk by chunk).
_NO_ANGLES, _NO_COUNTERS = np.zeros(0), np.zeros(0, dtype=np.int64)


def closed_loop_chunk(params, state, plant, plant_state, angle, pressure, reference_deg, noise, log, start, stop):
    """Ticks [start, stop) of the closed loop, tick k logged in `log[k - start]` (the standard columns, then the
    true angle and pressure behind the reading it acted on). Returns (state, angle, pressure) after them."""
    state, angle, pressure, _ = closed_loop_ticks(
        params, state, plant, plant_state, angle, pressure, reference_deg, noise, log, start, stop, _NO_ANGLES,
        _NO_COUNTERS, _NO_ANGLES,
    )  # fmt: skip
    return state, angle, pressure


# Without the interpreter lock (threads run loops side by side; a log's writer thread works beside one) and
# without reference counts (it allocates nothing; with the step and the plant inlined, counting the references
# to the parameters' and the state's arrays was ~10% of a tick). Anything that allocates here fails to compile.
@njit(cache=True, nogil=True, _nrt=False)
def closed_loop_ticks(params, state, plant, plant_state, angle, pressure, reference_deg, noise, log, start, stop,
                      angles, counters, bounds):  # fmt: skip
    """Ticks [start, stop) of the closed loop, tick k's row (the standard log columns, then the true angle and
    pressure behind the reading it acted on) in `log[k - start]`, or in `log[0]` if `log` is one scratch row.

    With `counters` (empty: none), a tally: each tick's measured angle in `angles[k]`, the ticks at the pressure
    clamp and with the valve saturated counted, and a row holding a bad value by `bounds` (`first_bad_value`)
    ends the loop after its tick, noted in the counters. Returns (state, angle, pressure, ticks run).
    """
    last = log.shape[0] - 1
    tally = counters.size > 0
    for k in range(start, stop):
        row = log[min(k - start, last)]
        keep_truth(plant_state, row)
        state, out, next_angle, next_pressure = twin_tick(
            params, state, plant, plant_state, reference_deg[k], angle, pressure, noise[k - start, 0],
            noise[k - start, 1],
        )  # fmt: skip
        record_tick(row, k * params.dt_s, reference_deg[k], angle, pressure, out)
        if tally and count_tick(params, out, angle, row, bounds, angles, counters, k):
            return state, angle, pressure, k + 1
        angle, pressure = next_angle, next_pressure
    return state, angle, pressure, stop


@njit(cache=True, inline="always")
def keep_truth(plant_state, row):
    """The true angle and pressure behind the reading a tick acts on, in its row (as the sim logs them)."""
    row[EXTRA_START] = plant_state[actuator.ANGLE_DEG]
    row[EXTRA_START + 1] = plant_state[actuator.PRESSURE_KPA]


@njit(cache=True, inline="always")
def count_tick(params, out, angle, row, bounds, angles, counters, k):
    """Tick k in a tally: the measured `angle` it acted on kept, its clamp and saturation counted, and whether its row
    holds a bad value (noted in the counters)."""
    angles[k] = angle
    if out.pressure_ref_kpa >= params.pressure_ref_max_kpa:
        counters[CLAMP_TICKS] += 1
    if out.valve_v <= params.valve_min_v or out.valve_v >= params.valve_max_v:
        counters[SATURATED_TICKS] += 1
    bad = first_bad_value(row, bounds)
    if bad < 0:
        return False
    counters[DIVERGED_TICK] = k
    counters[DIVERGED_COLUMN] = bad
    return True


@njit(cache=True, inline="always")
def first_bad_value(row, bounds):
    """Index of the first value of `row` that is not finite or exceeds its bound in `bounds`, or -1: the loops'
    one divergence rule (`evaluation.divergence`)."""
    for j in range(row.size):
        if not math.isfinite(row[j]) or abs(row[j]) > bounds[j]:
            return j
    return -1


@njit(cache=True)
def pressure_loop_chunk(params, integral, error, plant, plant_state, angle, pressure, pressure_ref, noise, log, start,
                        stop):  # fmt: skip
    """Ticks [start, stop) of the inner pressure loop alone, logged as `PRESSURE_LOG_COLUMNS` then the truth.
    Returns (integral, error, angle, pressure) after them."""
    dt = params.dt_s
    extra = PRESSURE_EXTRA_START
    for k in range(start, stop):
        valve_v, integral, error = pressure_loop_step(params, integral, error, pressure_ref[k], pressure)
        row = log[k - start]
        row[0] = k * dt
        row[1] = pressure_ref[k]
        row[2] = pressure
        row[3] = angle
        row[4] = valve_v
        row[extra] = plant_state[actuator.ANGLE_DEG]
        row[extra + 1] = plant_state[actuator.PRESSURE_KPA]
        angle, pressure = plant_tick(plant, plant_state, valve_v, dt, noise[k - start, 0], noise[k - start, 1])
    return integral, error, angle, pressure
