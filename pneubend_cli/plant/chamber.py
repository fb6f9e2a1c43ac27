"""Bladder air as a polytropic gas in a volume that grows with bending, and the line that feeds it.

dP/dt = n R T / V * mdot - n P / V * dV/dt   (P absolute, V from the bending angle)

Optionally the tube and fittings between valve and bladder are a volume of their own
(rigid, dP/dt = n R T / V_line * mdot), joined to the bladder by an ISO 6358 restriction:
the bladder's pressure then lags the valve's.
"""

from typing import NamedTuple

from pneubend_cli.config.plant import ChamberConfig
from pneubend_cli.core.compiled import njit
from pneubend_cli.plant.valve import DM3_PER_S_BAR_TO_M3_PER_S_PA

AIR_GAS_CONSTANT_J_KG_K = 287.05
CM3_TO_M3 = 1.0e-6


class ChamberParams(NamedTuple):
    dead_volume_m3: float
    volume_per_deg_m3: float
    polytropic_index: float
    air_temperature_k: float
    atmospheric_pressure_pa: float
    line_volume_m3: float  # 0: no separate line
    line_conductance_m3_s_pa: float
    sensor_at_valve: bool


def chamber_params(config: ChamberConfig) -> ChamberParams:
    return ChamberParams(
        dead_volume_m3=config.dead_volume_cm3 * CM3_TO_M3,
        volume_per_deg_m3=config.volume_per_deg_cm3 * CM3_TO_M3,
        polytropic_index=config.polytropic_index,
        air_temperature_k=config.air_temperature_k,
        atmospheric_pressure_pa=config.atmospheric_pressure_kpa * 1e3,
        line_volume_m3=config.line_volume_cm3 * CM3_TO_M3,
        line_conductance_m3_s_pa=config.line_conductance_dm3_per_s_bar * DM3_PER_S_BAR_TO_M3_PER_S_PA,
        sensor_at_valve=config.pressure_sensor_at == "valve",
    )


@njit(cache=True)
def volume_m3(params, angle_deg):
    # The bladder cannot shrink below its dead volume, even if the mechanics undershoot 0 deg.
    return params.dead_volume_m3 + params.volume_per_deg_m3 * max(angle_deg, 0.0)


@njit(cache=True)
def pressure_rate_pa_s(params, pressure_pa, mass_flow_kg_s, angle_deg, angle_rate_deg_s):
    """Polytropic pressure rate of the chamber for a net inflow and a bending rate."""
    volume = volume_m3(params, angle_deg)
    volume_rate = params.volume_per_deg_m3 * angle_rate_deg_s if angle_deg > 0.0 else 0.0
    n = params.polytropic_index
    return (
        n * AIR_GAS_CONSTANT_J_KG_K * params.air_temperature_k * mass_flow_kg_s - n * pressure_pa * volume_rate
    ) / volume


@njit(cache=True)
def line_pressure_rate_pa_s(params, mass_flow_kg_s):
    """Pressure rate of the rigid line volume for a net inflow."""
    return (
        params.polytropic_index
        * AIR_GAS_CONSTANT_J_KG_K
        * params.air_temperature_k
        * mass_flow_kg_s
        / params.line_volume_m3
    )
