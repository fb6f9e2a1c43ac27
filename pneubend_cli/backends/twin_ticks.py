"""The one tick of a loop on the twin, compiled, and the logged chunks of ticks built around it.

A tick: the controller acts on the current reading, the output board writes the valve
command, the plant advances one control period, the sensors read. `twin_tick` is that
tick for the closed loop; every compiled loop on the twin calls it: the logged run's
chunks (`closed_loop_chunk`, the sim backend's fast path) and the evaluation kernel's
single tasks. The kernel's pairs run the same controller step and the same plant
sub-steps interleaved for two plants (`actuator.advance_pair`, bit for bit as alone).
`plant_tick` is the plant's half, which the pressure loop and the stepped backend share.
A log is a recorder around the tick: it writes a row from the tick's inputs and outputs.
"""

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


# Without the interpreter lock (the log's writer thread works beside it) and without reference counts
# (it allocates nothing; with the step and the plant inlined, counting slowed every tick).
@njit(cache=True, nogil=True, _nrt=False)
def closed_loop_chunk(params, state, plant, plant_state, angle, pressure, reference_deg, noise, log, start, stop):
    """Ticks [start, stop) of the closed loop, tick k logged in `log[k - start]` (the standard columns, then the
    true angle and pressure behind the reading it acted on). Returns (state, angle, pressure) after them."""
    dt = params.dt_s
    for k in range(start, stop):
        row = log[k - start]
        row[EXTRA_START] = plant_state[actuator.ANGLE_DEG]
        row[EXTRA_START + 1] = plant_state[actuator.PRESSURE_KPA]
        state, out, next_angle, next_pressure = twin_tick(
            params, state, plant, plant_state, reference_deg[k], angle, pressure, noise[k - start, 0],
            noise[k - start, 1],
        )  # fmt: skip
        record_tick(row, k * dt, reference_deg[k], angle, pressure, out)
        angle, pressure = next_angle, next_pressure
    return state, angle, pressure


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
