"""The column names of an identification's tables (log.csv, fit.csv, deadzones.csv).

A backend's identification names them as its pressure loop logs them (`t_s`,
`pressure_kpa`, `angle_deg`, ...); a CSV's uses its own names and units ("time [ms]",
"voltage [V]", "stroke [mm]", "model stroke [mm]", "width [V]"), its time in its own
unit. The analysis and the figures work on the backend's names (the roles, whatever the
units): `to_files` renames a table for its file, `from_files` reads one back, so every
reader (the figures, `plot`, the API) takes either.
"""

from typing import NamedTuple

import pandas as pd

from pneubend_cli.core.errors import InputError
from pneubend_cli.identification.families import Signals
from pneubend_cli.identification.record import TIME_UNITS_S

SEGMENT, DIRECTION = "segment", "direction"  # the same in every table
_ROLES = ("time", "input", "output", "model", "width", "rate")


class TableColumns(NamedTuple):
    """The header of each quantity in the tables, and the unit of the time column's values."""

    time: str = "t_s"
    input: str = "pressure_kpa"
    output: str = "angle_deg"
    model: str = "model_deg"  # the chosen family's prediction (fit.csv)
    width: str = "width_kpa"  # a dead zone's width, in the input's unit (deadzones.csv)
    rate: str = "rate_kpa_s"  # the input's rate into a reversal, per second (deadzones.csv)
    family_format: str = "model_{family}"  # each family's prediction (fit.csv)
    time_unit: str = "s"  # of the time column's values: s, ms, us, or "sample" (a row index)

    def family(self, name: str) -> str:
        return self.family_format.format(family=name)

    def to_files(self, table: pd.DataFrame) -> pd.DataFrame:
        """`table` (in the backend's names, its time in s) with these headers and this time unit."""
        roles = {getattr(BACKEND_COLUMNS, role): getattr(self, role) for role in _ROLES}
        prefix = BACKEND_COLUMNS.family("")
        renames = {
            name: roles[name] if name in roles else self.family(name.removeprefix(prefix))
            for name in table.columns
            if name in roles or name.startswith(prefix)
        }
        renamed = table.rename(columns=renames)
        if self.time in renamed.columns and TIME_UNITS_S.get(self.time_unit, 1.0) != 1.0:
            in_unit = renamed[self.time].to_numpy(dtype=float) / TIME_UNITS_S[self.time_unit]
            # To the 15 digits a float always keeps: the CSV's own times, not 4020.0000000000005 ms for 4020.
            renamed[self.time] = [float(f"{value:.15g}") for value in in_unit]
        return renamed

    def from_files(self, table: pd.DataFrame) -> pd.DataFrame:
        """A table read from its file, in the backend's names and its time in s (the inverse of `to_files`)."""
        roles = {getattr(self, role): getattr(BACKEND_COLUMNS, role) for role in _ROLES}
        before, _, after = self.family_format.partition("{family}")
        renames = {}
        for header in table.columns:
            if header in roles:
                renames[header] = roles[header]
            elif header.startswith(before) and header.endswith(after) and len(header) > len(before) + len(after):
                renames[header] = BACKEND_COLUMNS.family(header[len(before) : len(header) - len(after)])
        back = table.rename(columns=renames)
        if BACKEND_COLUMNS.time in back.columns and self.time_unit in TIME_UNITS_S:
            back[BACKEND_COLUMNS.time] = back[BACKEND_COLUMNS.time] * TIME_UNITS_S[self.time_unit]
        return back

    def units(self, signals: Signals) -> dict[str, str]:
        """Each header's unit (for a result's `units`); a quantity without a unit is left out."""
        time_unit = None if self.time_unit == "sample" else self.time_unit
        rate_unit = f"{signals.input_unit}/s" if signals.input_unit else "1/s"
        units = {self.time: time_unit, self.input: signals.input_unit, self.output: signals.output_unit,
                 self.model: signals.output_unit, self.width: signals.input_unit, self.rate: rate_unit}  # fmt: skip
        return {header: unit for header, unit in units.items() if unit}


BACKEND_COLUMNS = TableColumns()


def csv_columns(signals: Signals, time_name: str | None, time_unit: str) -> TableColumns:
    """The tables' headers for a CSV's pair ("voltage [V]"), its time column ("time [ms]", or "sample"
    without one); refused, before anything is written, when two of them would be one header."""
    output = _label(signals.output_name, signals.output_unit)
    unit = f" [{signals.output_unit}]" if signals.output_unit else ""
    columns = TableColumns(
        time=_label(time_name, time_unit) if time_name else "sample",
        input=_label(signals.input_name, signals.input_unit),
        output=output,
        model=f"model {output}",
        width=_label("width", signals.input_unit),
        rate=_label("rate", f"{signals.input_unit}/s" if signals.input_unit else "1/s"),
        family_format="model_{family}" + unit,
        time_unit=time_unit if time_name else "sample",
    )
    headers = [getattr(columns, role) for role in _ROLES] + [SEGMENT, DIRECTION]
    twice = sorted({header for header in headers if headers.count(header) > 1})
    if twice:
        raise InputError(
            f"columns {signals.input_name!r}, {signals.output_name!r}"
            f"{f', {time_name!r}' if time_name else ''}: the identification tables would name two columns "
            f"{', '.join(map(repr, twice))}; rename one"
        )
    return columns


def _label(name: str, unit: str | None) -> str:
    return f"{name} [{unit}]" if unit else name
