"""Where the input turns back, and the dead zones after its reversals: how far it must travel back before
the output moves.

A maximum is an `up_to_down` reversal (pressurising -> depressurising), a minimum a
`down_to_up` one. A dead zone ends where the output has moved `threshold` back from its
own extreme since the reversal, so a mechanical lag that carries the output on for a
moment is not counted as motion back. docs/identification.md says it whole.
"""

from typing import NamedTuple

import numpy as np

from pneubend_cli.core.smoothing import moving_average

UP_TO_DOWN = "up_to_down"
DOWN_TO_UP = "down_to_up"

Turn = tuple[int, str]  # (sample index, direction)
# The widest automatic smoothing, and the share of the shortest branch's samples it may span.
MAX_AUTO_SMOOTHING = 11
BRANCH_SHARE = 1 / 8
# Smoothing that changes a reversal's extreme (input or output) by more than this fraction
# of the signal's range would move the reversal: a narrower width is taken.
REVERSAL_TOLERANCE = 0.01
# The probe's 500 Hz loop: its dead zones are measured with this fixed width.
SMOOTHING_TICKS = 11

DEAD_ZONE_COLUMNS = ("direction", "angle_deg", "pressure_kpa", "width_kpa", "rate_kpa_s")


class DeadZone(NamedTuple):
    direction: str
    angle_deg: float  # output at the reversal
    pressure_kpa: float  # input at the reversal
    width_kpa: float  # NaN if the output never moved before the next reversal
    rate_kpa_s: float  # mean input rate of the sweep into the reversal; NaN without a time column
    index: int  # sample of the reversal


def threshold_from_range(output_values: np.ndarray, fraction: float) -> float:
    """The dead-zone threshold in output units: `fraction` of the output's range."""
    return fraction * float(np.ptp(output_values))


def choose_smoothing(
    input_values: np.ndarray, output_values: np.ndarray, turns: list[Turn], limit: int = MAX_AUTO_SMOOTHING
) -> int:
    """The widest odd moving-average width (at most `limit`, at most BRANCH_SHARE of the shortest
    branch) that leaves every reversal's input and output extreme within REVERSAL_TOLERANCE of
    the signal's range of the raw one; 1 (none) if no width does."""
    bounds = [0, *(index for index, _ in turns), input_values.size]
    shortest = min(np.diff(bounds)) if len(bounds) > 1 else input_values.size
    width = min(limit, int(shortest * BRANCH_SHARE))
    width -= 1 - width % 2  # odd
    while width > 1 and not _keeps_reversals(input_values, output_values, turns, width):
        width -= 2
    return max(width, 1)


def _keeps_reversals(input_values, output_values, turns, width) -> bool:
    for values in (input_values, output_values):
        smoothed = moving_average(np.asarray(values, dtype=float), width)
        tolerance = REVERSAL_TOLERANCE * float(np.ptp(values))
        for window, sign in _windows(turns, values.size):
            if abs(np.max(sign * values[window]) - np.max(sign * smoothed[window])) > tolerance:
                return False
    return True


def _windows(turns: list[Turn], samples: int):
    """For each turn: the samples between its neighbouring turns, and +1 at a maximum, -1 at a minimum."""
    bounds = [0, *(index for index, _ in turns), samples]
    for k, (_, direction) in enumerate(turns):
        yield slice(bounds[k], bounds[k + 2]), 1.0 if direction == UP_TO_DOWN else -1.0


def dead_zones_at(
    input_values: np.ndarray,
    output_values: np.ndarray,
    turns: list[Turn],
    threshold: float,
    smoothing_samples: int,
    time_s: np.ndarray | None = None,
) -> list[DeadZone]:
    """One DeadZone per turn (index, direction), e.g. from `measured_reversals` when no
    clean reference exists; the reversal's extreme is sought between its neighbouring turns. Its rate is
    the input's mean rate from the extreme before (or the first sample) to this one, over `time_s`."""
    if not threshold > 0:
        raise ValueError("the dead-zone threshold must be positive")
    pressure = moving_average(np.asarray(input_values, dtype=float), smoothing_samples)
    angle = moving_average(np.asarray(output_values, dtype=float), smoothing_samples)
    ends = [index for index, _ in turns[1:]] + [len(pressure)]
    zones = []
    before = 0
    for ((_, direction), end), (window, sign) in zip(zip(turns, ends), _windows(turns, len(pressure))):
        extreme = window.start + int(np.argmax(sign * pressure[window]))
        after = angle[extreme : max(end, extreme + 1)]
        travelled = np.maximum.accumulate(sign * after) - sign * after  # motion back from the extreme
        moved = np.flatnonzero(travelled >= threshold)
        width = abs(pressure[extreme] - pressure[extreme + moved[0]]) if moved.size else float("nan")
        rate = _mean_rate(pressure, time_s, before, extreme)
        zones.append(DeadZone(direction, float(angle[extreme]), float(pressure[extreme]), float(width), rate, extreme))
        before = extreme
    return zones


def _mean_rate(values: np.ndarray, time_s: np.ndarray | None, start: int, stop: int) -> float:
    """|values[stop] - values[start]| per second between the two samples; NaN without times or time between."""
    if time_s is None or not time_s[stop] > time_s[start]:
        return float("nan")
    return float(abs(values[stop] - values[start]) / (time_s[stop] - time_s[start]))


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
