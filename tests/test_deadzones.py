"""Dead-zone measurement on a constructed loop with known widths, and the twin's asymmetry."""

import numpy as np
import pytest

from pneubend_cli.backends.sim import SimBackend
from pneubend_cli.config.controller import ControllerConfig
from pneubend_cli.config.plant import PlantConfig, SensorsConfig
from pneubend_cli.control.cascade import controller_params
from pneubend_cli.core.log_schema import PRESSURE_LOG_COLUMNS
from pneubend_cli.core.smoothing import moving_average
from pneubend_cli.evaluation.pressure_loop import run_pressure_loop
from pneubend_cli.identification.deadzones import (
    DOWN_TO_UP,
    UP_TO_DOWN,
    branch_signs,
    dead_zones_at,
    measured_reversals,
    reversal_indices,
)
from pneubend_cli.identification.waveforms import (
    major_loop,
    ramps_through,
    reversal_curve_turning_points,
    triangle_cycles,
)

PRESSURE_REF, PRESSURE, ANGLE = (
    PRESSURE_LOG_COLUMNS.index(c) for c in ("pressure_ref_kpa", "pressure_kpa", "angle_deg")
)


def measure_dead_zones(pressure_kpa, angle_deg, pressure_ref_kpa, threshold_deg=0.5):
    """One dead zone per reversal of the clean reference, smoothed as the 500 Hz pressure loop's record is."""
    return dead_zones_at(pressure_kpa, angle_deg, reversal_indices(pressure_ref_kpa), threshold_deg, 11)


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
    backend, params, angles = SimBackend(quiet, config.dt_s), controller_params(config), [15.0, 30.0, 45.0]
    major = run_pressure_loop(backend, params, triangle_cycles(200.0, 2, 10.0, params.dt_s), 0, lambda *_: None)
    loop = major_loop(major[:, PRESSURE], major[:, ANGLE], major[:, PRESSURE_REF], 2)
    curves = ramps_through(reversal_curve_turning_points(loop, angles, 200.0), 10.0, params.dt_s)
    log = run_pressure_loop(backend, params, curves, 1, lambda *_: None)
    zones = measure_dead_zones(log[:, PRESSURE], log[:, ANGLE], log[:, PRESSURE_REF])
    # Reversal order: (top at a_i, bottom at 0) for each angle, then (top at full, bottom at a_i), then full top.
    ups, downs = zones[0 : 2 * len(angles) : 2], zones[2 * len(angles) + 1 :: 2][: len(angles)]
    assert {z.direction for z in ups} == {UP_TO_DOWN} and {z.direction for z in downs} == {DOWN_TO_UP}
    return list(zip(angles, ups, downs))


def test_twin_unloading_dead_zone_is_wider_than_loading_at_the_same_angle(twin_dead_zones):
    for target_deg, up_to_down, down_to_up in twin_dead_zones:
        assert abs(up_to_down.angle_deg - target_deg) < 2.0
        assert abs(down_to_up.angle_deg - target_deg) < 2.0
        assert up_to_down.width_kpa > down_to_up.width_kpa


def test_twin_asymmetry_is_largest_at_mid_range(twin_dead_zones):
    difference = [up.width_kpa - down.width_kpa for _, up, down in twin_dead_zones]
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
    noisy = dead_zones_at(noisy_pressure, noisy_angle, turns, threshold=0.5, smoothing_samples=11)
    assert [z.width_kpa for z in noisy] == pytest.approx([z.width_kpa for z in clean], abs=0.6)


def test_branch_signs_follow_the_turns():
    signs = branch_signs(10, [(3, UP_TO_DOWN), (6, DOWN_TO_UP)])
    assert signs.tolist() == [1, 1, 1, 1, -1, -1, -1, 1, 1, 1]
    assert branch_signs(4, [(1, DOWN_TO_UP)]).tolist() == [-1, -1, 1, 1]
    assert measured_reversals(np.linspace(0.0, 10.0, 50), 1.0) == []


def sparse_sma_like_record(step=0.1):
    """One sample per input step, as a voltage-stepped actuator: a major loop, then reversal curves
    from the loading branch at several levels, each back to 0 (a play of half-width 0.4 after a
    threshold, computed here). Returns input, output and the index of each maximum."""
    turning = [4.0, 0.0]
    for level in (1.5, 2.0, 2.5, 3.0, 3.5):
        turning += [level, 0.0]
    u = ramps_through(turning, rate_kpa_s=step, dt_s=1.0)
    y = 5.0 * play(np.maximum(u - 1.0, 0.0), 0.4)
    maxima = [k for k in range(1, u.size - 1) if u[k - 1] < u[k] >= u[k + 1]]
    return u, y, maxima


def test_sparse_reversals_are_found_between_their_neighbours_and_smoothing_never_moves_them():
    from pneubend_cli.identification.deadzones import choose_smoothing
    from pneubend_cli.identification.record import input_reversals

    u, y, maxima = sparse_sma_like_record()
    turns = input_reversals(u, 0.02)
    assert [index for index, direction in turns if direction == UP_TO_DOWN] == maxima
    width = choose_smoothing(u, y, turns)
    assert width == 1  # 15 samples on the shortest branch: too few to average
    zones = dead_zones_at(u, y, turns, threshold=0.02 * np.ptp(y), smoothing_samples=width)
    tops = [z for z in zones if z.direction == UP_TO_DOWN]
    # Each reversal curve's own peak, not a neighbour's: the input levels and the output there.
    assert [z.pressure_kpa for z in tops] == pytest.approx([4.0, 1.5, 2.0, 2.5, 3.0, 3.5], abs=1e-9)
    assert [z.angle_deg for z in tops] == pytest.approx(y[maxima], abs=1e-9)
    # Stuck for the play's band (0.8) plus the threshold's travel at 5 per unit, to the step.
    threshold_travel = 0.02 * np.ptp(y) / 5.0
    assert np.isnan(tops[1].width_kpa)  # from 1.5 the shaped input falls 0.5, less than the band: never moves
    for zone in tops[:1] + tops[2:]:
        assert zone.width_kpa == pytest.approx(0.8 + threshold_travel, abs=0.1 + 1e-9)
    # Twice as dense: a 3-sample average, which leaves every peak within 1 % of its range.
    u, y, maxima = sparse_sma_like_record(step=0.05)
    turns = input_reversals(u, 0.02)
    assert choose_smoothing(u, y, turns) == 3
    tops = [z for z in dead_zones_at(u, y, turns, 0.02 * np.ptp(y), 3) if z.direction == UP_TO_DOWN]
    assert [z.pressure_kpa for z in tops] == pytest.approx([4.0, 1.5, 2.0, 2.5, 3.0, 3.5], abs=0.01 * np.ptp(u))
    assert [z.angle_deg for z in tops] == pytest.approx(y[maxima], abs=0.01 * np.ptp(y))


def test_dense_records_are_smoothed_and_the_width_grows_no_cliff_with_the_row_count():
    from pneubend_cli.identification.deadzones import choose_smoothing
    from pneubend_cli.identification.record import input_reversals

    pressure = ramps_through([100.0, 20.0, 100.0, 0.0], rate_kpa_s=10.0, dt_s=0.002)
    rng = np.random.default_rng(0)
    angle = 0.4 * play(pressure, 5.0) + rng.normal(0, 0.05, pressure.size)
    assert choose_smoothing(pressure, angle, input_reversals(pressure, 0.02)) == 11
    # A few rows: no smoothing wider than an eighth of the shortest branch, so no sudden change.
    short = ramps_through([3.0, 0.0, 3.0], rate_kpa_s=1.0, dt_s=1.0)  # 10 rows
    for rows in (short, np.append(short, 1.0)):
        assert choose_smoothing(rows, rows, input_reversals(rows, 0.02)) == 1


def test_the_threshold_follows_the_output_range():
    from pneubend_cli.identification.deadzones import threshold_from_range
    from pneubend_cli.identification.record import input_reversals

    u, y, _ = sparse_sma_like_record()
    turns = input_reversals(u, 0.02)
    widths = []
    for scale in (1.0, 1000.0):
        zones = dead_zones_at(u, scale * y, turns, threshold_from_range(scale * y, 0.02), 1)
        widths.append([z.width_kpa for z in zones])
    assert widths[0] == pytest.approx(widths[1], nan_ok=True)


def test_every_sample_of_a_sparse_record_is_on_the_branch_its_input_follows():
    from pneubend_cli.identification.record import input_reversals

    u, _, _ = sparse_sma_like_record()
    signs = branch_signs(u.size, input_reversals(u, 0.02))
    rising = np.sign(np.diff(u))  # the input's own direction into each sample
    assert np.all(signs[1:] == rising)  # no loading sample near a top taken for unloading
