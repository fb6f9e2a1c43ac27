"""Interlocks and sensor sanity (backends/safety.py), tick by tick, without a clock or a rig."""

import math

import numpy as np
import pytest

from pneubend_cli.backends.safety import SafetyMonitor
from pneubend_cli.config.daq import DaqConfig
from pneubend_cli.core.errors import RigFault

DT = 0.002
NEUTRAL_V = 5.0
REST = (1.0, 1.0)  # volts: 0 deg, 0 kPa


def monitor(**daq) -> SafetyMonitor:
    return SafetyMonitor(DaqConfig.model_validate(daq), DT, NEUTRAL_V)


def volts_for(angle_deg: float, pressure_kpa: float) -> tuple[float, float]:
    return 1.0 + angle_deg / 20.0, 1.0 + pressure_kpa / 250.0


def fault_of(check) -> RigFault:
    with pytest.raises(RigFault) as raised:
        check()
    return raised.value


def test_scaling_is_the_configured_line():
    reading = monitor().reading(*volts_for(30.0, 120.0), NEUTRAL_V, 0)
    assert reading.angle_deg == pytest.approx(30.0) and reading.pressure_kpa == pytest.approx(120.0)
    custom = monitor(input={"pressure": {"zero_v": 1.02, "kpa_per_v": 240.0}})
    assert custom.reading(1.0, 2.02, NEUTRAL_V, 0).pressure_kpa == pytest.approx(240.0)


@pytest.mark.parametrize(
    "volts, kind, words",
    [
        ((0.1, 1.0), "sensor_out_of_range", "angle sensor reads 0.100 V on channel 0"),
        ((1.0, 5.6), "sensor_out_of_range", "pressure sensor reads 5.600 V on channel 1"),
        (volts_for(20.0, 310.0), "pressure_over_limit", "pressure 310.0 kPa above the limit 300 kPa"),
        (volts_for(-3.5, 0.0), "angle_out_of_limits", "angle -3.5 deg outside the limits [-3, 85]"),
    ],
)
def test_a_reading_out_of_bounds_is_a_fault(volts, kind, words):
    safety = monitor()
    fault = fault_of(lambda: safety.reading(*volts, NEUTRAL_V, 250))
    assert fault.kind == kind and words in str(fault) and "t = 0.500 s" in str(fault)


def test_electrical_range_is_checked_before_limits():
    """A broken wire (0 V) is reported as such, not as an angle below its limit."""
    fault = fault_of(lambda: monitor().reading(0.0, 1.0, NEUTRAL_V, 0))
    assert fault.kind == "sensor_out_of_range"


def test_stuck_sensor_counts_only_ticks_with_the_valve_open():
    safety = monitor(sanity={"stuck_after_s": 0.1})  # 50 ticks
    stuck_angle_v = 1.5
    pressure = iter(range(10_000))
    for tick in range(200):  # valve at neutral: holding still is legitimate
        safety.reading(stuck_angle_v, volts_for(0, 50 + next(pressure) * 1e-3)[1], NEUTRAL_V, tick)
    for tick in range(200, 249):  # filling: 49 unchanged ticks are not yet a fault
        safety.reading(stuck_angle_v, volts_for(0, 50 + next(pressure) * 1e-3)[1], 8.0, tick)
    fault = fault_of(lambda: safety.reading(stuck_angle_v, 1.3, 8.0, 249))
    assert fault.kind == "sensor_stuck" and "angle sensor stuck at 1.5000 V for 0.1 s" in str(fault)
    assert safety.failed_sensors == {"angle"}


def test_exhausting_at_rest_is_not_an_open_valve():
    """At vent with no pressure left nothing moves; a quiet sensor must not trip the stuck check."""
    safety = monitor(sanity={"stuck_after_s": 0.02})
    for tick in range(100):
        safety.reading(*REST, 0.0, tick)
    pressurised = volts_for(10.0, 40.0)
    for tick in range(100, 110):
        safety.reading(*pressurised, 0.0, tick)
    assert fault_of(lambda: safety.reading(*pressurised, 0.0, 110)).kind == "sensor_stuck"


def test_a_change_resets_the_stuck_count_and_null_disables_it():
    safety = monitor(sanity={"stuck_after_s": 0.02})  # 10 ticks
    for tick in range(100):
        angle_v = 1.5 if tick % 9 else 1.6  # changes every 9th tick: never 10 unchanged
        safety.reading(angle_v, 1.0 + tick * 1e-4, 9.0, tick)
    disabled = monitor(sanity={"stuck_after_s": None})
    for tick in range(1000):  # the angle stuck, the pressure alive: the board is converting
        disabled.reading(1.5, 1.2 + tick * 1e-5, 9.0, tick)


def test_valve_commands_are_clamped_and_a_nan_is_a_fault():
    safety = monitor(limits={"valve_min_v": 1.0, "valve_max_v": 8.0}, output={"vent_v": 1.0})
    assert [safety.command_v(v) for v in (0.0, 4.5, 9.9)] == [1.0, 4.5, 8.0]
    assert safety.clamped_ticks == 2
    assert fault_of(lambda: safety.command_v(math.nan)).kind == "valve_command_invalid"
    safety.restart()
    assert safety.clamped_ticks == 0 and not safety.failed_sensors


def adc_v(volts: float) -> float:
    """A 16-bit converter over ±10 V, as the input board reads."""
    step = 20.0 / 65535
    return -10.0 + round((volts + 10.0) / step) * step


def test_both_sensors_frozen_with_the_valve_open_is_a_fault_sooner_than_a_stuck_one():
    safety = monitor()  # frozen_after_s 0.2 s: 100 ticks; stuck_after_s 0.5 s
    frozen = volts_for(20.0, 80.0)
    for tick in range(100):  # filling; the 99 readings after the first are unchanged
        safety.reading(*frozen, 8.0, tick)
    fault = fault_of(lambda: safety.reading(*frozen, 8.0, 100))
    assert fault.kind == "readings_frozen" and "0.2 s" in str(fault)
    assert not safety.failed_sensors  # the board is to blame, not a sensor: a fresh reading may confirm a vent


def test_frozen_readings_at_rest_are_no_fault():
    """At vent with no pressure to exhaust nothing moves: a quiet board may repeat itself."""
    safety = monitor(sanity={"stuck_after_s": None})
    for tick in range(1000):
        safety.reading(*REST, 0.0, tick)


def test_live_noisy_sensors_never_look_frozen():
    """The twin's sensors (bend sensor in 1/64 deg steps, 0.05 deg rms; pressure 0.2 kPa rms) through the board's
    16-bit converter, held at one operating point with the valve open for 200 s: never frozen, never stuck."""
    rng = np.random.default_rng(7)
    safety = monitor()
    step_deg = 1.0 / 64
    for tick, (angle_noise, pressure_noise) in enumerate(rng.standard_normal((100_000, 2))):
        angle_deg = round((20.0 + 0.05 * angle_noise) / step_deg) * step_deg
        angle_v, pressure_v = volts_for(angle_deg, 80.0 + 0.2 * pressure_noise)
        safety.reading(adc_v(angle_v), adc_v(pressure_v), 8.0, tick)
