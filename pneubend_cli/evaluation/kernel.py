"""The compiled loop of the evaluation path: one closed loop's metrics' raw material, no log.

Each task's tick is exactly the tick of `closed_loop._simulate_ticks` (the same
controller step, plant step, DAC and sensors, in the same order, fed the same noise),
so a task's measured angles are bit for bit those of `pneubend run`. Instead of a log
row, a tick keeps the measured angle, counts the ticks at the pressure clamp and with
the valve saturated, and checks that nothing diverged.
"""

import math

from pneubend_cli.compiled import njit
from pneubend_cli.control.cascade import ControllerState, controller_step
from pneubend_cli.experiment.limits import DIVERGED_ABS_DEG, DIVERGED_ABS_KPA
from pneubend_cli.plant import actuator
from pneubend_cli.plant.sensors import write_valve_v

# What a diverged task names as the first bad quantity (codes stored by the kernel).
DIVERGED_QUANTITIES = ("angle_deg", "pressure_kpa", "pressure_ref_kpa", "valve_v", "kp_fb", "kff")
# Those of them that are the plant's state (the others are the controller's outputs).
PLANT_QUANTITIES = (0, 1)
# Beyond these magnitudes (the bounds a run's loop checks too) the twin has left physics by
# orders of magnitude: the task is diverged, not just poor.
ABSURD_ANGLE_DEG = DIVERGED_ABS_DEG
ABSURD_PRESSURE_KPA = DIVERGED_ABS_KPA
# Layout of a task's counters.
CLAMP_TICKS, SATURATED_TICKS, DIVERGED_TICK, DIVERGED_QUANTITY = range(4)
STATE_FIELDS = len(ControllerState._fields)


# Without the GIL, so threads run tasks side by side; without numba's reference counting (_nrt=False):
# the loop allocates nothing, and with the controller step and the plant inlined, counting the
# references to the parameters' and the state's arrays was ~10% of a tick (atomic updates, several
# per tick). Anything that allocates an array here fails to compile, loudly.
@njit(cache=True, nogil=True, _nrt=False)
def advance_task(params, plant, reference_deg, noise, plant_state, saved_state, reading, angles, counters, start, stop):
    """Advance one task from tick `start` to `stop`, in place.

    `noise` holds the readings' noise for these ticks; a diverged task
    (counters[DIVERGED_TICK] >= 0) stops at the tick it diverged.
    """
    dt = params.dt_s
    state = _load_state(saved_state)
    angle, pressure = reading[0], reading[1]
    for k in range(start, stop):
        state, out = controller_step(params, state, reference_deg[k], angle, pressure)
        angles[k] = angle
        if out.pressure_ref_kpa >= params.pressure_ref_max_kpa:
            counters[CLAMP_TICKS] += 1
        if out.valve_v <= params.valve_min_v or out.valve_v >= params.valve_max_v:
            counters[SATURATED_TICKS] += 1
        actuator.advance(plant, plant_state, write_valve_v(plant.sensors, out.valve_v), dt)
        angle, pressure = actuator.read_sensors(plant, plant_state, noise[k - start, 0], noise[k - start, 1])
        bad = _first_bad_quantity(plant_state, out)
        if bad >= 0:
            counters[DIVERGED_TICK] = k
            counters[DIVERGED_QUANTITY] = bad
            break
    _store_state(state, saved_state)
    reading[0], reading[1] = angle, pressure


@njit(cache=True)
def _first_bad_quantity(plant_state, out):
    """Index into DIVERGED_QUANTITIES of the first non-finite or absurd quantity of this tick, or -1."""
    angle = plant_state[actuator.ANGLE_DEG]
    if not math.isfinite(angle) or abs(angle) > ABSURD_ANGLE_DEG:
        return 0
    pressure = plant_state[actuator.PRESSURE_KPA]
    line = plant_state[actuator.LINE_PRESSURE_KPA]
    if not (math.isfinite(pressure) and math.isfinite(line)) or max(abs(pressure), abs(line)) > ABSURD_PRESSURE_KPA:
        return 1
    if not math.isfinite(out.pressure_ref_kpa):
        return 2
    if not math.isfinite(out.valve_v):
        return 3
    if not math.isfinite(out.kp_fb):
        return 4
    if not math.isfinite(out.kff):
        return 5
    return -1


@njit(cache=True)
def _load_state(s):
    return ControllerState(s[0], s[1], s[2], s[3], s[4], s[5], s[6], s[7], s[8], s[9], s[10])


@njit(cache=True)
def _store_state(state, s):
    for j in range(STATE_FIELDS):
        s[j] = state[j]
