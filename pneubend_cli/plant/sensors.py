"""Bend sensor, pressure sensor and the 16-bit analog boards.

The angle is quantised by the bend sensor itself. The pressure sensor's voltage (with
its zero error and noise) goes through the input board's ADC and is scaled back to kPa
with the sensor's nominal calibration, as a controller on the rig would do. The valve
command goes through the output board's DAC.
"""

import math
from typing import NamedTuple

import numpy as np

from pneubend_cli.config.plant import SensorsConfig
from pneubend_cli.core.compiled import njit


class SensorParams(NamedTuple):
    angle_resolution_deg: float
    angle_time_constant_s: float
    angle_backlash_deg: float
    pressure_zero_v: float
    pressure_kpa_per_v: float
    pressure_offset_kpa: float
    adc_min_v: float
    adc_max_v: float
    adc_step_v: float
    dac_min_v: float
    dac_max_v: float
    dac_step_v: float


def sensor_params(config: SensorsConfig) -> SensorParams:
    return SensorParams(
        angle_resolution_deg=config.angle_resolution_deg,
        angle_time_constant_s=config.angle_time_constant_s,
        angle_backlash_deg=config.angle_backlash_deg,
        pressure_zero_v=config.pressure_zero_v,
        pressure_kpa_per_v=config.pressure_kpa_per_v,
        pressure_offset_kpa=config.pressure_offset_kpa,
        adc_min_v=config.adc_min_v,
        adc_max_v=config.adc_max_v,
        adc_step_v=(config.adc_max_v - config.adc_min_v) / (2**config.adc_bits - 1),
        dac_min_v=config.dac_min_v,
        dac_max_v=config.dac_max_v,
        dac_step_v=(config.dac_max_v - config.dac_min_v) / (2**config.dac_bits - 1),
    )


@njit(cache=True)
def quantise(value, low, high, step):
    """Clip to [low, high] and round to the nearest code of a converter with this step."""
    clipped = min(max(value, low), high)
    return low + round((clipped - low) / step) * step


@njit(cache=True)
def bend_sensor_step(params, lagged_deg, backlash_deg, true_angle_deg, dt_s):
    """The bend sensor's own dynamics: a first-order lag, then backlash. Returns (lagged, backlash) states."""
    if params.angle_time_constant_s > 0.0:
        lagged_deg += (true_angle_deg - lagged_deg) * (1.0 - math.exp(-dt_s / params.angle_time_constant_s))
    else:
        lagged_deg = true_angle_deg
    band = params.angle_backlash_deg
    return lagged_deg, min(max(backlash_deg, lagged_deg - band), lagged_deg + band)


@njit(cache=True)
def read_angle_deg(params, true_angle_deg, noise_deg):
    step = params.angle_resolution_deg
    return round((true_angle_deg + noise_deg) / step) * step


@njit(cache=True)
def pressure_sensor_v(params, true_pressure_kpa, noise_kpa):
    """The pressure sensor's output voltage, zero error and noise included, before any board."""
    return (
        params.pressure_zero_v
        + (true_pressure_kpa + params.pressure_offset_kpa + noise_kpa) / params.pressure_kpa_per_v
    )


@njit(cache=True)
def read_pressure_kpa(params, true_pressure_kpa, noise_kpa):
    volts = quantise(
        pressure_sensor_v(params, true_pressure_kpa, noise_kpa), params.adc_min_v, params.adc_max_v, params.adc_step_v
    )
    return (volts - params.pressure_zero_v) * params.pressure_kpa_per_v


@njit(cache=True)
def write_valve_v(params, command_v):
    """Voltage the output board actually produces for a command."""
    return quantise(command_v, params.dac_min_v, params.dac_max_v, params.dac_step_v)


def draw_noise(rng: np.random.Generator, noise_rms: np.ndarray, ticks: int) -> np.ndarray:
    """The sensors' noise for the next `ticks` readings: a (ticks, 2) block of standard normals, one (angle,
    pressure) pair per reading, scaled by the (angle deg, pressure kPa) rms. Every path that simulates the
    twin draws it here, so a seed gives the same noise whichever path runs it."""
    noise = rng.standard_normal((ticks, 2))
    noise *= noise_rms
    return noise
