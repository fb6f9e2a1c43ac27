"""Numeric columns of a CSV file, chosen by header name and checked line by line.

Every problem is an InputError naming the file, the line and the column: a missing
column, an empty or non-numeric or non-finite cell, a column that must increase and
does not.
"""

import csv
import math
from pathlib import Path

import numpy as np

from pneubend_cli.errors import InputError


def read_numeric_columns(
    path: Path, columns: list[str], increasing: str | None = None, what: str = "CSV"
) -> tuple[dict[str, np.ndarray], np.ndarray]:
    """The named columns as float arrays, and the file line number of each row (blank lines skipped).

    `increasing` names a column (time) that must rise strictly from row to row.
    """
    try:
        handle = path.open(newline="")
    except OSError as exc:
        raise InputError(f"{path}: cannot read {what} ({exc.strerror})") from None
    with handle:
        reader = csv.reader(handle)
        header = next(reader, None)
        if header is None:
            raise InputError(f"{path}: empty file; expected a header '{','.join(columns)}'")
        header = [name.strip() for name in header]
        missing = [c for c in columns if c not in header]
        if missing:
            raise InputError(f"{path}:1: missing column(s) {', '.join(missing)}; header is {','.join(header)}")
        positions = {name: header.index(name) for name in columns}
        values: dict[str, list[float]] = {name: [] for name in columns}
        lines = []
        for line_number, row in enumerate(reader, start=2):
            if not row or all(not cell.strip() for cell in row):
                continue
            for name, position in positions.items():
                value = _parse_number(path, line_number, row, position, name)
                if name == increasing and values[name] and value <= values[name][-1]:
                    raise InputError(
                        f"{path}:{line_number}: {name}={value:g} is not after the previous {values[name][-1]:g}; "
                        f"{name} must increase"
                    )
                values[name].append(value)
            lines.append(line_number)
    if len(lines) < 2:
        raise InputError(f"{path}: needs at least two data rows, found {len(lines)}")
    return {name: np.asarray(v) for name, v in values.items()}, np.asarray(lines)


def _parse_number(path: Path, line_number: int, row: list[str], column: int, name: str) -> float:
    try:
        value = float(row[column])
    except IndexError:
        raise InputError(f"{path}:{line_number}: no value for {name}") from None
    except ValueError:
        raise InputError(f"{path}:{line_number}: {name}={row[column]!r} is not a number") from None
    if not math.isfinite(value):
        raise InputError(f"{path}:{line_number}: {name}={row[column]!r} is not finite")
    return value
