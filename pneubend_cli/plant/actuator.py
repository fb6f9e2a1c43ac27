"""The whole simulated actuator: valve -> chamber air -> hysteresis -> mechanics -> sensors.

The plant is an update function of (params, state, input), python-control style. The
state is a flat float64 array laid out by the index constants below; the parameters
are an immutable tuple built once from the validated config.
"""

import math
from typing import NamedTuple

import numpy as np

from pneubend_cli.config.plant import PlantConfig
from pneubend_cli.core.compiled import njit
from pneubend_cli.plant.chamber import (
    ChamberParams,
    chamber_params,
    line_pressure_rate_pa_s,
    pressure_rate_pa_s,
)
from pneubend_cli.plant.hysteresis import (
    HysteresisParams,
    creep_step,
    hysteresis_params,
    output_map_deg,
    update_play_bank,
)
from pneubend_cli.plant.mechanics import MechanicsParams, advance_mechanics, mechanics_params
from pneubend_cli.plant.sensors import (
    SensorParams,
    bend_sensor_step,
    read_angle_deg,
    read_pressure_kpa,
    sensor_params,
)
from pneubend_cli.plant.valve import (
    ValveParams,
    iso6358_mass_flow_kg_s,
    net_mass_flow_kg_s,
    spool_command,
    valve_params,
)

# Layout of the plant state vector.
SPOOL = 0  # spool position, -1 (exhaust) .. +1 (fill)
PRESSURE_KPA = 1  # bladder pressure, gauge
ANGLE_DEG = 2  # bending angle
RATE_DEG_S = 3  # bending rate
LINE_PRESSURE_KPA = 4  # pressure at the valve end of the line, gauge (the bladder's if there is no line)
CREEP_KPA = 5  # the bladder's creep state
SENSOR_LAG_DEG = 6  # the bend sensor's lagged angle
SENSOR_DEG = 7  # the bend sensor's angle after its backlash
PLAY_STATES = 8  # first of the play operators' states, kPa


class PlantParams(NamedTuple):
    valve: ValveParams
    chamber: ChamberParams
    hysteresis: HysteresisParams
    mechanics: MechanicsParams
    sensors: SensorParams
    max_substep_s: float


def plant_params(config: PlantConfig) -> PlantParams:
    return PlantParams(
        valve=valve_params(config.valve, config.chamber.atmospheric_pressure_kpa),
        chamber=chamber_params(config.chamber),
        hysteresis=hysteresis_params(config.hysteresis),
        mechanics=mechanics_params(config.mechanics),
        sensors=sensor_params(config.sensors),
        max_substep_s=config.max_substep_s,
    )


def initial_state(params: PlantParams) -> np.ndarray:
    """At rest: spool centred, chamber at atmosphere, actuator straight."""
    return np.zeros(PLAY_STATES + params.hysteresis.band_fractions.size)


# Inlined into the compiled loops that call it every tick (numba IR), so a tick makes no call
# and, in the evaluation kernel, no reference-count updates (see evaluation.kernel).
@njit(cache=True, inline="always")
def advance(params, state, valve_v, dt_s):
    """Advance the plant in place by one control tick with the valve held at `valve_v`.

    The tick is split into equal semi-implicit Euler steps no longer than `max_substep_s`,
    so the integration is as fine at any control rate; the spool lag, the creep and the
    bend sensor's lag are integrated exactly over each.
    """
    substeps, h, spool_target, spool_decay = _tick_constants(params, valve_v, dt_s)
    plays = state[PLAY_STATES:]
    for _ in range(substeps):
        _substep(params, state, plays, h, spool_target, spool_decay)


@njit(cache=True, inline="always")
def advance_pair(params_a, state_a, valve_a_v, params_b, state_b, valve_b_v, dt_s):
    """`advance` of two plants at once, sub-step by sub-step; each state ends bit for bit as `advance` leaves it.

    A sub-step is one long chain of dependent operations (divisions, square roots, an
    exp), so one plant alone leaves most of the processor idle; two independent chains
    side by side in one loop are overlapped by it, for ~1.6x the sub-steps per second.
    """
    substeps_a, h_a, spool_target_a, spool_decay_a = _tick_constants(params_a, valve_a_v, dt_s)
    substeps_b, h_b, spool_target_b, spool_decay_b = _tick_constants(params_b, valve_b_v, dt_s)
    plays_a, plays_b = state_a[PLAY_STATES:], state_b[PLAY_STATES:]
    for i in range(max(substeps_a, substeps_b)):
        if i < substeps_a:
            _substep(params_a, state_a, plays_a, h_a, spool_target_a, spool_decay_a)
        if i < substeps_b:
            _substep(params_b, state_b, plays_b, h_b, spool_target_b, spool_decay_b)


@njit(cache=True, inline="always")
def _tick_constants(params, valve_v, dt_s):
    """What every sub-step of a tick shares: (sub-steps, their length, the spool's target and its decay over one)."""
    substeps = substep_count(dt_s, params.max_substep_s)
    h = dt_s / substeps
    spool_target = spool_command(params.valve, valve_v)
    spool_decay = math.exp(-h / params.valve.spool_time_constant_s)
    return substeps, h, spool_target, spool_decay


@njit(cache=True, inline="always")
def _substep(params, state, plays, h, spool_target, spool_decay):
    """One semi-implicit Euler step of length `h`, in place (`plays` is the play operators' part of `state`)."""
    chamber = params.chamber
    atmosphere_pa = chamber.atmospheric_pressure_pa
    temperature_k = chamber.air_temperature_k
    has_line = chamber.line_volume_m3 > 0.0
    state[SPOOL] = spool_target + (state[SPOOL] - spool_target) * spool_decay
    bladder_pa = atmosphere_pa + 1e3 * state[PRESSURE_KPA]
    line_pa = atmosphere_pa + 1e3 * state[LINE_PRESSURE_KPA] if has_line else bladder_pa
    valve_flow = net_mass_flow_kg_s(params.valve, state[SPOOL], line_pa, atmosphere_pa, temperature_k)
    bladder_flow = valve_flow
    if has_line:
        bladder_flow = iso6358_mass_flow_kg_s(
            chamber.line_conductance_m3_s_pa,
            params.valve.critical_pressure_ratio,
            params.valve.laminar_pressure_ratio,
            line_pa,
            bladder_pa,
            temperature_k,
        )

    bank = update_play_bank(params.hysteresis, plays, state[PRESSURE_KPA])
    state[CREEP_KPA], effective = creep_step(params.hysteresis, state[CREEP_KPA], bank, h)
    state[ANGLE_DEG], state[RATE_DEG_S] = advance_mechanics(
        params.mechanics, state[ANGLE_DEG], state[RATE_DEG_S], output_map_deg(params.hysteresis, effective),
        state[PRESSURE_KPA], h,
    )  # fmt: skip
    state[SENSOR_LAG_DEG], state[SENSOR_DEG] = bend_sensor_step(
        params.sensors, state[SENSOR_LAG_DEG], state[SENSOR_DEG], state[ANGLE_DEG], h
    )

    rate_pa_s = pressure_rate_pa_s(chamber, bladder_pa, bladder_flow, state[ANGLE_DEG], state[RATE_DEG_S])
    state[PRESSURE_KPA] += 1e-3 * h * rate_pa_s
    if has_line:
        state[LINE_PRESSURE_KPA] += 1e-3 * h * line_pressure_rate_pa_s(chamber, valve_flow - bladder_flow)
    else:
        state[LINE_PRESSURE_KPA] = state[PRESSURE_KPA]


@njit(cache=True)
def substep_count(dt_s, max_substep_s):
    """The fewest equal sub-steps of a tick no longer than `max_substep_s`.

    A relative 1e-9 absorbs rounding, so that 2 ms in sub-steps of at most 0.2 ms is 10, not 11.
    """
    return max(1, int(math.ceil(dt_s / max_substep_s * (1.0 - 1e-9))))


@njit(cache=True)
def read_sensors(params, state, angle_noise_deg, pressure_noise_kpa):
    """What the bend and pressure sensors report through the boards: (angle_deg, pressure_kpa)."""
    tapped = state[LINE_PRESSURE_KPA] if params.chamber.sensor_at_valve else state[PRESSURE_KPA]
    return (
        read_angle_deg(params.sensors, state[SENSOR_DEG], angle_noise_deg),
        read_pressure_kpa(params.sensors, tapped, pressure_noise_kpa),
    )
