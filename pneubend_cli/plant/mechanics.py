"""Second-order lag from the quasi-static (hysteretic) angle to the actual bending angle."""

import math
from typing import NamedTuple

from pneubend_cli.config.plant import MechanicsConfig
from pneubend_cli.core.compiled import njit


class MechanicsParams(NamedTuple):
    natural_frequency_rad_s: float
    damping_ratio: float
    static_friction_deg_per_kpa: float
    kinetic_friction_ratio: float


def mechanics_params(config: MechanicsConfig) -> MechanicsParams:
    return MechanicsParams(
        2.0 * math.pi * config.natural_frequency_hz,
        config.damping_ratio,
        config.static_friction_deg_per_kpa,
        config.kinetic_friction_ratio,
    )


@njit(cache=True)
def advance_mechanics(params, angle_deg, rate_deg_s, static_angle_deg, pressure_kpa, dt_s):
    """One semi-implicit Euler step of  a'' = w^2 (a_static - a) - 2 zeta w a' - friction. Returns (angle, rate).

    Friction between bladder, plate and sheath presses harder the higher the pressure:
    at rest the actuator sticks while the drive w^2 (a_static - a) stays within
    w^2 * static_friction * p; sliding, it is opposed by the kinetic share of that, and
    it sticks again when its rate would reverse. A dead zone in angle, gone at 0 kPa.
    """
    w2 = params.natural_frequency_rad_s**2
    drive = w2 * (static_angle_deg - angle_deg)
    stick_deg = params.static_friction_deg_per_kpa * max(pressure_kpa, 0.0)
    slide = w2 * params.kinetic_friction_ratio * stick_deg
    if rate_deg_s == 0.0:
        if abs(static_angle_deg - angle_deg) <= stick_deg:
            return angle_deg, 0.0  # stuck
        acceleration = drive - slide * (1.0 if drive > 0.0 else -1.0)
    else:
        damping = 2.0 * params.damping_ratio * params.natural_frequency_rad_s * rate_deg_s
        acceleration = drive - damping - slide * (1.0 if rate_deg_s > 0.0 else -1.0)
    new_rate = rate_deg_s + dt_s * acceleration
    if stick_deg > 0.0 and new_rate * rate_deg_s < 0.0:
        new_rate = 0.0  # friction stops the motion rather than reversing it
    return angle_deg + dt_s * new_rate, new_rate
