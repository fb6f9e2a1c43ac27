"""Dead zones after pressure reversals: how far the pressure must travel back before the angle moves.

After a reversal, the reversal pressure is the measured pressure's extreme near it; the
dead zone ends at the first sample where the angle has moved `threshold_deg` in the new
direction from its own extreme since the reversal (so the mechanical lag that carries the
angle on for a moment is not counted as motion back). `up_to_down` follows a
pressurising -> depressurising reversal, `down_to_up` the opposite.
"""

from typing import NamedTuple

import numpy as np

from pneubend_cli.identification.reversals import UP_TO_DOWN, Turn, reversal_indices
from pneubend_cli.signals import moving_average

# Pressure and angle noise are averaged over this many samples before extremes are taken.
SMOOTHING_TICKS = 11

DEAD_ZONE_COLUMNS = ("direction", "angle_deg", "pressure_kpa", "width_kpa")


class DeadZone(NamedTuple):
    direction: str
    angle_deg: float  # at the reversal
    pressure_kpa: float  # at the reversal
    width_kpa: float  # NaN if the angle never moved before the next reversal
    index: int  # sample of the reversal


def measure_dead_zones(
    pressure_kpa: np.ndarray,
    angle_deg: np.ndarray,
    pressure_ref_kpa: np.ndarray,
    threshold_deg: float = 0.5,
    search_ticks: int = 100,
) -> list[DeadZone]:
    """One DeadZone per reversal of `pressure_ref_kpa`; `search_ticks` bounds where the measured
    pressure's extreme is sought around the reference's."""
    turns = reversal_indices(np.asarray(pressure_ref_kpa, dtype=float))
    return dead_zones_at(pressure_kpa, angle_deg, turns, threshold_deg, search_ticks)


def dead_zones_at(
    pressure_kpa: np.ndarray,
    angle_deg: np.ndarray,
    turns: list[Turn],
    threshold_deg: float = 0.5,
    search_ticks: int = 100,
) -> list[DeadZone]:
    """One DeadZone per turn (index, direction), e.g. from `reversals.measured_reversals` when no
    clean reference exists."""
    if threshold_deg <= 0:
        raise ValueError("threshold_deg must be positive")
    pressure = moving_average(np.asarray(pressure_kpa, dtype=float), SMOOTHING_TICKS)
    angle = moving_average(np.asarray(angle_deg, dtype=float), SMOOTHING_TICKS)
    ends = [index for index, _ in turns[1:]] + [len(pressure)]
    zones = []
    for (turn, direction), end in zip(turns, ends):
        sign = 1.0 if direction == UP_TO_DOWN else -1.0  # +1: pressure was rising, angle will fall
        window = slice(max(0, turn - search_ticks), min(end, turn + search_ticks))
        extreme = window.start + int(np.argmax(sign * pressure[window]))
        after = angle[extreme:end]
        travelled = np.maximum.accumulate(sign * after) - sign * after  # motion back from the extreme
        moved = np.flatnonzero(travelled >= threshold_deg)
        width = abs(pressure[extreme] - pressure[extreme + moved[0]]) if moved.size else float("nan")
        zones.append(DeadZone(direction, float(angle[extreme]), float(pressure[extreme]), float(width), extreme))
    return zones
