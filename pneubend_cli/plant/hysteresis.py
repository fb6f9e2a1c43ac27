"""Asymmetric rate-independent hysteresis: a generalised Prandtl-Ishlinskii play bank.

Operator i keeps its state z_i (kPa) inside the band [p - r_i(p), p + r_i(p)] with the
half-width  r_i(p) = band_i * p / (1 + p / p_sat): zero at 0 kPa, so every loop closes at
atmosphere as the plate straightens the actuator; growing with pressure (the inflated
bladder presses harder on plate and sheath) and levelling off once the sheath is taut.

A single play operator gives the same dead zone after both kinds of reversal at a given
angle. A bank of pressure-widening operators does not: after a reversal the narrowest
operators move first, their dead zone grows with the pressure at the reversal, and at
a given angle the loading branch (reversal to depressurising) sits at a higher pressure
than the unloading branch. The dead zone after a pressurising -> depressurising reversal
is therefore the wider one. At high pressure the bands stop widening and the two
directions meet again, so the difference is largest at mid-range.
"""

import math
from typing import NamedTuple

import numpy as np

from pneubend_cli.config.plant import HysteresisConfig
from pneubend_cli.core.compiled import njit


class HysteresisParams(NamedTuple):
    band_fractions: np.ndarray
    band_saturation_pressure_kpa: float
    weights: np.ndarray  # normalised to sum 1, so the bank output is in kPa
    angle_gain_deg_per_kpa: float
    saturation_pressure_kpa: float
    creep_fraction: float
    creep_time_constant_s: float


def hysteresis_params(config: HysteresisConfig) -> HysteresisParams:
    weights = np.asarray(config.weights, dtype=np.float64)
    return HysteresisParams(
        band_fractions=np.asarray(config.band_fractions, dtype=np.float64),
        band_saturation_pressure_kpa=config.band_saturation_pressure_kpa,
        weights=weights / weights.sum(),
        angle_gain_deg_per_kpa=config.angle_gain_deg_per_kpa,
        saturation_pressure_kpa=config.saturation_pressure_kpa,
        creep_fraction=config.creep_fraction,
        creep_time_constant_s=config.creep_time_constant_s,
    )


@njit(cache=True)
def update_play_bank(params, states_kpa, pressure_kpa):
    """Move every operator's state into its band at this pressure (in place); return the weighted output."""
    p = max(pressure_kpa, 0.0)
    widening = p / (1.0 + p / params.band_saturation_pressure_kpa)
    output = 0.0
    for i in range(states_kpa.size):
        half_width = params.band_fractions[i] * widening
        states_kpa[i] = min(max(states_kpa[i], p - half_width), p + half_width)
        output += params.weights[i] * states_kpa[i]
    return output


@njit(cache=True)
def output_map_deg(params, bank_output_kpa):
    """Monotone static map from the bank output to the quasi-static bending angle."""
    scale = params.saturation_pressure_kpa
    return params.angle_gain_deg_per_kpa * scale * (1.0 - math.exp(-bank_output_kpa / scale))


@njit(cache=True)
def creep_step(params, creep_kpa, bank_output_kpa, dt_s):
    """Viscoelastic creep of the bladder: returns (new creep state, effective bank output).

    A share `creep_fraction` of the bank output is reached only through a first-order
    lag (integrated exactly over dt_s), the rest at once, as in a standard linear solid:
    the faster the pressure changes, the further the angle lags.
    """
    creep_kpa += (bank_output_kpa - creep_kpa) * (1.0 - math.exp(-dt_s / params.creep_time_constant_s))
    share = params.creep_fraction
    return creep_kpa, (1.0 - share) * bank_output_kpa + share * creep_kpa
