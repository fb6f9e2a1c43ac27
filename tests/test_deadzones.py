"""Dead-zone measurement on a constructed loop with known widths, and the twin's asymmetry."""

import numpy as np
import pytest

from pneubend_cli.backends.sim import SimBackend
from pneubend_cli.config.controller import ControllerConfig
from pneubend_cli.config.plant import PlantConfig, SensorsConfig
from pneubend_cli.control.cascade import controller_params
from pneubend_cli.identification.deadzones import dead_zones_at, measure_dead_zones
from pneubend_cli.identification.probe import probe_dead_zones
from pneubend_cli.identification.reversals import (
    DOWN_TO_UP,
    UP_TO_DOWN,
    branch_signs,
    measured_reversals,
    reversal_indices,
)
from pneubend_cli.identification.waveforms import ramps_through
from pneubend_cli.signals import moving_average


def play(pressure, half_width):
    """A classical play operator with a constant band (independent of the project's twin)."""
    out, y = [], 0.0
    for p in pressure:
        y = min(max(y, p - half_width), p + half_width)
        out.append(y)
    return np.array(out)


def test_widths_of_a_constructed_loop():
    pressure = ramps_through([100.0, 20.0, 100.0, 0.0], rate_kpa_s=10.0, dt_s=0.002)
    gain, half_width = 0.4, 5.0  # deg/kPa, kPa
    angle = gain * play(pressure, half_width)
    zones = measure_dead_zones(pressure, angle, pressure, threshold_deg=0.5)
    assert [z.direction for z in zones] == [UP_TO_DOWN, DOWN_TO_UP, UP_TO_DOWN]
    # Stuck for the whole band (2 r), then 0.5 deg more at 0.4 deg/kPa.
    expected = 2 * half_width + 0.5 / gain
    for zone in zones:
        assert zone.width_kpa == pytest.approx(expected, abs=0.05)
    assert zones[0].pressure_kpa == pytest.approx(100.0, abs=0.1)  # the 11-sample smoothing rounds the peak
    # The angle is smoothed too; arriving at the reversal on a slope rounds it by ~0.01 deg.
    assert zones[1].angle_deg == pytest.approx(gain * (20 + half_width), abs=0.02)


def test_reversals_skip_holds_and_the_start():
    reference = ramps_through([50.0, 50.0, 10.0, 60.0], rate_kpa_s=10.0, dt_s=0.002, hold_s=1.0)
    turns = reversal_indices(reference)
    assert [d for _, d in turns] == [UP_TO_DOWN, DOWN_TO_UP]


def test_a_dead_zone_larger_than_the_swing_is_not_a_number():
    pressure = ramps_through([100.0, 95.0, 100.0], rate_kpa_s=10.0, dt_s=0.002)
    zones = measure_dead_zones(pressure, 0.4 * play(pressure, 5.0), pressure)
    assert np.isnan(zones[0].width_kpa)


@pytest.fixture(scope="module")
def twin_dead_zones():
    """The default twin's physics, measured without sensor noise: the mid-range peak of the
    asymmetry is a few tenths of a kPa, about the noise's effect on a width."""
    config = ControllerConfig()
    quiet = PlantConfig(sensors=SensorsConfig(angle_noise_rms_deg=0.0, pressure_noise_rms_kpa=0.0))
    backend = SimBackend(quiet, config.dt_s)
    return probe_dead_zones(backend, controller_params(config), [15.0, 30.0, 45.0], 200.0, 10.0)


def test_twin_unloading_dead_zone_is_wider_than_loading_at_the_same_angle(twin_dead_zones):
    for pair in twin_dead_zones:
        assert abs(pair.up_to_down.angle_deg - pair.target_deg) < 2.0
        assert abs(pair.down_to_up.angle_deg - pair.target_deg) < 2.0
        assert pair.up_to_down.width_kpa > pair.down_to_up.width_kpa


def test_twin_asymmetry_is_largest_at_mid_range(twin_dead_zones):
    difference = [p.up_to_down.width_kpa - p.down_to_up.width_kpa for p in twin_dead_zones]
    assert difference[1] >= max(difference[0], difference[2])


def proportional_play(pressure, band):
    """A play operator whose half-width grows with pressure, r = band * p (independent of the twin)."""
    out, z = [], 0.0
    for p in pressure:
        z = min(max(z, p - band * p), p + band * p)
        out.append(z)
    return np.array(out)


def test_direction_dependent_widths_of_a_constructed_loop():
    # After a reversal at p1 from rising, z = p1 (1 - c) holds until p (1 + c) comes down to it; after one
    # at p2 from falling, z = p2 (1 + c) holds until p (1 - c) comes up to it. Then the angle must move
    # threshold / (gain dz/dp) more, with dz/dp = 1 + c falling and 1 - c rising.
    c, gain, threshold = 0.2, 0.4, 0.5
    pressure = ramps_through([150.0, 40.0, 120.0, 0.0], rate_kpa_s=10.0, dt_s=0.002)
    angle = gain * proportional_play(pressure, c)
    zones = measure_dead_zones(pressure, angle, pressure, threshold_deg=threshold)
    expected = [
        150.0 * 2 * c / (1 + c) + threshold / (gain * (1 + c)),
        40.0 * 2 * c / (1 - c) + threshold / (gain * (1 - c)),
        120.0 * 2 * c / (1 + c) + threshold / (gain * (1 + c)),
    ]
    assert [z.direction for z in zones] == [UP_TO_DOWN, DOWN_TO_UP, UP_TO_DOWN]
    assert [z.width_kpa for z in zones] == pytest.approx(expected, abs=0.1)
    assert zones[1].angle_deg == pytest.approx(gain * 40.0 * (1 + c), abs=0.02)


def test_noisy_measured_reversals_find_the_same_dead_zones():
    c, gain = 0.2, 0.4
    pressure = ramps_through([150.0, 40.0, 120.0, 0.0], rate_kpa_s=10.0, dt_s=0.002)
    clean = measure_dead_zones(pressure, gain * proportional_play(pressure, c), pressure)
    rng = np.random.default_rng(3)
    noisy_pressure = pressure + rng.normal(0.0, 0.2, pressure.size)
    noisy_angle = gain * proportional_play(pressure, c) + rng.normal(0.0, 0.05, pressure.size)
    turns = measured_reversals(moving_average(noisy_pressure, 11), min_swing=3.0)
    assert [d for _, d in turns] == [UP_TO_DOWN, DOWN_TO_UP, UP_TO_DOWN]
    assert [abs(i - j) for (i, _), (j, _) in zip(turns, reversal_indices(pressure))] == [pytest.approx(0, abs=30)] * 3
    noisy = dead_zones_at(noisy_pressure, noisy_angle, turns)
    assert [z.width_kpa for z in noisy] == pytest.approx([z.width_kpa for z in clean], abs=0.6)


def test_branch_signs_follow_the_turns():
    signs = branch_signs(10, [(3, UP_TO_DOWN), (6, DOWN_TO_UP)])
    assert signs.tolist() == [1, 1, 1, 1, -1, -1, -1, 1, 1, 1]
    assert branch_signs(4, [(1, DOWN_TO_UP)]).tolist() == [-1, -1, 1, 1]
    assert measured_reversals(np.linspace(0.0, 10.0, 50), 1.0) == []
