"""Proportional 5/3 flow valve (Festo MPYE-5 class) with ISO 6358 flow.

The spool follows the command voltage through a first-order lag. Around the neutral
voltage an overlap band keeps both ports shut (only leakage flows); beyond it the
opening grows linearly to full stroke. Each port is an ISO 6358 orifice whose sonic
conductance scales with the opening.
"""

import math
from typing import NamedTuple

from pneubend_cli.config.plant import ValveConfig
from pneubend_cli.core.compiled import njit

# ISO 8778 standard reference atmosphere (ANR), the basis of the sonic conductance C.
ANR_DENSITY_KG_M3 = 1.185
ANR_TEMPERATURE_K = 293.15
DM3_PER_S_BAR_TO_M3_PER_S_PA = 1.0e-3 / 1.0e5


class ValveParams(NamedTuple):
    supply_pressure_pa: float  # absolute
    fill_conductance_m3_s_pa: float
    exhaust_conductance_m3_s_pa: float
    critical_pressure_ratio: float
    laminar_pressure_ratio: float
    neutral_v: float
    overlap_fraction: float  # of full stroke
    leakage_fraction: float
    spool_time_constant_s: float
    full_stroke_v: float
    opening_exponent: float


def valve_params(config: ValveConfig, atmospheric_pressure_kpa: float) -> ValveParams:
    return ValveParams(
        supply_pressure_pa=(config.supply_pressure_kpa + atmospheric_pressure_kpa) * 1e3,
        fill_conductance_m3_s_pa=config.fill_conductance_dm3_per_s_bar * DM3_PER_S_BAR_TO_M3_PER_S_PA,
        exhaust_conductance_m3_s_pa=config.exhaust_conductance_dm3_per_s_bar * DM3_PER_S_BAR_TO_M3_PER_S_PA,
        critical_pressure_ratio=config.critical_pressure_ratio,
        laminar_pressure_ratio=config.laminar_pressure_ratio,
        neutral_v=config.neutral_v,
        overlap_fraction=config.overlap_v / config.full_stroke_v,
        leakage_fraction=config.leakage_fraction,
        spool_time_constant_s=config.spool_time_constant_s,
        full_stroke_v=config.full_stroke_v,
        opening_exponent=config.opening_exponent,
    )


@njit(cache=True)
def iso6358_mass_flow_kg_s(conductance_m3_s_pa, critical_ratio, laminar_ratio, p_up_pa, p_down_pa, t_up_k):
    """Mass flow from p_up to p_down (absolute) through an orifice of sonic conductance C.

    ISO 6358-1: choked, mdot = C rho0 p_up sqrt(T0/T), while p_down/p_up <= b; subsonic,
    times sqrt(1 - ((r - b)/(1 - b))^2). That law has an infinite slope at r = 1, which
    no real orifice has and no explicit integrator survives, so above `laminar_ratio`
    the flow falls linearly to zero (as in ISO 6358-2's laminar region). Flow reverses
    sign when p_down > p_up.
    """
    direction = 1.0
    if p_down_pa > p_up_pa:
        direction = -1.0
        p_up_pa, p_down_pa = p_down_pa, p_up_pa
    ratio = p_down_pa / p_up_pa
    if ratio <= critical_ratio:
        flow_function = 1.0
    elif ratio <= laminar_ratio:
        x = (ratio - critical_ratio) / (1.0 - critical_ratio)
        flow_function = math.sqrt(1.0 - x * x)
    else:
        x = (laminar_ratio - critical_ratio) / (1.0 - critical_ratio)
        flow_function = math.sqrt(1.0 - x * x) * (1.0 - ratio) / (1.0 - laminar_ratio)
    choked_flow = conductance_m3_s_pa * ANR_DENSITY_KG_M3 * p_up_pa * math.sqrt(ANR_TEMPERATURE_K / t_up_k)
    return direction * choked_flow * flow_function


@njit(cache=True)
def spool_command(params, valve_v):
    """Spool position demanded by a voltage: -1 (full exhaust) .. 0 (centred) .. +1 (full fill)."""
    position = (valve_v - params.neutral_v) / params.full_stroke_v
    return min(1.0, max(-1.0, position))


@njit(cache=True)
def port_openings(params, spool_position):
    """Fill and exhaust openings (0..1 of full) at a spool position, overlap and leakage included.

    The travel past the overlap, as a fraction of what is left of the stroke, is raised
    to `opening_exponent`: 1 is a linear flow characteristic; above 1 the flow gain
    falls at small openings, as with a spool whose metering edges open gradually.
    """
    span = 1.0 - params.overlap_fraction
    fill = max(0.0, spool_position - params.overlap_fraction) / span
    exhaust = max(0.0, -spool_position - params.overlap_fraction) / span
    if params.opening_exponent != 1.0:
        fill **= params.opening_exponent
        exhaust **= params.opening_exponent
    return fill + params.leakage_fraction, exhaust + params.leakage_fraction


# Inlined where it is called (numba IR): the sub-step loop then hoists its constant parts (the
# temperature's square root, the laminar branch's constants) and makes no call per sub-step.
@njit(cache=True, inline="always")
def net_mass_flow_kg_s(params, spool_position, chamber_pa, exhaust_pa, temperature_k):
    """Mass flow into the chamber: in from supply minus out to exhaust."""
    fill, exhaust = port_openings(params, spool_position)
    inflow = iso6358_mass_flow_kg_s(
        params.fill_conductance_m3_s_pa * fill,
        params.critical_pressure_ratio,
        params.laminar_pressure_ratio,
        params.supply_pressure_pa,
        chamber_pa,
        temperature_k,
    )
    outflow = iso6358_mass_flow_kg_s(
        params.exhaust_conductance_m3_s_pa * exhaust,
        params.critical_pressure_ratio,
        params.laminar_pressure_ratio,
        chamber_pa,
        exhaust_pa,
        temperature_k,
    )
    return inflow - outflow
