"""Dead-zone measurement on a constructed loop with known widths, and the twin's asymmetry."""

import numpy as np
import pytest

from pneubend_cli.backends.sim import SimBackend
from pneubend_cli.config.controller import ControllerConfig
from pneubend_cli.config.plant import PlantConfig
from pneubend_cli.control.cascade import controller_params
from pneubend_cli.identification.deadzones import DOWN_TO_UP, UP_TO_DOWN, measure_dead_zones, reversal_indices
from pneubend_cli.identification.probe import probe_dead_zones
from pneubend_cli.identification.waveforms import ramps_through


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
    assert zones[1].angle_deg == pytest.approx(gain * (20 + half_width), abs=0.01)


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
    config = ControllerConfig()
    backend = SimBackend(PlantConfig(), config.dt_s)
    return probe_dead_zones(backend, controller_params(config), [15.0, 30.0, 45.0], 200.0, 10.0)


def test_twin_unloading_dead_zone_is_wider_than_loading_at_the_same_angle(twin_dead_zones):
    for pair in twin_dead_zones:
        assert abs(pair.up_to_down.angle_deg - pair.target_deg) < 2.0
        assert abs(pair.down_to_up.angle_deg - pair.target_deg) < 2.0
        assert pair.up_to_down.width_kpa > pair.down_to_up.width_kpa


def test_twin_asymmetry_is_largest_at_mid_range(twin_dead_zones):
    difference = [p.up_to_down.width_kpa - p.down_to_up.width_kpa for p in twin_dead_zones]
    assert difference[1] >= max(difference[0], difference[2])
