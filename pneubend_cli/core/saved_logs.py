"""A saved log in any of its formats (`LOG_FILES`), and the one function that reads it back (`read_log`).

Every value reads back as the loop computed it. A CSV log is checked line by line as any numeric table
(`csv_columns`); a Parquet log must hold float64 columns. For figures of a long log, `max_points` gives its
min/max envelope: bins of k rows, each two points at the bin's first time (the minimum and the maximum of
each column), read in chunks of whole bins so the memory stays that of a chunk.
"""

import gzip
import zlib
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq

from pneubend_cli.core.csv_columns import read_numeric_table
from pneubend_cli.core.errors import InputError
from pneubend_cli.core.log_formats import LOG_FILES
from pneubend_cli.core.text_files import decode_utf8, regular_file_size


def log_file(directory: Path) -> Path:
    """The log file of a run directory, in whichever format it was written; an InputError if there is none."""
    found = [directory / name for name in LOG_FILES.values() if (directory / name).is_file()]
    if not found:
        raise InputError(f"{directory}: no log ({', '.join(LOG_FILES.values())}); was it run with --no-log?")
    if len(found) > 1:
        raise InputError(f"{directory}: several logs ({', '.join(p.name for p in found)}); keep the one the run wrote")
    return found[0]


def read_log(path: Path, columns: Sequence[str] | None = None, max_points: int | None = None) -> pd.DataFrame:
    """The log at `path` (any of `LOG_FILES`, its name says which) as float64 columns: `columns` in this order
    (default all; time first, and needed, with `max_points`), or with more rows than `max_points` its min/max
    envelope in at most that many (see the module)."""
    if max_points is not None:
        if not columns:
            raise ValueError("an envelope (max_points) needs its columns, time first")
        rows = _row_count(path)
        if rows > max_points:
            step = _envelope_step(rows, max_points)
            parts = [_envelope(chunk, step) for chunk in _chunks(path, columns, step * max(1, ENVELOPE_ROWS // step))]
            return pd.DataFrame(np.concatenate(parts), columns=list(columns))
    table = _read_table(path)
    if table.empty:
        raise InputError(f"{path}: no rows")
    if columns is not None:
        missing = [name for name in columns if name not in table.columns]
        if missing:
            raise InputError(f"{path}: missing column(s) {', '.join(missing)}")
        table = table[list(columns)]
    return table


# Rows read at a time for an envelope (rounded to whole bins).
ENVELOPE_ROWS = 20_000


def envelope(table: pd.DataFrame, max_points: int) -> pd.DataFrame:
    """A log already read (time its first column) as `read_log` gives its envelope: the same bins, the same points."""
    if len(table) <= max_points:
        return table
    values = _envelope(table.to_numpy(dtype=np.float64), _envelope_step(len(table), max_points))
    return pd.DataFrame(values, columns=table.columns)


def _envelope_step(rows: int, max_points: int) -> int:
    """Rows per bin: two points a bin, at most `max_points` in all."""
    return -(-rows // max(1, max_points // 2))


def _envelope(values: np.ndarray, step: int) -> np.ndarray:
    """Bins of `step` rows of `values` (the first column time) as their min and max rows, at the bin's first time."""
    starts = np.arange(0, len(values), step)
    low, high = np.minimum.reduceat(values, starts), np.maximum.reduceat(values, starts)
    low[:, 0] = high[:, 0] = values[starts, 0]
    return np.stack([low, high], axis=1).reshape(-1, values.shape[1])


def _row_count(path: Path) -> int:
    if path.name.endswith(".parquet"):
        return _parquet_file(path).metadata.num_rows
    opened = gzip.open(path, "rb") if path.name.endswith(".gz") else path.open("rb")
    with opened as handle:
        return sum(block.count(b"\n") for block in iter(lambda: handle.read(2**24), b"")) - 1  # after the header


def _chunks(path: Path, columns: Sequence[str] | None, rows: int):
    """`columns` of the log in arrays of `rows` rows (the last shorter)."""
    if path.name.endswith(".parquet"):
        batches = _parquet_file(path).iter_batches(batch_size=rows, columns=list(columns) if columns else None)
        pending = None
        for batch in batches:  # batches may come shorter than asked: gathered to whole chunks
            values = np.column_stack([column.to_numpy() for column in batch.columns])
            pending = values if pending is None else np.concatenate([pending, values])
            while len(pending) >= rows:
                yield pending[:rows]
                pending = pending[rows:]
        if pending is not None and len(pending):
            yield pending
        return
    usecols = list(columns) if columns else None
    for chunk in pd.read_csv(path, usecols=usecols, dtype=float, chunksize=rows):
        yield chunk[usecols].to_numpy() if usecols else chunk.to_numpy()


def _parquet_file(path: Path) -> pq.ParquetFile:
    regular_file_size(path, "log")
    try:
        return pq.ParquetFile(path)
    except (OSError, pa.ArrowException) as exc:
        raise InputError(f"{path}: not a Parquet log that can be read ({exc})") from None


def _read_table(path: Path) -> pd.DataFrame:
    name = path.name
    if name.endswith(".parquet"):
        return _read_parquet(path)
    if name.endswith(".gz"):
        return read_numeric_table(path, "log", text=_gunzipped_text(path))
    return read_numeric_table(path, "log")


def _read_parquet(path: Path) -> pd.DataFrame:
    try:
        table = _parquet_file(path).read()
    except (OSError, pa.ArrowException) as exc:
        raise InputError(f"{path}: not a Parquet log that can be read ({exc})") from None
    for field in table.schema:
        if field.type != pa.float64():
            raise InputError(f"{path}: column {field.name} holds {field.type}; a log holds float64 values")
    return table.to_pandas()


def _gunzipped_text(path: Path) -> str:
    regular_file_size(path, "log")
    try:
        data = gzip.decompress(path.read_bytes())
    except (OSError, EOFError, zlib.error) as exc:
        raise InputError(f"{path}: not a gzip-compressed log that can be read ({exc})") from None
    return decode_utf8(path, "log", data)
