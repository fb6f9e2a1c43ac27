"""Divergence: a chunk of a loop's log checked, vectorised, for values that left physics.

A value is bad when it is not finite, or when a column in deg or kPa exceeds the bounds
of `limits` (orders of magnitude beyond what the actuator can do). One pass of numpy
over the chunk's rows: microseconds against the milliseconds a chunk takes to compute.
"""

import numpy as np

from pneubend_cli.core.errors import Diverged
from pneubend_cli.core.limits import DIVERGED_ABS_DEG, DIVERGED_ABS_KPA


class DivergenceCheck:
    def __init__(self, columns: tuple[str, ...]):
        self.columns = columns
        self.bounds = np.array([_bound(name) for name in columns])

    def first_bad_row(self, rows: np.ndarray) -> int | None:
        """Index of the first row holding a bad value, or None."""
        bad = self._bad(rows)
        if not bad.any():
            return None
        return int(np.argmax(bad.any(axis=1)))

    def diverged(self, row: np.ndarray, tick: int) -> Diverged:
        """The error for a bad `row` at `tick`: the first bad column names the quantity."""
        column = int(np.argmax(self._bad(row)))
        time_s = float(row[self.columns.index("t_s")]) if "t_s" in self.columns else float("nan")
        return Diverged(tick, time_s, self.columns[column], float(row[column]), float(self.bounds[column]))

    def _bad(self, values: np.ndarray) -> np.ndarray:
        return ~np.isfinite(values) | (np.abs(values) > self.bounds)


def _bound(column: str) -> float:
    """The bound of a log column, by its unit: deg (angles, not rates) and kPa; others need only be finite."""
    if column.endswith("_deg"):
        return DIVERGED_ABS_DEG
    if column.endswith("_kpa"):
        return DIVERGED_ABS_KPA
    return np.inf
