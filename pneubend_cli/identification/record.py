"""What identification works on: a measured input (pressure) and output (angle), sample by sample.

A record comes from the pressure loop on a backend or from a CSV recorded elsewhere.
Samples of segment 0 are fitted; the others (the reversal curves, or the tail of a
CSV) are held out, to test the fitted model on data it never saw.
"""

from pathlib import Path
from typing import NamedTuple

import numpy as np

from pneubend_cli.core.csv_columns import read_numeric_columns
from pneubend_cli.core.errors import InputError
from pneubend_cli.core.limits import FIGURE_MAX_ABS
from pneubend_cli.core.smoothing import moving_average
from pneubend_cli.identification.deadzones import (
    DeadZone,
    Turn,
    choose_smoothing,
    dead_zones_at,
    measured_reversals,
    reversal_indices,
)

# Seconds per unit of a CSV's time column.
TIME_UNITS_S = {"s": 1.0, "ms": 1e-3, "us": 1e-6}
# What a CSV's input and output may be: no value beyond what a saved table can be drawn with again, no range
# below where the fits' errors lose their digits (the twin and GPI families were off by tens of percent on
# a loop scaled to a range of 1e-12; the families' errors rounded to 0 at 1e-300).
MAX_ABS_VALUE = FIGURE_MAX_ABS
MIN_RANGE = 1e-9


class IdentificationRecord(NamedTuple):
    time_s: np.ndarray | None  # None for a CSV without a time column: samples taken as quasi-static (sample index)
    pressure_kpa: np.ndarray  # measured input
    angle_deg: np.ndarray  # measured output
    pressure_ref_kpa: np.ndarray | None  # the waveform asked for, when there was one
    segment: np.ndarray  # 0: fitted; 1, 2, ...: held out
    run_starts: np.ndarray  # first sample of each run; a backend is reset (vented, at rest) before each

    @property
    def held_out(self) -> np.ndarray:
        return self.segment > 0

    def runs(self) -> list[slice]:
        bounds = [*self.run_starts.tolist(), self.pressure_kpa.size]
        return [slice(start, stop) for start, stop in zip(bounds[:-1], bounds[1:])]

    def smoothed_pressure_kpa(self, smoothing_samples: int) -> np.ndarray:
        """The input's moving average within each run: a window across a reset would blend the run before
        into the first samples of the next, and start the model there away from rest."""
        pressure = np.asarray(self.pressure_kpa, dtype=float)
        return np.concatenate([moving_average(pressure[run], smoothing_samples) for run in self.runs()])

    def turns(self, min_swing_fraction: float) -> list[Turn]:
        """Reversals: the reference's where one exists, else the measured input's."""
        if self.pressure_ref_kpa is not None:
            return reversal_indices(self.pressure_ref_kpa)
        return input_reversals(self.pressure_kpa, min_swing_fraction)

    def smoothing(self, min_swing_fraction: float, limit: int) -> int:
        """The moving-average width the analysis may use: `choose_smoothing` in each run, the narrowest."""
        widths = [
            choose_smoothing(part.pressure_kpa, part.angle_deg, part.turns(min_swing_fraction), limit)
            for part in map(self._part, self.runs())
        ]
        return min(widths)

    def dead_zones(self, threshold: float, min_swing_fraction: float, smoothing_samples: int) -> list[DeadZone]:
        """One dead zone per reversal, within each run (a reset is no reversal)."""
        zones = []
        for run in self.runs():
            part = self._part(run)
            turns = part.turns(min_swing_fraction)
            zones_of_run = dead_zones_at(
                part.pressure_kpa, part.angle_deg, turns, threshold, smoothing_samples, part.time_s
            )
            for zone in zones_of_run:
                zones.append(zone._replace(index=zone.index + run.start))
        return zones

    def _part(self, run: slice) -> "IdentificationRecord":
        """The samples of one run, as a record of its own."""
        samples = (None if values is None else values[run] for values in self[:-1])  # all but run_starts
        return IdentificationRecord(*samples, np.zeros(1, dtype=np.int64))


def input_reversals(values: np.ndarray, min_swing_fraction: float) -> list[Turn]:
    """Turning points of the raw input: the swing rule alone rejects noise, so no smoothing moves them."""
    values = np.asarray(values, dtype=float)
    swing = min_swing_fraction * float(np.ptp(values))
    return measured_reversals(values, swing) if swing > 0 else []


def read_identification_csv(
    path: Path,
    input_column: str,
    output_column: str,
    time_column: str | None,
    held_out_from: float | None,
    min_swing_fraction: float,
    time_unit: str = "s",
) -> IdentificationRecord:
    """A hysteretic input/output pair from a CSV, in its own units, checked before anything is written.

    The time column is in `time_unit` (s, ms or us) and converted to seconds; without one
    the samples are taken by index (quasi-static, no dynamics). `held_out_from` (in the
    time column's unit, or a 0-based row index without one) starts the held-out tail; it
    must leave samples both to fit and to hold out.
    """
    names = [input_column, output_column] + ([time_column] if time_column else [])
    if len(set(names)) < len(names):
        raise InputError(f"{path}: input, output and time must be different columns, got {', '.join(names)}")
    if time_unit not in TIME_UNITS_S:
        raise InputError(f"--time-unit {time_unit!r}: expected one of {', '.join(TIME_UNITS_S)}")
    columns, lines = read_numeric_columns(path, names, increasing=time_column, what="identification CSV")
    for name in (input_column, output_column):
        beyond = np.flatnonzero(np.abs(columns[name]) > MAX_ABS_VALUE)
        if beyond.size:
            raise InputError(
                f"{path}:{lines[beyond[0]]}: {name}={float(columns[name][beyond[0]])!r} is beyond {MAX_ABS_VALUE:g} in "
                "magnitude, past what the fits (which square the values) and the figures hold; give the column "
                "in a larger unit"
            )
    pressure, angle = columns[input_column], columns[output_column]
    position = columns[time_column] if time_column else np.arange(pressure.size, dtype=float)
    time = position * TIME_UNITS_S[time_unit] if time_column else None
    segment = np.zeros(pressure.size, dtype=int)
    if held_out_from is not None:
        where = f"{time_column} ({time_unit})" if time_column else "the 0-based row index"
        if not np.isfinite(held_out_from):
            raise InputError(f"--held-out-from {held_out_from}: expected a finite number in {where}")
        segment[position >= held_out_from] = 1
        if not np.any(segment == 0):
            raise InputError(
                f"{path}: --held-out-from {held_out_from:g} leaves no data to fit ({where} starts at {position[0]:g})"
            )
        if not np.any(segment == 1):
            raise InputError(
                f"{path}: --held-out-from {held_out_from:g} holds nothing out ({where} ends at {position[-1]:g})"
            )
    check_fittable(path, input_column, output_column, pressure[segment == 0], angle[segment == 0], min_swing_fraction)
    if held_out_from is None:
        reversals = len(input_reversals(pressure, min_swing_fraction))
        if reversals < 2:  # the families are then compared by cross-validation over branches
            raise InputError(
                f"{path}: column {input_column!r} turns back {reversals} time(s); choosing a family by "
                "cross-validation needs at least two reversals (three branches), or give --held-out-from"
            )
    return IdentificationRecord(time, pressure, angle, None, segment, np.zeros(1, dtype=np.int64))


def check_fittable(path, input_column, output_column, values_in, values_out, min_swing_fraction) -> None:
    """What every family needs: an input that varies and turns back, an output that varies, both by more
    than the resolution the fits work at."""
    for name, values in ((input_column, values_in), (output_column, values_out)):
        span = float(np.ptp(values))
        if span <= 0:
            raise InputError(f"{path}: column {name!r} is constant; nothing to identify")
        if span < MIN_RANGE:
            raise InputError(
                f"{path}: column {name!r} spans {span:g}, below the resolution of {MIN_RANGE:g} the fits work at "
                "(their errors would round to zero); give the column in a smaller unit"
            )
    if not input_reversals(values_in, min_swing_fraction):
        raise InputError(
            f"{path}: column {input_column!r} never turns back (no reversal of at least "
            f"{min_swing_fraction:.0%} of its range in the data to fit); a hysteresis loop needs the input "
            "to rise and fall"
        )


def twin_misfit(input_name: str, output_name: str, values_in: np.ndarray, values_out: np.ndarray) -> str | None:
    """Why the twin's family cannot describe this pair (its input is a gauge pressure, at least 0,
    its loop closing at 0, its output rising with it), or None if it can."""
    span = float(np.ptp(values_in))
    if values_in.min() < -0.05 * span:
        return (
            f"column {input_name!r} goes down to {values_in.min():g}; the twin's input is a gauge pressure, "
            "at least 0, its loop closing at 0"
        )
    if np.corrcoef(values_in, values_out)[0, 1] <= 0:
        return f"column {output_name!r} falls as {input_name!r} rises; the twin's output rises with its input"
    return None
