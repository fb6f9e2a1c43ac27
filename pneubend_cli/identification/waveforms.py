"""Pressure reference waveforms for identification: triangles through given turning points.

A waveform is a list of turning pressures joined by ramps at a constant rate, sampled
at the control rate, starting at rest (0 kPa).
"""

import numpy as np


def ramps_through(turning_points_kpa: list[float], rate_kpa_s: float, dt_s: float, hold_s: float = 0.0) -> np.ndarray:
    """Pressure reference from 0 kPa through each turning point in turn at `rate_kpa_s`,
    holding `hold_s` at each turning point."""
    if rate_kpa_s <= 0:
        raise ValueError("rate_kpa_s must be positive")
    pieces = [np.zeros(1)]
    current = 0.0
    hold_ticks = int(round(hold_s / dt_s))
    for target in turning_points_kpa:
        ticks = max(1, int(round(abs(target - current) / rate_kpa_s / dt_s)))
        pieces.append(np.linspace(current, target, ticks + 1)[1:])
        pieces.append(np.full(hold_ticks, target))
        current = target
    return np.concatenate(pieces)


def triangle_cycles(max_pressure_kpa: float, cycles: int, rate_kpa_s: float, dt_s: float) -> np.ndarray:
    """The paper's single slow triangular sweep over the full range, repeated `cycles` times."""
    return ramps_through([max_pressure_kpa, 0.0] * cycles, rate_kpa_s, dt_s)
