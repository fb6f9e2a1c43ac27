"""Numeric columns of a CSV file, chosen by header name and checked line by line.

Every problem is an InputError naming the file, the line and the column: a file that
is not UTF-8 text (see text_files), an empty first line, a column named twice in the
header, a missing column, a row with more or fewer fields
than the header, an empty or non-numeric or non-finite cell, a column that must
increase and does not.
"""

import csv
import io
import math
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from pneubend_cli.core.errors import InputError
from pneubend_cli.core.number_text import number_problem
from pneubend_cli.core.text_files import read_text

if TYPE_CHECKING:
    import pandas as pd


def read_numeric_table(path: Path, what: str, text: str | None = None) -> "pd.DataFrame":
    """Every column of an all-numeric CSV (a saved log) as a frame; `nan` cells are kept, as a log may hold them.

    Parsed fast by pandas; if that finds anything amiss (a short or long row, a cell that
    is not a number), the text is read again line by line to report where. `text` is the
    file's text when the caller has it already (a decompressed log), else `path` is read.
    """
    import pandas as pd  # only the commands that read saved logs need it

    text = read_text(path, what) if text is None else text
    header = _next_row(csv.reader(io.StringIO(text, newline="")), path)
    if header is None:
        raise InputError(f"{path}: empty file; expected a header line")
    header = _checked_header(path, header)
    try:
        frame = pd.read_csv(io.StringIO(text))
    except (ValueError, pd.errors.ParserError, pd.errors.EmptyDataError):
        frame = None
    if frame is not None and not frame.empty:
        numeric = all(pd.api.types.is_numeric_dtype(dtype) and dtype is not np.dtype(bool) for dtype in frame.dtypes)
        if numeric and not frame.isna().to_numpy().any():
            return frame.astype(float)  # a column of whole numbers (direction, a zero increment) is still float64
    columns, _lines = read_numeric_columns(path, header, what=what, finite=False, text=text)
    return pd.DataFrame(columns)


def read_numeric_columns(
    path: Path,
    columns: list[str],
    increasing: str | None = None,
    what: str = "CSV",
    finite: bool = True,
    text: str | None = None,
) -> tuple[dict[str, np.ndarray], np.ndarray]:
    """The named columns as float arrays, and the file line number of each row (blank lines skipped).

    `increasing` names a column (time) that must rise strictly from row to row;
    `finite=False` lets `nan` and `inf` cells through; `text`, if given, is read instead of `path`.
    """
    reader = csv.reader(io.StringIO(read_text(path, what) if text is None else text, newline=""))
    header = _next_row(reader, path)
    if header is None:
        raise InputError(f"{path}: empty file; expected a header '{','.join(columns)}'")
    header = _checked_header(path, header, columns)
    missing = [c for c in columns if c not in header]
    if missing:
        raise InputError(f"{path}:1: missing column(s) {', '.join(missing)}; header is {','.join(header)}")
    positions = {name: header.index(name) for name in columns}
    values: dict[str, list[float]] = {name: [] for name in columns}
    lines = []
    while True:
        line_number = reader.line_num + 1  # where the row starts (a quoted cell may span lines)
        row = _next_row(reader, path)
        if row is None:
            break
        if not row or all(not cell.strip() for cell in row):
            continue
        if len(row) != len(header):
            problem = f"no value for {header[len(row)]}" if len(row) < len(header) else "an extra field"
            raise InputError(
                f"{path}:{line_number}: {problem}: {len(row)} field(s), the header has {len(header)} "
                f"({','.join(header)})"
            )
        for name, position in positions.items():
            value = _parse_number(path, line_number, row, position, name, finite)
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


def _next_row(reader, path: Path) -> list[str] | None:
    """The reader's next row, None at the end; what the csv module refuses (a cell over its 128 KiB limit, a
    quote left open at the end) is an InputError at the line it reached."""
    try:
        return next(reader, None)
    except csv.Error as exc:
        raise InputError(f"{path}:{reader.line_num}: not a CSV row the reader can take ({exc})") from None


def _checked_header(path: Path, header: list[str], expected: list[str] | None = None) -> list[str]:
    """The header's names, stripped; an InputError if the first line is empty or names a column twice."""
    header = [name.strip() for name in header]
    if not any(header):
        wanted = f" '{','.join(expected)}'" if expected else ""
        raise InputError(f"{path}:1: the first line is empty; expected the header{wanted} there")
    repeated = sorted({name for name in header if name and header.count(name) > 1})
    if repeated:
        raise InputError(
            f"{path}:1: column(s) {', '.join(repr(name) for name in repeated)} named more than once in the header "
            f"{','.join(header)}; each column needs its own name"
        )
    return header


def _parse_number(path: Path, line_number: int, row: list[str], column: int, name: str, finite: bool) -> float:
    problem = number_problem(row[column])
    if problem:
        raise InputError(f"{path}:{line_number}: {name}: {problem}")
    try:
        value = float(row[column])
    except ValueError:
        raise InputError(f"{path}:{line_number}: {name}={row[column]!r} is not a number") from None
    if finite and not math.isfinite(value):
        raise InputError(f"{path}:{line_number}: {name}={row[column]!r} is not finite")
    return value
