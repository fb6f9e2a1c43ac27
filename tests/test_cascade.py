"""The cascade controller: incremental outer loop, positional inner loop, clamps, method switches."""

import math

import numpy as np
import pytest
from scipy.signal import bilinear, lfilter

from pneubend_cli.config.controller import ControllerConfig, Method
from pneubend_cli.control.cascade import (
    controller_params,
    controller_step,
    initial_controller_state,
    pressure_loop_step,
)

CONFIG = ControllerConfig()
DT = CONFIG.dt_s


def drive(params, reference, angle=None, pressure=None):
    """Step the controller; angle and pressure default to 'perfect' (angle = reference, P = P_d)."""
    state = initial_controller_state(params, reference[0])
    outputs = []
    for k, ref in enumerate(reference):
        a = ref if angle is None else angle[k]
        p = state.pressure_ref_kpa if pressure is None else pressure[k]
        state, out = controller_step(params, state, ref, a, p)
        outputs.append(out)
    return state, outputs


def test_static_feedforward_accumulates_kff_times_filtered_velocity():
    params = controller_params(CONFIG, Method.FF_STATIC)
    t = np.arange(5000) * DT
    reference = 30 - 20 * np.cos(2 * np.pi * 0.3 * t)
    _, outputs = drive(params, reference)
    tau = 1 / (2 * math.pi * CONFIG.pseudo_differential.cutoff_hz)
    b, a = bilinear([1.0, 0.0], [tau, 1.0], fs=1 / DT)
    thd1 = lfilter(b, a, reference - reference[0])
    expected = np.cumsum(5.0e-3 * thd1)
    got = np.array([o.pressure_ref_kpa for o in outputs])
    np.testing.assert_allclose(got, expected, rtol=1e-9, atol=1e-9)
    # With Table I, the static feedforward alone gives P_d ~ (K_ff / Ts) (theta_d - theta_d(0)) = 2.5 kPa/deg.
    lag_ticks = int(round(tau / DT))
    np.testing.assert_allclose(got[lag_ticks:], 2.5 * (reference[:-lag_ticks] - reference[0]), atol=0.2)


def test_pid_method_has_no_feedforward():
    params = controller_params(CONFIG, Method.PID)
    reference = np.linspace(0, 40, 1000)
    _, outputs = drive(params, reference)
    assert all(o.dp_ff_kpa == 0.0 for o in outputs)
    assert all(o.pressure_ref_kpa == 0.0 for o in outputs)  # no error, no feedforward: nothing moves


def test_outer_loop_is_incremental_p_acts_as_integral_gain():
    params = controller_params(CONFIG, Method.PID)
    n, error = 200, 0.5
    reference = np.full(n, 20.0)
    _, outputs = drive(params, reference, angle=np.full(n, 20.0 - error))
    # P_d(n) = n Kp e + Ki Ts e n(n+1)/2 (the I term sums a growing error sum)
    expected = n * 0.1 * error + 1.0e-5 * DT * error * n * (n + 1) / 2
    assert outputs[-1].pressure_ref_kpa == pytest.approx(expected, rel=1e-12)
    assert outputs[-1].dp_fb_kpa == pytest.approx(0.1 * error + 1.0e-5 * DT * error * n, rel=1e-12)


def test_pressure_reference_is_clamped_without_windup():
    params = controller_params(CONFIG, Method.PID)
    n = 8000  # 10 deg error for 16 s would ask 8000 kPa
    state, outputs = drive(params, np.full(n, 50.0), angle=np.full(n, 40.0))
    assert max(o.pressure_ref_kpa for o in outputs) == CONFIG.outer.pressure_ref_max_kpa
    first_clamped = next(k for k, o in enumerate(outputs) if o.pressure_ref_kpa == CONFIG.outer.pressure_ref_max_kpa)
    assert state.error_sum_deg == pytest.approx(10.0 * first_clamped, rel=1e-9)
    # Once the error reverses, P_d leaves the clamp at once (nothing wound up).
    state, out = controller_step(params, state, 50.0, 51.0, 0.0)
    assert out.pressure_ref_kpa < CONFIG.outer.pressure_ref_max_kpa
    # ... and never goes below 0 either.
    state, outputs = drive(params, np.full(100, 10.0), angle=np.full(100, 30.0))
    assert min(o.pressure_ref_kpa for o in outputs) == 0.0


def test_inner_loop_is_positional_around_neutral():
    params = controller_params(CONFIG)
    valve, integral, error = pressure_loop_step(params, 0.0, 0.0, 50.0, 40.0)
    assert error == 10.0
    assert integral == pytest.approx(10.0 * DT)
    assert valve == pytest.approx(5.0 + 0.08 * 10.0 + 2.0e-5 * 10.0 * DT, rel=1e-12)


def test_inner_integral_freezes_while_valve_saturates():
    params = controller_params(CONFIG)
    valve, integral, _ = pressure_loop_step(params, 1.0, 0.0, 200.0, 0.0)  # asks 5 + 16 V
    assert valve == 10.0
    assert integral == 1.0
    valve, integral, _ = pressure_loop_step(params, 1.0, 0.0, 0.0, 200.0)  # asks 5 - 16 V
    assert valve == 0.0
    assert integral == 1.0
    # Saturated high but the error now pulls back: the integral may unwind.
    valve, integral, _ = pressure_loop_step(params, 1.0, 0.0, 0.0, 1.0)
    assert integral == pytest.approx(1.0 - DT)


@pytest.mark.parametrize(
    "method, kp_moves, kff_moves",
    [
        (Method.PID, False, False),
        (Method.FF_STATIC, False, False),
        (Method.FF_ADAPTIVE, False, True),
        (Method.FB_ADAPTIVE, True, False),
        (Method.TWO_DOF, True, True),
    ],
)
def test_each_method_adapts_exactly_its_gains(method, kp_moves, kff_moves):
    params = controller_params(CONFIG, method)
    t = np.arange(3000) * DT
    reference = 30 - 20 * np.cos(2 * np.pi * 0.5 * t)  # U-turns every second
    _, outputs = drive(params, reference, angle=reference - 1.5)
    kp = np.array([o.kp_fb for o in outputs])
    kff = np.array([o.kff for o in outputs])
    assert (kp.max() > 0.1) == kp_moves
    assert (kff.max() > 5.0e-3) == kff_moves
    assert kp.min() == 0.1 and kff.min() == 5.0e-3  # floors of eq. 11


def test_gains_rise_while_decelerating_into_a_u_turn():
    params = controller_params(CONFIG, Method.TWO_DOF)
    t = np.arange(1500) * DT
    reference = 30 - 20 * np.cos(2 * np.pi * 0.5 * t)  # top U-turn at t = 1 s
    _, outputs = drive(params, reference)
    d = np.array([o.direction for o in outputs])
    kff = np.array([o.kff for o in outputs])
    top = int(1.0 / DT)
    assert np.all(d[top - 200 : top - 20] == 1.0)  # decelerating upward
    assert np.all(d[top + 20 : top + 200] == -1.0)  # accelerating away downward
    assert kff[top] > kff[top - 200] and kff[top + 200] < kff[top]
