"""Reading the CSV tables the project takes in and writes, every problem an InputError at file, line and column.

Numeric columns chosen by header name (`read_numeric_columns`), a saved log's all-numeric table
(`read_numeric_table`), a command's typed table (`read_table`).
"""

import csv
import io
import math
import re
from collections.abc import Collection, Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from pneubend_cli.core.errors import InputError
from pneubend_cli.core.number_text import number_problem
from pneubend_cli.core.output_dirs import own_file
from pneubend_cli.core.text_files import read_text

if TYPE_CHECKING:
    import pandas as pd


def read_numeric_table(path: Path, what: str, text: str | None = None) -> "pd.DataFrame":
    """Every column of an all-numeric CSV (a saved log) as a frame, `nan` cells kept; parsed by pandas, and read
    again line by line to say where if anything is amiss. `text`: the file's text, if the caller has it."""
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


def read_table(
    path: Path,
    columns: Sequence[str] = (),
    *,
    numbers: Sequence[str] = (),
    texts: Sequence[str] = (),
    choices: Mapping[str, Collection[str]] | None = None,
    other_numbers: bool = False,
    allow_empty: bool = False,
) -> "pd.DataFrame":
    """A table a command wrote, with the named columns and at least one row (any with `allow_empty`), each cell
    what its column needs or an InputError at its line: `numbers` (and, with `other_numbers`, every column not
    named) numbers or empty for undefined; `texts` non-empty text (a reference named 1 stays "1"); `choices`
    text from their set; `columns` anything."""
    import pandas as pd

    choices = dict(choices or {})
    own_file(path.parent, path.name, "table")
    if not path.exists():
        raise InputError(f"{path}: not found")
    text = read_text(path, "table")
    as_text = [*texts, *choices]
    try:
        table = pd.read_csv(io.StringIO(text), dtype=dict.fromkeys(as_text, str), keep_default_na=False, na_values=[""])
    except (ValueError, pd.errors.ParserError, pd.errors.EmptyDataError) as exc:
        raise InputError(f"{path}: cannot read the table ({exc})") from None
    missing = [c for c in (*columns, *numbers, *as_text) if c not in table.columns]
    if missing:
        raise InputError(f"{path}: missing column(s) {', '.join(missing)}")
    if table.empty:
        if not allow_empty:
            raise InputError(f"{path}: no rows")
        return table
    named = {*columns, *as_text}
    for column in [c for c in table.columns if c in numbers or (other_numbers and c not in named)]:
        if not pd.api.types.is_numeric_dtype(table[column]) or pd.api.types.is_bool_dtype(table[column]):
            not_numbers = table[column].notna()  # every cell of a True/False column
            if not pd.api.types.is_bool_dtype(table[column]):
                not_numbers &= pd.to_numeric(table[column], errors="coerce").isna()
            row = int(np.flatnonzero(not_numbers.to_numpy())[0])
            raise InputError(f"{path}:{row + 2}: {column}={table[column].iloc[row]!r} is not a number")
    for column in as_text:
        empty = np.flatnonzero(table[column].isna().to_numpy())
        if empty.size:
            raise InputError(f"{path}:{int(empty[0]) + 2}: no {column} (an empty cell)")
    for column, allowed in choices.items():
        wrong = np.flatnonzero(~table[column].isin(list(allowed)))
        if wrong.size:
            row = int(wrong[0])
            raise InputError(
                f"{path}:{row + 2}: {column}={table[column].iloc[row]!r}; expected one of {', '.join(allowed)}"
            )
    return table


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
    text = read_text(path, what) if text is None else text
    reader = csv.reader(io.StringIO(text, newline=""))
    header = _next_row(reader, path)
    if header is None:
        raise InputError(f"{path}: empty file; expected a header '{','.join(columns)}'")
    header = _checked_header(path, header, columns)
    missing = [c for c in columns if c not in header]
    if missing:
        raise InputError(f"{path}:1: missing column(s) {', '.join(missing)}; header is {','.join(header)}")
    positions = {name: header.index(name) for name in columns}
    plain = _plain_columns(text, len(header), positions, increasing, finite)
    if plain is not None:
        return plain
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


# A table whose cells are all plain decimal numbers (as every CSV this package writes is, and most recorded
# ones): read at C speed, each value as float() reads it. Anything else is read line by line, to say where.
_PLAIN_TEXT = re.compile(r"[0-9eE.+\-, \t\r\n]*")
_LEADING_ZERO_CELL = re.compile(r"(?:^|,)[ \t]*[-+]?0[0-9]+[ \t]*(?:,|\r?$)", re.MULTILINE)


def _plain_columns(
    text: str, fields: int, positions: dict[str, int], increasing: str | None, finite: bool
) -> tuple[dict[str, np.ndarray], np.ndarray] | None:
    """`read_numeric_columns`' result for a table of plain numbers with no blank, short or long row and every
    check passed; None when the line-by-line reading must find what is wrong (or what it skips)."""
    body = text.partition("\n")[2]
    if not _PLAIN_TEXT.fullmatch(body) or text.count("\r") != text.count("\r\n") or _LEADING_ZERO_CELL.search(body):
        return None
    rows = body.count("\n") + (not body.endswith("\n"))
    if rows < 2:
        return None
    try:
        table = np.loadtxt(io.StringIO(body), delimiter=",", dtype=np.float64, ndmin=2)
    except ValueError:  # a row of blanks, an empty cell, a cell that is no number, a row of other length
        return None
    if table.shape != (rows, fields):  # loadtxt skips empty lines, which the reading line by line counts
        return None
    values = {name: table[:, position] for name, position in positions.items()}
    if finite and not all(np.isfinite(v).all() for v in values.values()):
        return None
    if increasing is not None and not (np.diff(values[increasing]) > 0).all():
        return None
    return {name: np.ascontiguousarray(v) for name, v in values.items()}, np.arange(2, rows + 2)


def _next_row(reader, path: Path) -> list[str] | None:
    """The reader's next row, None at the end; what the csv module refuses is an InputError at its line."""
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
