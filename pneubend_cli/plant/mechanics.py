"""Second-order lag from the quasi-static (hysteretic) angle to the actual bending angle."""

import math
from typing import NamedTuple

from numba import njit

from pneubend_cli.config.plant import MechanicsConfig


class MechanicsParams(NamedTuple):
    natural_frequency_rad_s: float
    damping_ratio: float


def mechanics_params(config: MechanicsConfig) -> MechanicsParams:
    return MechanicsParams(2.0 * math.pi * config.natural_frequency_hz, config.damping_ratio)


@njit(cache=True)
def advance_mechanics(params, angle_deg, rate_deg_s, static_angle_deg, dt_s):
    """One semi-implicit Euler step of  a'' = w^2 (a_static - a) - 2 zeta w a'. Returns (angle, rate)."""
    w = params.natural_frequency_rad_s
    acceleration = w * w * (static_angle_deg - angle_deg) - 2.0 * params.damping_ratio * w * rate_deg_s
    rate_deg_s += dt_s * acceleration
    return angle_deg + dt_s * rate_deg_s, rate_deg_s
