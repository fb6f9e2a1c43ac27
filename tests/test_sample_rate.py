"""Any control rate behaves as the paper's 500 Hz: per-tick increments rescaled, the plant sub-stepped finely.

The gains stay defined at 500 Hz (Tables I and II); every increment the outer loop and
the tuner add per tick is multiplied by Ts / Ts_ref, and the twin splits each tick into
sub-steps no longer than `plant.max_substep_s`.
"""

import numpy as np
import pytest

from pneubend_cli.analysis.metrics import tracking_metrics
from pneubend_cli.backends.sim import SimBackend
from pneubend_cli.config.controller import PAPER_METHODS, REFERENCE_SAMPLE_RATE_HZ, ControllerConfig, Method
from pneubend_cli.config.loading import load_config
from pneubend_cli.config.plant import ChamberConfig, PlantConfig
from pneubend_cli.control.cascade import controller_params, controller_step, initial_controller_state
from pneubend_cli.core.errors import InputError
from pneubend_cli.core.log_schema import LOG_COLUMNS
from pneubend_cli.evaluation.closed_loop import run_closed_loop
from pneubend_cli.plant import actuator
from pneubend_cli.references.resolve import build_reference

from conftest import PAPER_CONFIG

ANGLE, REF = LOG_COLUMNS.index("angle_deg"), LOG_COLUMNS.index("ref_deg")


def test_at_the_reference_rate_the_scale_is_exactly_one():
    """Multiplying by exactly 1.0 is exact in floating point: 500 Hz results are bit for bit the unscaled ones."""
    assert REFERENCE_SAMPLE_RATE_HZ == 500.0
    assert controller_params(ControllerConfig()).increment_scale == 1.0
    assert ControllerConfig(sample_rate_hz=1000).increment_scale == 0.5
    assert ControllerConfig(sample_rate_hz=250).increment_scale == 2.0


@pytest.mark.parametrize("rate_hz", [250.0, 1000.0])
def test_outer_loop_increments_are_rescaled_so_the_pressure_ramps_alike_in_time(rate_hz):
    """A held error of 0.5 deg for 0.4 s: P_d(N) = r (N Kp e + Ki Ts e N(N+1)/2), r = Ts / 2 ms (eq. 2, rescaled).

    At 500 Hz the same 0.4 s gives 200 Kp e + ...; the P part is the same at every rate.
    """
    config = ControllerConfig(sample_rate_hz=rate_hz)
    params = controller_params(config, Method.PID)
    dt, r, error = config.dt_s, (1 / rate_hz) / 0.002, 0.5
    ticks = round(0.4 / dt)
    state = initial_controller_state(params, 20.0)
    for _ in range(ticks):
        state, out = controller_step(params, state, 20.0, 20.0 - error, state.pressure_ref_kpa)
    expected = r * (ticks * 0.1 * error + 1.0e-5 * dt * error * ticks * (ticks + 1) / 2)
    assert out.pressure_ref_kpa == pytest.approx(expected, rel=1e-12)
    assert out.pressure_ref_kpa == pytest.approx(200 * 0.1 * error, rel=1e-3)  # what 500 Hz reaches in 0.4 s
    assert out.kp_fb == 0.1  # gains reported in the paper's units


@pytest.fixture(scope="module")
def rmse_by_rate():
    """RMSE of every method on the shipped 30 s reference at 250, 500 and 1000 Hz."""
    results = {}
    for rate_hz in (250, 500, 1000):
        config = load_config(PAPER_CONFIG, [f"controller.sample_rate_hz={rate_hz}"])
        dt_s = config.controller.dt_s
        reference = build_reference(config.references[0], dt_s, 60.0, PAPER_CONFIG.parent).angle_deg
        for method in PAPER_METHODS:
            backend = SimBackend(config.plant, dt_s)
            log = run_closed_loop(backend, controller_params(config.controller, method), reference, 0, _ignore)
            results[method, rate_hz] = tracking_metrics(log[:, REF], log[:, ANGLE]).rmse_deg
    return results


@pytest.mark.parametrize("method", PAPER_METHODS)
@pytest.mark.parametrize("rate_hz", [250, 1000])
def test_tracking_error_is_the_same_at_other_rates(rmse_by_rate, method, rate_hz):
    """Without the rescaling: PID 3.80 / 1.98 / 4.12 deg and 2DoF 2.86 / 1.18 / 4.98 deg at 250 / 500 / 1000 Hz."""
    at_reference = rmse_by_rate[method, 500]
    assert 0.5 < at_reference < 3.0  # the loop tracks at all
    assert rmse_by_rate[method, rate_hz] == pytest.approx(at_reference, rel=0.15)


def test_too_slow_a_rate_is_refused_with_the_reason(tmp_path):
    config = tmp_path / "slow.yaml"
    config.write_text(PAPER_CONFIG.read_text().replace("sample_rate_hz: 500", "sample_rate_hz: 40"))
    with pytest.raises(InputError, match=r"controller.sample_rate_hz.*40 Hz is below 100 Hz.*inner pressure loop"):
        load_config(config)


@pytest.mark.parametrize("dt_s, count", [(0.002, 10), (0.001, 5), (0.004, 20), (0.05, 250), (1 / 300, 17), (0.0001, 1)])
def test_a_tick_is_split_into_the_fewest_sub_steps_no_longer_than_the_maximum(dt_s, count):
    assert actuator.substep_count(dt_s, 2.0e-4) == count


def test_a_stiff_line_at_20_hz_integrates_as_at_500_hz():
    """A 2 cm^3 line, the stiffest allowed, filled and vented with the valve held 50 ms at a time.

    Ticked at 20 Hz the twin follows its 500 Hz trajectory; with the former fixed 10
    sub-steps per tick (5 ms each at 20 Hz) it was off by a quarter of the swing.
    """
    params = actuator.plant_params(PlantConfig(chamber=ChamberConfig(line_volume_cm3=2.0)))
    at_500_hz = _held_valve_trajectory(params, 0.002)
    at_20_hz = _held_valve_trajectory(params, 0.05)
    swing_kpa = np.ptp(at_500_hz[:, 0])
    assert swing_kpa > 300.0 and np.isfinite(at_20_hz).all()
    np.testing.assert_allclose(at_20_hz, at_500_hz, atol=0.01 * swing_kpa)
    ten_per_tick = _held_valve_trajectory(params._replace(max_substep_s=0.005), 0.05)
    assert np.max(np.abs(ten_per_tick[:, 0] - at_500_hz[:, 0])) > 0.2 * swing_kpa


def test_the_former_sub_step_setting_is_named_with_its_replacement():
    with pytest.raises(ValueError, match="substeps_per_tick is replaced by max_substep_s"):
        PlantConfig.model_validate({"substeps_per_tick": 10})


def _held_valve_trajectory(params, dt_s):
    """Pressure and angle every 50 ms: 1 s at 6.5 V (fill), 1 s at 3.5 V (vent)."""
    state = actuator.initial_state(params)
    samples = []
    for hold in range(40):
        valve_v = 6.5 if hold < 20 else 3.5
        for _ in range(round(0.05 / dt_s)):
            actuator.advance(params, state, valve_v, dt_s)
        samples.append((state[actuator.PRESSURE_KPA], state[actuator.ANGLE_DEG]))
    return np.array(samples)


def _ignore(*_args):
    pass
