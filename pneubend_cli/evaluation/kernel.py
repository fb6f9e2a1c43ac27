"""The compiled loop of the evaluation path: one closed loop's metrics' raw material, no log.

A single task runs the twin's one tick (`backends.twin_ticks.twin_tick`), as a logged run
does, fed the same noise, so its measured angles are bit for bit those of `pneubend run`.
Instead of a log, a tick keeps the measured angle, counts the ticks at the pressure clamp
and with the valve saturated, and checks its row (the log row a run on the sim writes,
held in a scratch row) by the loops' one divergence rule. Two tasks of one
control period run best as a pair (`advance_pair`): the same controller step, and the two
plants' sub-steps interleaved (`actuator.advance_pair`, each bit for bit as alone).
"""

from pneubend_cli.backends.sim import SimBackend
from pneubend_cli.backends.twin_ticks import twin_tick
from pneubend_cli.control.cascade import ControllerState, controller_step
from pneubend_cli.core.compiled import njit
from pneubend_cli.core.log_schema import EXTRA_START, LOG_COLUMNS, record_tick
from pneubend_cli.evaluation.divergence import first_bad_value
from pneubend_cli.plant import actuator
from pneubend_cli.plant.sensors import write_valve_v

# A tick's row: the columns of a run's log on the sim, which a diverged task names its first bad value by.
COLUMNS = LOG_COLUMNS + SimBackend.extra_columns
# Layout of a task's counters; DIVERGED_TICK is the row of the first bad value (-1: none), DIVERGED_COLUMN its column.
CLAMP_TICKS, SATURATED_TICKS, DIVERGED_TICK, DIVERGED_COLUMN = range(4)
STATE_FIELDS = len(ControllerState._fields)


# Both kernels run without the GIL, so threads run tasks side by side, and without numba's
# reference counting (_nrt=False): they allocate nothing, and with the controller step and the
# plant inlined, counting the references to the parameters' and the state's arrays was ~10% of a
# tick (atomic updates, several per tick). Anything that allocates an array here fails to compile.


@njit(cache=True, nogil=True, _nrt=False)
def advance_task(lane, start, stop):
    """Advance one task (a `lane`: its parameters, reference, noise and state arrays) from tick `start` to `stop`.

    In place; the lane's `noise` holds its readings' noise for these ticks. A diverged task
    (counters[DIVERGED_TICK] >= 0) stops after the tick it diverged.
    """
    params, plant, reference_deg, noise, plant_state, saved_state, reading, angles, counters, row, bounds = lane
    state = _load_state(saved_state)
    angle, pressure = reading[0], reading[1]
    for k in range(start, stop):
        _keep_truth(plant_state, row)
        angles[k] = angle
        state, out, next_angle, next_pressure = twin_tick(
            params, state, plant, plant_state, reference_deg[k], angle, pressure, noise[k - start, 0],
            noise[k - start, 1],
        )  # fmt: skip
        record_tick(row, k * params.dt_s, reference_deg[k], angle, pressure, out)
        _count(params, out, counters)
        if _diverged(row, bounds, counters, k):
            break
        angle, pressure = next_angle, next_pressure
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
        _keep_truth(plant_state_a, row_a)
        _keep_truth(plant_state_b, row_b)
        state_a, out_a = _control_tick(params_a, state_a, reference_a_deg[k], angle_a, pressure_a, angles_a,
                                       counters_a, row_a, k)  # fmt: skip
        state_b, out_b = _control_tick(params_b, state_b, reference_b_deg[k], angle_b, pressure_b, angles_b,
                                       counters_b, row_b, k)  # fmt: skip
        actuator.advance_pair(
            plant_a, plant_state_a, write_valve_v(plant_a.sensors, out_a.valve_v),
            plant_b, plant_state_b, write_valve_v(plant_b.sensors, out_b.valve_v), params_a.dt_s,
        )  # fmt: skip
        row = k - start
        angle_a, pressure_a = actuator.read_sensors(plant_a, plant_state_a, noise_a[row, 0], noise_a[row, 1])
        angle_b, pressure_b = actuator.read_sensors(plant_b, plant_state_b, noise_b[row, 0], noise_b[row, 1])
        ran = k + 1
        diverged_a = _diverged(row_a, bounds_a, counters_a, k)
        if _diverged(row_b, bounds_b, counters_b, k) or diverged_a:
            break
    _store_state(state_a, saved_state_a)
    _store_state(state_b, saved_state_b)
    reading_a[0], reading_a[1] = angle_a, pressure_a
    reading_b[0], reading_b[1] = angle_b, pressure_b
    return ran


@njit(cache=True, inline="always")
def _control_tick(params, state, ref_deg, angle, pressure, angles, counters, row, k):
    """A pair's tick k of one task: the controller step on the current reading, the angle kept, its row, counted."""
    state, out = controller_step(params, state, ref_deg, angle, pressure)
    angles[k] = angle
    record_tick(row, k * params.dt_s, ref_deg, angle, pressure, out)
    _count(params, out, counters)
    return state, out


@njit(cache=True, inline="always")
def _count(params, out, counters):
    """The tick's pressure reference at its clamp, and its valve command at either end, counted."""
    if out.pressure_ref_kpa >= params.pressure_ref_max_kpa:
        counters[CLAMP_TICKS] += 1
    if out.valve_v <= params.valve_min_v or out.valve_v >= params.valve_max_v:
        counters[SATURATED_TICKS] += 1


@njit(cache=True, inline="always")
def _keep_truth(plant_state, row):
    """The true angle and pressure behind the reading a tick acts on, in its row (as the sim logs them)."""
    row[EXTRA_START] = plant_state[actuator.ANGLE_DEG]
    row[EXTRA_START + 1] = plant_state[actuator.PRESSURE_KPA]


@njit(cache=True, inline="always")
def _diverged(row, bounds, counters, k):
    """Whether tick k's row holds a bad value (the loops' one rule), noted in the counters."""
    bad = first_bad_value(row, bounds)
    if bad < 0:
        return False
    counters[DIVERGED_TICK] = k
    counters[DIVERGED_COLUMN] = bad
    return True


@njit(cache=True)
def _load_state(s):
    return ControllerState(s[0], s[1], s[2], s[3], s[4], s[5], s[6], s[7], s[8], s[9], s[10], s[11])


@njit(cache=True)
def _store_state(state, s):
    for j in range(STATE_FIELDS):
        s[j] = state[j]
