"""Where a pressure signal turns back: reversals of a clean reference, turning points of a measured signal.

A maximum is an `up_to_down` reversal (pressurising -> depressurising), a minimum a
`down_to_up` one. Between reversals the signal is on a loading (rising) or an unloading
(falling) branch of its hysteresis loop.
"""

import numpy as np

UP_TO_DOWN = "up_to_down"
DOWN_TO_UP = "down_to_up"

Turn = tuple[int, str]  # (sample index, direction)


def reversal_indices(pressure_ref_kpa: np.ndarray) -> list[Turn]:
    """Indices where a noise-free reference turns.

    Holds (flat stretches) between ramps are skipped; the start of the waveform is not a reversal.
    """
    slope = np.sign(np.diff(pressure_ref_kpa))
    moving = np.flatnonzero(slope)
    turns = []
    for previous, current in zip(moving[:-1], moving[1:]):
        if slope[previous] != slope[current]:
            turns.append((int(current), UP_TO_DOWN if slope[previous] > 0 else DOWN_TO_UP))
    return turns


def measured_reversals(values: np.ndarray, min_swing: float) -> list[Turn]:
    """Turning points of a measured signal: an extreme counts once the signal has come `min_swing`
    back from it, so noise on a ramp or a hold is not taken for a reversal. The start is not one."""
    if min_swing <= 0:
        raise ValueError("min_swing must be positive")
    values = np.asarray(values, dtype=float)
    turns: list[Turn] = []
    direction = 0  # +1 rising, -1 falling, 0 not known yet
    high = low = 0  # running extremes since the last turn
    for k in range(1, values.size):
        v = values[k]
        if v > values[high]:
            high = k
        if v < values[low]:
            low = k
        if direction >= 0 and values[high] - v >= min_swing:
            if direction > 0:
                turns.append((high, UP_TO_DOWN))
            direction, low = -1, k
        elif direction <= 0 and v - values[low] >= min_swing:
            if direction < 0:
                turns.append((low, DOWN_TO_UP))
            direction, high = 1, k
    return turns


def branch_signs(samples: int, turns: list[Turn]) -> np.ndarray:
    """+1 on loading (rising) branches, -1 on unloading ones, sample by sample."""
    signs = np.ones(samples)
    if turns and turns[0][1] == DOWN_TO_UP:
        signs[:] = -1.0
    for index, direction in turns:
        signs[index + 1 :] = -1.0 if direction == UP_TO_DOWN else 1.0
    return signs
