"""A run's log, written chunk by chunk as the run goes, so an interrupted or failed run keeps what it logged.

Written by pyarrow in one of `log_formats.LOG_FORMATS`: CSV (shortest round-trip text for every float64),
gzip-compressed CSV (each chunk sync-flushed, so `zcat` reads what was written) or Parquet (zstd; readable
once closed, which every ending does). With `every` = n only ticks 0, n, 2n, ... are written. A writer
thread writes while the loop computes the next chunk, at most QUEUE_CHUNKS behind; a failed write (a full
disk) leaves a CSV log at its last whole chunk and is raised by the next `append` or by `close`.
"""

import gzip
import io
import os
import queue
import threading
import zlib
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.csv as pa_csv
import pyarrow.parquet as pq

from pneubend_cli.core.log_formats import LOG_FILES

# Chunks handed to the writer thread and not yet written, at most (bounds the memory).
QUEUE_CHUNKS = 4
# Rows per Parquet row group: chunks are gathered to this many before they are written (compression
# works on whole row groups; a few MB of memory).
ROW_GROUP_ROWS = 50_000
# Columns of few distinct values (the quantised pressure, the tuner's direction, a segment number):
# dictionary-encoded in Parquet; every other float column is byte-stream-split, which compresses smooth
# float64 best (the bend sensor's 1/64 deg steps too: a default compare's logs take 25.6 MB so, against
# 25.8 MB with them dictionary-encoded).
FEW_VALUES = ("pressure_kpa", "direction", "segment")
# zstd at Arrow's default level (1). Measured on a default compare's ten logs (24.5 MiB; benchmarks/bench_log.py
# prints the same for one log): level 9 makes them 1 % smaller for 1.9x the writer's CPU, level 19 3.5 % for
# 50x; one row group a log instead of ROW_GROUP_ROWS-row ones saves 0.4 %. What is left is the low bits of
# computed float64 values, near random (xz -9 of the split bytes gives 23.3 MiB): no setting that keeps every
# bit comes near half.
CSV_OPTIONS = pa_csv.WriteOptions(quoting_style="none", quoting_header="none", batch_size=4096)
# gzip's fastest level: a 120 s log in 4.1 s against 18 s at pyarrow's default (level 9), 6 % larger.
GZIP_LEVEL = 1


class LogWriter:
    """A log of float64 `columns` at `path`, written in `fmt` (a key of `LOG_FILES`), every `every`-th row kept.

    Use as a context manager, or call `close`. `rows_written` counts the rows in the file,
    `ticks_written` the rows handed to `append` whose chunk is written (thinned or not).
    """

    def __init__(self, path: Path, columns: tuple[str, ...], fmt: str = "csv", every: int = 1):
        if fmt not in LOG_FILES:
            raise ValueError(f"log format {fmt!r}: expected one of {', '.join(LOG_FILES)}")
        self.path, self.columns, self.format, self.every = path, columns, fmt, every
        self.rows_written = 0
        self.ticks_written = 0
        self._ticks_queued = 0
        self._schema = pa.schema([(name, pa.float64()) for name in columns])
        if fmt == "csv.gz":
            self._sink = path.open("wb")
            self._stream = gzip.GzipFile(fileobj=self._sink, mode="wb", compresslevel=GZIP_LEVEL, mtime=0)
        elif fmt == "csv":  # unbuffered: each chunk is in the file once written, and a failed write is cut back
            self._sink = self._stream = WholeWrites(path, "wb")
        else:
            self._sink = self._stream = pa.OSFile(str(path), "wb")
        self._writer = self._open_writer()
        self._pending: list[np.ndarray] = []  # Parquet rows gathered for the next row group
        self._error: BaseException | None = None
        self._queue: queue.Queue = queue.Queue(maxsize=QUEUE_CHUNKS)
        self._thread = threading.Thread(target=self._write_queued, name="log writer", daemon=True)
        self._thread.start()

    def append(self, rows: np.ndarray) -> None:
        """Queue the kept rows of `rows`, the next ticks (a copy: the caller may reuse its buffer at once)."""
        self._raise_pending()
        first = -self._ticks_queued % self.every  # the first of these rows on the grid of kept ticks
        self._ticks_queued += len(rows)
        kept = np.array(rows[first :: self.every], dtype=np.float64, order="C")
        self._queue.put((kept, len(rows)))

    def close(self) -> None:
        """Wait until every queued row is written, then close the file; raises a write error not yet raised."""
        if self._thread.is_alive():
            self._queue.put(None)
            self._thread.join()
        if self._error is None and self._pending:
            self._attempt(self._write_row_group)
        for close in (self._writer.close, self._stream.close, self._sink.close):  # each, whatever failed before
            self._attempt(close)
        self._raise_pending()

    def _attempt(self, step) -> None:
        """Run `step`; a write error is kept (the first one) for `_raise_pending`."""
        try:
            step()
        except (OSError, pa.ArrowException) as exc:
            self._error = self._error or exc

    def __enter__(self) -> "LogWriter":
        return self

    def __exit__(self, kind, value, traceback) -> None:
        if kind is None:
            self.close()
            return
        try:  # already ending by an exception: keep what was logged, and let that exception through
            self.close()
        except OSError:
            pass

    def _open_writer(self):
        if self.format == "parquet":
            return pq.ParquetWriter(self._sink, self._schema, **parquet_options(self.columns))
        return pa_csv.CSVWriter(self._stream, self._schema, write_options=CSV_OPTIONS)

    def _raise_pending(self) -> None:
        if self._error is not None:
            error, self._error = self._error, None
            raise error if isinstance(error, OSError) else OSError(f"{self.path}: cannot write the log ({error})")

    def _write_queued(self) -> None:
        while (item := self._queue.get()) is not None:
            if self._error is None:
                rows, ticks = item
                try:
                    self._write(rows)
                    self.ticks_written += ticks
                except (OSError, pa.ArrowException) as exc:
                    self._error = exc

    def _write(self, rows: np.ndarray) -> None:
        if self.format == "parquet":
            self._pending.append(rows)
            if sum(len(part) for part in self._pending) >= ROW_GROUP_ROWS:
                self._write_row_group()
            return
        if self.format == "csv.gz":
            self._writer.write_batch(record_batch(rows, self._schema))
            self._stream.flush(zlib.Z_SYNC_FLUSH)
        else:
            whole_rows_end = self._sink.tell()
            try:
                self._writer.write_batch(record_batch(rows, self._schema))
            except (OSError, pa.ArrowException):  # keep whole rows only: the file reads back as what was logged
                os.ftruncate(self._sink.fileno(), whole_rows_end)
                self._sink.seek(whole_rows_end)
                raise
        self.rows_written += len(rows)

    def _write_row_group(self) -> None:
        rows = np.concatenate(self._pending)
        self._pending = []
        self._writer.write_batch(record_batch(rows, self._schema), row_group_size=len(rows))
        self.rows_written += len(rows)


def parquet_options(columns: tuple[str, ...]) -> dict:
    """The Parquet writer's settings for a log of `columns` (FEW_VALUES dictionary-encoded, the rest split)."""
    return {
        "compression": "zstd",
        "use_dictionary": [name for name in columns if name in FEW_VALUES],
        "use_byte_stream_split": [name for name in columns if name not in FEW_VALUES],
    }


def record_batch(rows: np.ndarray, schema: pa.Schema) -> pa.RecordBatch:
    """`rows` (rows x columns, float64) as an Arrow record batch of `schema`, one array a column."""
    return pa.RecordBatch.from_arrays([pa.array(rows[:, j]) for j in range(rows.shape[1])], schema=schema)


class WholeWrites(io.FileIO):
    """An unbuffered file whose `write` writes every byte or raises: the OS may write part of a buffer (at a
    size limit, on a full disk) and say so only by the count, which pyarrow's writers do not check."""

    def write(self, data) -> int:
        view = memoryview(data).cast("B")
        done = 0
        while done < len(view):
            done += super().write(view[done:])
        return done
