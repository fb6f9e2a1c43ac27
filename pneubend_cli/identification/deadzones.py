"""Dead zones after input reversals: how far the input must travel back before the output moves.

After a reversal, the reversal input is the input's extreme between the neighbouring
reversals (never beyond them, however sparse the record); the dead zone ends at the first
sample where the output has moved `threshold` in the new direction from its own extreme
since the reversal (so a mechanical lag that carries the output on for a moment is not
counted as motion back). `up_to_down` follows a rising -> falling reversal, `down_to_up`
the opposite. The threshold is in the output's units; by default a fraction of the
output's range (`threshold_from_range`), so rescaling the data does not change the widths.

Noise is averaged by a centred moving average before extremes are taken, of a width
chosen from the sampling (`choose_smoothing`): a few percent of the shortest branch's
samples, and never so wide that it moves a reversal's extreme.
"""

from typing import NamedTuple

import numpy as np

from pneubend_cli.core.smoothing import moving_average
from pneubend_cli.identification.reversals import UP_TO_DOWN, Turn, reversal_indices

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


def measure_dead_zones(
    pressure_kpa: np.ndarray,
    angle_deg: np.ndarray,
    pressure_ref_kpa: np.ndarray,
    threshold_deg: float = 0.5,
    smoothing_samples: int = SMOOTHING_TICKS,
) -> list[DeadZone]:
    """One DeadZone per reversal of the clean reference `pressure_ref_kpa`."""
    turns = reversal_indices(np.asarray(pressure_ref_kpa, dtype=float))
    return dead_zones_at(pressure_kpa, angle_deg, turns, threshold_deg, smoothing_samples)


def dead_zones_at(
    input_values: np.ndarray,
    output_values: np.ndarray,
    turns: list[Turn],
    threshold: float,
    smoothing_samples: int,
    time_s: np.ndarray | None = None,
) -> list[DeadZone]:
    """One DeadZone per turn (index, direction), e.g. from `reversals.measured_reversals` when no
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
