"""The twin's optional physical features (all off by default) against hand computations."""

import math

import numpy as np
import pytest

from pneubend_cli.config.plant import (
    ChamberConfig,
    HysteresisConfig,
    MechanicsConfig,
    PlantConfig,
    SensorsConfig,
    ValveConfig,
)
from pneubend_cli.plant import actuator
from pneubend_cli.plant.hysteresis import creep_step, hysteresis_params
from pneubend_cli.plant.mechanics import advance_mechanics, mechanics_params
from pneubend_cli.plant.sensors import bend_sensor_step, sensor_params
from pneubend_cli.plant.valve import port_openings, valve_params


def test_creep_reaches_its_share_through_a_first_order_lag():
    params = hysteresis_params(HysteresisConfig(creep_fraction=0.2, creep_time_constant_s=0.3))
    creep, h = 0.0, 1e-3
    for _ in range(300):  # 0.3 s = one time constant of a 100 kPa step
        creep, effective = creep_step(params, creep, 100.0, h)
    assert creep == pytest.approx(100.0 * (1 - math.exp(-1)), rel=1e-9)
    assert effective == pytest.approx(80.0 + 0.2 * creep, rel=1e-12)
    off = hysteresis_params(HysteresisConfig())
    assert creep_step(off, 0.0, 100.0, h)[1] == 100.0  # no creep by default


def friction(stick_deg_per_kpa=0.01, ratio=0.8):
    return mechanics_params(
        MechanicsConfig(natural_frequency_hz=4.0, damping_ratio=0.8, static_friction_deg_per_kpa=stick_deg_per_kpa,
                        kinetic_friction_ratio=ratio)
    )  # fmt: skip


def test_friction_sticks_within_its_pressure_proportional_band():
    params = friction()  # 0.01 deg/kPa: a 1 deg stick band at 100 kPa
    assert advance_mechanics(params, 10.0, 0.0, 10.9, 100.0, 1e-4) == (10.0, 0.0)
    angle, rate = advance_mechanics(params, 10.0, 0.0, 11.5, 100.0, 1e-4)
    w2 = (2 * math.pi * 4.0) ** 2
    assert rate == pytest.approx(1e-4 * (w2 * 1.5 - w2 * 0.8 * 1.0), rel=1e-12)  # sliding: kinetic share opposes
    assert angle == pytest.approx(10.0 + 1e-4 * rate)
    # At atmosphere there is no friction: the plain second-order lag moves at once.
    angle, rate = advance_mechanics(params, 1.0, 0.0, 1.2, 0.0, 1e-4)
    assert rate == pytest.approx(1e-4 * w2 * 0.2, rel=1e-12)


def test_friction_stops_motion_instead_of_reversing_it():
    params = friction()
    angle, rate = advance_mechanics(params, 10.0, 0.05, 10.0, 100.0, 1e-3)  # decelerating through zero rate
    assert rate == 0.0


def test_friction_leaves_a_dead_zone_in_angle():
    params = friction(0.02)  # 2 deg at 100 kPa
    angle, rate = 0.0, 0.0
    for _ in range(20000):  # 2 s toward a static angle of 5 deg at 100 kPa
        angle, rate = advance_mechanics(params, angle, rate, 5.0, 100.0, 1e-4)
    assert rate == 0.0
    assert 5.0 - 2.0 <= angle < 5.0  # stuck short of the target, inside the stick band


def test_opening_exponent_lowers_flow_gain_near_neutral():
    params = valve_params(ValveConfig(overlap_v=0.1, leakage_fraction=0.0, opening_exponent=2.0), 101.325)
    fill, exhaust = port_openings(params, 0.5)
    assert fill == pytest.approx(((0.5 - 0.02) / 0.98) ** 2) and exhaust == 0.0
    assert port_openings(params, 1.0)[0] == pytest.approx(1.0)


def test_line_and_bladder_equalise_conserving_air():
    chamber = ChamberConfig(
        dead_volume_cm3=20.0, volume_per_deg_cm3=0.0, polytropic_index=1.0, line_volume_cm3=10.0,
        pressure_sensor_at="valve",
    )  # fmt: skip
    valve = ValveConfig(leakage_fraction=0.0, overlap_v=0.5, neutral_v=5.0)
    params = actuator.plant_params(PlantConfig(chamber=chamber, valve=valve))
    state = actuator.initial_state(params)
    state[actuator.LINE_PRESSURE_KPA] = 150.0  # air trapped at the valve end, valve shut
    for _ in range(500):
        actuator.advance(params, state, 5.0, 0.002)
    atm = 101.325
    expected = ((150.0 + atm) * 10.0 + atm * 20.0) / 30.0 - atm  # isothermal: sum of P V is conserved
    assert state[actuator.PRESSURE_KPA] == pytest.approx(expected, abs=0.05)
    assert state[actuator.LINE_PRESSURE_KPA] == pytest.approx(expected, abs=0.05)
    angle, pressure = actuator.read_sensors(params, state, 0.0, 0.0)
    assert pressure == pytest.approx(expected + 0.5, abs=0.1)  # the sensor taps the line (and has its 0.5 offset)


def test_line_volume_below_two_cm3_is_refused():
    with pytest.raises(ValueError, match="line_volume_cm3 must be 0"):
        ChamberConfig(line_volume_cm3=1.0)
    with pytest.raises(ValueError, match="needs a line"):
        ChamberConfig(pressure_sensor_at="valve")


def test_bend_sensor_lag_and_backlash():
    params = sensor_params(SensorsConfig(angle_time_constant_s=0.02, angle_backlash_deg=0.3))
    lagged, out, h = 0.0, 0.0, 1e-4
    for _ in range(200):  # one time constant of a 10 deg step
        lagged, out = bend_sensor_step(params, lagged, out, 10.0, h)
    assert lagged == pytest.approx(10.0 * (1 - math.exp(-1)), rel=1e-9)
    assert out == pytest.approx(lagged - 0.3)
    plain = sensor_params(SensorsConfig())
    lagged, out = bend_sensor_step(plain, 0.0, 0.0, 5.0, h)
    assert (lagged, out) == (5.0, 5.0)
    backlash = sensor_params(SensorsConfig(angle_backlash_deg=0.3))
    values = [bend_sensor_step(backlash, v, 4.7, v, h)[1] for v in (5.0, 4.8, 4.2)]
    assert values == pytest.approx([4.7, 4.7, 4.5])


def test_features_off_leave_the_twin_as_it_was():
    on_defaults = actuator.plant_params(PlantConfig())
    state = actuator.initial_state(on_defaults)
    for k in range(300):
        actuator.advance(on_defaults, state, 7.0 if k < 150 else 4.0, 0.002)
    assert state[actuator.SENSOR_DEG] == state[actuator.ANGLE_DEG]
    assert state[actuator.LINE_PRESSURE_KPA] == state[actuator.PRESSURE_KPA]
    assert np.isfinite(state).all()
