"""The evaluation path's compiled tasks: one closed loop's metrics' raw material, no log.

A single task runs the twin's one compiled loop (`backends.twin_ticks.closed_loop_ticks`),
as a logged run does, fed the same noise, so its measured angles are bit for bit those of
`pneubend run`; its log is one scratch row, and the loop's tally keeps the measured angles,
counts the ticks at the pressure clamp and with the valve saturated, and checks each row by
the loops' one divergence rule. Two tasks of one control period run best as a pair
(`advance_pair`): the same controller step and tally, and the two plants' sub-steps
interleaved (`actuator.advance_pair`, each bit for bit as alone).
"""

from pneubend_cli.backends.sim import SimBackend
from pneubend_cli.backends.twin_ticks import DIVERGED_TICK, closed_loop_ticks, count_tick, keep_truth
from pneubend_cli.control.cascade import ControllerState, controller_step
from pneubend_cli.core.compiled import njit
from pneubend_cli.core.log_schema import LOG_COLUMNS, record_tick
from pneubend_cli.plant import actuator
from pneubend_cli.plant.sensors import write_valve_v

# A tick's row: the columns of a run's log on the sim, which a diverged task names its first bad value by.
COLUMNS = LOG_COLUMNS + SimBackend.extra_columns
STATE_FIELDS = len(ControllerState._fields)
__all__ = ["COLUMNS", "DIVERGED_TICK", "advance_pair", "advance_task"]

# Both without the GIL and without reference counts, as `closed_loop_ticks` (see there).


@njit(cache=True, nogil=True, _nrt=False)
def advance_task(lane, start, stop):
    """Advance one task (a `lane`: its parameters, reference, noise and state arrays) from tick `start` to `stop`.

    In place; the lane's `noise` holds its readings' noise for these ticks. A diverged task
    (counters[DIVERGED_TICK] >= 0) stops after the tick it diverged.
    """
    params, plant, reference_deg, noise, plant_state, saved_state, reading, angles, counters, row, bounds = lane
    state, angle, pressure, _ = closed_loop_ticks(
        params, _load_state(saved_state), plant, plant_state, reading[0], reading[1], reference_deg, noise, row,
        start, stop, angles, counters, bounds,
    )  # fmt: skip
    _store_state(state, saved_state)
    reading[0], reading[1] = angle, pressure


@njit(cache=True, nogil=True, _nrt=False)
def advance_pair(lane_a, lane_b, start, stop):
    """`advance_task` of two tasks of one control period at once, their plants sub-step by sub-step
    (`actuator.advance_pair`: ~1.6x the ticks per second); each lane ends bit for bit as alone.

    Both lanes run from `start` until `stop` or the tick either diverged at; returns the
    tick after the last one they ran, from which the other lane goes on alone.
    """
    (params_a, plant_a, reference_a_deg, noise_a, plant_state_a, saved_state_a, reading_a, angles_a, counters_a, row_a,
     bounds_a) = lane_a  # fmt: skip
    (params_b, plant_b, reference_b_deg, noise_b, plant_state_b, saved_state_b, reading_b, angles_b, counters_b, row_b,
     bounds_b) = lane_b  # fmt: skip
    if params_a.dt_s != params_b.dt_s:
        raise ValueError("advance_pair: the two tasks must share a control period")
    state_a, state_b = _load_state(saved_state_a), _load_state(saved_state_b)
    angle_a, pressure_a = reading_a[0], reading_a[1]
    angle_b, pressure_b = reading_b[0], reading_b[1]
    ran = start
    for k in range(start, stop):
        keep_truth(plant_state_a, row_a[0])
        keep_truth(plant_state_b, row_b[0])
        state_a, out_a = controller_step(params_a, state_a, reference_a_deg[k], angle_a, pressure_a)
        state_b, out_b = controller_step(params_b, state_b, reference_b_deg[k], angle_b, pressure_b)
        record_tick(row_a[0], k * params_a.dt_s, reference_a_deg[k], angle_a, pressure_a, out_a)
        record_tick(row_b[0], k * params_b.dt_s, reference_b_deg[k], angle_b, pressure_b, out_b)
        diverged_a = count_tick(params_a, out_a, angle_a, row_a[0], bounds_a, angles_a, counters_a, k)
        diverged_b = count_tick(params_b, out_b, angle_b, row_b[0], bounds_b, angles_b, counters_b, k)
        actuator.advance_pair(
            plant_a, plant_state_a, write_valve_v(plant_a.sensors, out_a.valve_v),
            plant_b, plant_state_b, write_valve_v(plant_b.sensors, out_b.valve_v), params_a.dt_s,
        )  # fmt: skip
        row = k - start
        angle_a, pressure_a = actuator.read_sensors(plant_a, plant_state_a, noise_a[row, 0], noise_a[row, 1])
        angle_b, pressure_b = actuator.read_sensors(plant_b, plant_state_b, noise_b[row, 0], noise_b[row, 1])
        ran = k + 1
        if diverged_a or diverged_b:
            break
    _store_state(state_a, saved_state_a)
    _store_state(state_b, saved_state_b)
    reading_a[0], reading_a[1] = angle_a, pressure_a
    reading_b[0], reading_b[1] = angle_b, pressure_b
    return ran


@njit(cache=True)
def _load_state(s):
    return ControllerState(s[0], s[1], s[2], s[3], s[4], s[5], s[6], s[7], s[8], s[9], s[10], s[11])


@njit(cache=True)
def _store_state(state, s):
    for j in range(STATE_FIELDS):
        s[j] = state[j]
