"""Divergence (design reference §5): the one rule of every loop, on the values a tick logs.

A value is bad when it is not finite, or when a column in deg or kPa exceeds the bounds
of `limits` (orders of magnitude beyond what the actuator can do). The logged loop checks
each chunk of its log (`first_bad_row`), the evaluation kernel each tick's row of the
same columns (`first_bad_value`, inlined), so both stop at the same tick, naming the same
quantity.
"""

import math

import numpy as np

from pneubend_cli.core.compiled import njit
from pneubend_cli.core.errors import Diverged
from pneubend_cli.core.limits import DIVERGED_ABS_DEG, DIVERGED_ABS_KPA


def column_bounds(columns: tuple[str, ...]) -> np.ndarray:
    """Each log column's bound, by its unit: deg (angles, not rates) and kPa; others need only be finite."""
    units = {"_deg": DIVERGED_ABS_DEG, "_kpa": DIVERGED_ABS_KPA}
    return np.array([units.get(column[column.rfind("_") :], np.inf) for column in columns])


@njit(cache=True, inline="always")
def first_bad_value(row, bounds):
    """Index of the first value of `row` that is not finite or exceeds its bound in `bounds`, or -1."""
    for j in range(row.size):
        if not math.isfinite(row[j]) or abs(row[j]) > bounds[j]:
            return j
    return -1


@njit(cache=True, nogil=True)
def first_bad_row(rows, bounds):
    """(row, column) of the first bad value of the first row holding one, or (-1, -1)."""
    for i in range(rows.shape[0]):
        j = first_bad_value(rows[i], bounds)
        if j >= 0:
            return i, j
    return -1, -1


def diverged(columns: tuple[str, ...], bounds: np.ndarray, row: np.ndarray, column: int, tick: int) -> Diverged:
    """The error for the bad value in `column` of the log `row` of `tick`."""
    time_s = float(row[columns.index("t_s")]) if "t_s" in columns else float("nan")
    return Diverged(tick, time_s, columns[column], float(row[column]), float(bounds[column]))
