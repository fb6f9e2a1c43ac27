"""Dead zones after pressure reversals: how far the pressure must travel back before the angle moves.

After a reversal of the pressure reference, the reversal pressure is the measured
pressure's extreme near it; the dead zone ends at the first sample where the angle has
moved `threshold_deg` in the new direction from its own extreme since the reversal
(so the mechanical lag that carries the angle on for a moment is not counted as motion
back). `up_to_down` follows a pressurising -> depressurising reversal, `down_to_up`
the opposite.
"""

from typing import NamedTuple

import numpy as np

UP_TO_DOWN = "up_to_down"
DOWN_TO_UP = "down_to_up"

# Pressure noise is averaged over this many samples before extremes are taken.
SMOOTHING_TICKS = 11


class DeadZone(NamedTuple):
    direction: str
    angle_deg: float  # at the reversal
    pressure_kpa: float  # at the reversal
    width_kpa: float  # NaN if the angle never moved before the next reversal
    index: int  # sample of the reversal


def reversal_indices(pressure_ref_kpa: np.ndarray) -> list[tuple[int, str]]:
    """Indices where the reference turns: a maximum is `up_to_down`, a minimum `down_to_up`.

    Holds (flat stretches) between ramps are skipped; the start of the waveform is not a reversal.
    """
    slope = np.sign(np.diff(pressure_ref_kpa))
    moving = np.flatnonzero(slope)
    turns = []
    for previous, current in zip(moving[:-1], moving[1:]):
        if slope[previous] != slope[current]:
            turns.append((int(current), UP_TO_DOWN if slope[previous] > 0 else DOWN_TO_UP))
    return turns


def measure_dead_zones(
    pressure_kpa: np.ndarray,
    angle_deg: np.ndarray,
    pressure_ref_kpa: np.ndarray,
    threshold_deg: float = 0.5,
    search_ticks: int = 100,
) -> list[DeadZone]:
    """One DeadZone per reversal of `pressure_ref_kpa`; `search_ticks` bounds where the measured
    pressure's extreme is sought around the reference's."""
    if threshold_deg <= 0:
        raise ValueError("threshold_deg must be positive")
    pressure = _moving_average(np.asarray(pressure_kpa, dtype=float), SMOOTHING_TICKS)
    angle = np.asarray(angle_deg, dtype=float)
    turns = reversal_indices(np.asarray(pressure_ref_kpa, dtype=float))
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


def _moving_average(values: np.ndarray, width: int) -> np.ndarray:
    if width < 2 or values.size < width:
        return values
    padded = np.pad(values, (width // 2, width - 1 - width // 2), mode="edge")
    return np.convolve(padded, np.ones(width) / width, mode="valid")
