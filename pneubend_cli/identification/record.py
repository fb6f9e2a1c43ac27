"""What identification works on: a measured input (pressure) and output (angle), sample by sample.

A record comes from the pressure loop on a backend or from a CSV recorded elsewhere.
Samples of segment 0 are fitted; the others (the reversal curves, or the tail of a
CSV) are held out, to test the fitted model on data it never saw.
"""

from pathlib import Path
from typing import NamedTuple

import numpy as np

from pneubend_cli.csv_columns import read_numeric_columns
from pneubend_cli.errors import InputError
from pneubend_cli.identification.deadzones import SMOOTHING_TICKS, DeadZone, dead_zones_at
from pneubend_cli.identification.reversals import Turn, measured_reversals, reversal_indices
from pneubend_cli.signals import moving_average


class IdentificationRecord(NamedTuple):
    time_s: np.ndarray | None  # None for a CSV without a time column: samples taken as quasi-static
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

    def turns(self, min_swing_fraction: float) -> list[Turn]:
        """Reversals: the reference's where one exists, else the measured input's."""
        if self.pressure_ref_kpa is not None:
            return reversal_indices(self.pressure_ref_kpa)
        return input_reversals(self.pressure_kpa, min_swing_fraction)

    def dead_zones(self, threshold_deg: float, min_swing_fraction: float) -> list[DeadZone]:
        """One dead zone per reversal, within each run (a reset is no reversal)."""
        zones = []
        for run in self.runs():
            part = self._part(run)
            for zone in dead_zones_at(part.pressure_kpa, part.angle_deg, part.turns(min_swing_fraction), threshold_deg):
                zones.append(zone._replace(index=zone.index + run.start))
        return zones

    def _part(self, run: slice) -> "IdentificationRecord":
        def cut(values):
            return None if values is None else values[run]

        return IdentificationRecord(
            cut(self.time_s), cut(self.pressure_kpa), cut(self.angle_deg), cut(self.pressure_ref_kpa),
            cut(self.segment), np.zeros(1, dtype=np.int64),
        )  # fmt: skip


def input_reversals(pressure: np.ndarray, min_swing_fraction: float) -> list[Turn]:
    smoothed = moving_average(np.asarray(pressure, dtype=float), SMOOTHING_TICKS)
    swing = min_swing_fraction * float(np.ptp(smoothed))
    return measured_reversals(smoothed, swing) if swing > 0 else []


def read_identification_csv(
    path: Path,
    input_column: str,
    output_column: str,
    time_column: str | None,
    held_out_from: float | None,
    min_swing_fraction: float,
) -> IdentificationRecord:
    """A hysteretic input/output pair from a CSV, in its own units, checked before anything is written.

    `held_out_from` (in the time column's unit, or a 0-based row index without one) starts
    the held-out tail. The model family is the twin's: the input is a gauge pressure (>= 0,
    the loop closing at 0) and the output rises with it.
    """
    names = [input_column, output_column] + ([time_column] if time_column else [])
    if len(set(names)) < len(names):
        raise InputError(f"{path}: input, output and time must be different columns, got {', '.join(names)}")
    columns, _lines = read_numeric_columns(path, names, increasing=time_column, what="identification CSV")
    pressure, angle = columns[input_column], columns[output_column]
    time = columns[time_column] if time_column else None
    position = time if time is not None else np.arange(pressure.size, dtype=float)
    segment = np.zeros(pressure.size, dtype=int)
    if held_out_from is not None:
        segment[position >= held_out_from] = 1
        if not np.any(segment == 0):
            raise InputError(f"{path}: --held-out-from {held_out_from:g} leaves no data to fit")
    _check_fittable(path, input_column, output_column, pressure[segment == 0], angle[segment == 0], min_swing_fraction)
    return IdentificationRecord(time, pressure, angle, None, segment, np.zeros(1, dtype=np.int64))


def _check_fittable(path, input_column, output_column, pressure, angle, min_swing_fraction) -> None:
    span = float(np.ptp(pressure))
    if span <= 0:
        raise InputError(f"{path}: column {input_column!r} is constant; nothing to identify")
    if pressure.min() < -0.05 * span:
        raise InputError(
            f"{path}: column {input_column!r} goes down to {pressure.min():g}; the model's input is a gauge "
            "pressure, at least 0, its loop closing at 0"
        )
    if not input_reversals(pressure, min_swing_fraction):
        raise InputError(
            f"{path}: column {input_column!r} never turns back (no reversal of at least "
            f"{min_swing_fraction:.0%} of its range in the data to fit); a hysteresis loop needs the input "
            "to rise and fall"
        )
    if np.ptp(angle) <= 0:
        raise InputError(f"{path}: column {output_column!r} is constant; nothing to identify")
    if np.corrcoef(pressure, angle)[0, 1] <= 0:
        raise InputError(
            f"{path}: column {output_column!r} falls as {input_column!r} rises; the model's output rises with "
            "its input (negate one of them)"
        )
