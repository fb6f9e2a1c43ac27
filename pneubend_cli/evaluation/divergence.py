"""Divergence (design reference §5): the one rule of every loop, on the values a tick logs.

A value is bad when it is not finite, or when a column in deg or kPa exceeds the bounds
of `limits` (orders of magnitude beyond what the actuator can do): `first_bad_value`, a
row's first bad value, compiled beside the twin's loop, which checks each tick's row by it
in a tally (the evaluation path). The logged loop checks each chunk of its log by it
(`first_bad_row`), so both stop at the same tick, naming the same quantity.
"""

import numpy as np

from pneubend_cli.backends.twin_ticks import first_bad_value
from pneubend_cli.core.compiled import njit
from pneubend_cli.core.errors import Diverged, Divergence
from pneubend_cli.core.limits import DIVERGED_ABS_DEG, DIVERGED_ABS_KPA


def column_bounds(columns: tuple[str, ...]) -> np.ndarray:
    """Each log column's bound, by its unit: deg (angles, not rates) and kPa; others need only be finite."""
    units = {"_deg": DIVERGED_ABS_DEG, "_kpa": DIVERGED_ABS_KPA}
    return np.array([units.get(column[column.rfind("_") :], np.inf) for column in columns])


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
    return Diverged(Divergence(tick, time_s, columns[column]), float(row[column]), float(bounds[column]))
