"""Pseudo-differential: the first-order filtered derivative s / (tau s + 1), discretised.

Written as  y(t) = gain * (x(t) - x(t-1)) + pole * y(t-1):
- Tustin (bilinear):  gain = 2 / (2 tau + Ts),  pole = (2 tau - Ts) / (2 tau + Ts)
- backward Euler:     gain = 1 / (tau + Ts),    pole = tau / (tau + Ts)
Both have unit gain on a ramp's slope in steady state (a ramp of slope v gives y -> v).
thd2 is the same filter applied to thd1.
"""

import math
from typing import NamedTuple

from pneubend_cli.core.compiled import njit


class DifferentiatorCoefficients(NamedTuple):
    gain_per_s: float
    pole: float


def differentiator_coefficients(cutoff_hz: float, dt_s: float, discretisation: str) -> DifferentiatorCoefficients:
    tau_s = 1.0 / (2.0 * math.pi * cutoff_hz)
    if discretisation == "tustin":
        return DifferentiatorCoefficients(2.0 / (2.0 * tau_s + dt_s), (2.0 * tau_s - dt_s) / (2.0 * tau_s + dt_s))
    if discretisation == "backward_euler":
        return DifferentiatorCoefficients(1.0 / (tau_s + dt_s), tau_s / (tau_s + dt_s))
    raise ValueError(f"unknown discretisation {discretisation!r}; expected 'tustin' or 'backward_euler'")


@njit(cache=True)
def differentiate(coefficients, value, previous_value, previous_output):
    """One step of the filtered derivative."""
    return coefficients.gain_per_s * (value - previous_value) + coefficients.pole * previous_output
