"""The pseudo-differential filter against an independent implementation (scipy.signal.lfilter)."""

import math

import numpy as np
import pytest
from scipy.signal import bilinear, lfilter

from pneubend_cli.control.pseudo_differential import differentiate, differentiator_coefficients

DT = 0.002


def run_filter(coefficients, signal):
    out, previous, y = [], signal[0], 0.0
    for value in signal:
        y = differentiate(coefficients, value, previous, y)
        previous = value
        out.append(y)
    return np.array(out)


def test_tustin_matches_scipy_bilinear_transform_of_s_over_tau_s_plus_1():
    cutoff = 10.0
    tau = 1 / (2 * math.pi * cutoff)
    b, a = bilinear([1.0, 0.0], [tau, 1.0], fs=1 / DT)
    t = np.arange(2000) * DT
    signal = 30 + 20 * np.sin(2 * np.pi * 0.7 * t) + 5 * np.sin(2 * np.pi * 3.1 * t)
    # Start both from rest on the first sample: filter the deviation from it.
    expected = lfilter(b, a, signal - signal[0])
    got = run_filter(differentiator_coefficients(cutoff, DT, "tustin"), signal)
    np.testing.assert_allclose(got, expected, atol=1e-9)


def test_backward_euler_matches_scipy_on_its_difference_equation():
    tau = 1 / (2 * math.pi * 5.0)
    # H(z) = (1 - z^-1) / ((tau + T) - tau z^-1)
    b, a = [1.0, -1.0], [tau + DT, -tau]
    signal = np.cumsum(np.random.default_rng(3).normal(size=1500))
    expected = lfilter(b, a, signal - signal[0])
    got = run_filter(differentiator_coefficients(5.0, DT, "backward_euler"), signal)
    np.testing.assert_allclose(got, expected, atol=1e-9)


@pytest.mark.parametrize("discretisation", ["tustin", "backward_euler"])
def test_ramp_slope_is_recovered_in_steady_state(discretisation):
    signal = 12.5 * np.arange(3000) * DT  # 12.5 deg/s
    got = run_filter(differentiator_coefficients(10.0, DT, discretisation), signal)
    assert got[-1] == pytest.approx(12.5, rel=1e-9)


def test_unknown_discretisation_is_refused():
    with pytest.raises(ValueError, match="tustin"):
        differentiator_coefficients(10.0, DT, "forward")
