"""log.csv, written chunk by chunk and flushed, so an interrupted or failed run keeps what it logged.

Values are written in the shortest form that reads back as the same float64
(`csv_rows.format_rows`), so the file holds exactly what the loop computed: `err_deg` in
the file equals `ref_deg - angle_deg` of the file's own values. Time, when it counts
ticks, is written with fixed decimals, enough to resolve every tick at any run length
(at 500 Hz three: 1000.002 stays 1000.002, never 1000.0020000000001 nor 1000).

Formatting runs on a writer thread while the loop computes the next chunk (both are
compiled code that releases the interpreter lock), at most QUEUE_CHUNKS chunks behind.
`close` waits for every chunk to be on disk. A write that fails (a full disk) leaves
the file at its last whole chunk, and the error is raised by the next `append` or by
`close`.
"""

import math
import os
import queue
import threading
from pathlib import Path

import numpy as np

# Chunks handed to the writer thread and not yet written, at most (bounds the memory).
QUEUE_CHUNKS = 4


def tick_decimals(dt_s: float) -> int:
    """Fewest decimals that keep ticks `dt_s` apart distinct: the rounding stays within dt_s / 2."""
    return max(0, math.ceil(-math.log10(dt_s / 2.0)))


class CsvLog:
    """log.csv with `columns`; with `time_decimals`, the first column is the time in fixed decimals."""

    def __init__(self, path: Path, columns: tuple[str, ...], time_decimals: int | None = None):
        self.path = path
        self.columns = columns
        self.rows_written = 0  # rows on disk
        self._time_decimals = time_decimals
        self._file = path.open("wb", buffering=0)  # unbuffered: each chunk is on disk once written
        self._write_bytes((",".join(columns) + "\n").encode())
        self._error: BaseException | None = None
        self._queue: queue.Queue = queue.Queue(maxsize=QUEUE_CHUNKS)
        self._writer = threading.Thread(target=self._write_queued, name="log.csv writer", daemon=True)
        self._writer.start()

    def append(self, rows: np.ndarray) -> None:
        """Queue a copy of `rows` (the caller may reuse its buffer at once)."""
        self._raise_pending()
        if len(rows):
            self._queue.put(np.array(rows, dtype=np.float64, order="C"))

    def close(self) -> None:
        """Wait until every queued row is on disk, then close; raises a write error not yet raised."""
        if self._writer.is_alive():
            self._queue.put(None)
            self._writer.join()
        self._file.close()
        self._raise_pending()

    def __enter__(self) -> "CsvLog":
        return self

    def __exit__(self, kind, value, traceback) -> None:
        if kind is None:
            self.close()
            return
        try:  # already ending by an exception: keep what was logged, and let that exception through
            self.close()
        except OSError:
            pass

    def _raise_pending(self) -> None:
        if self._error is not None:
            error, self._error = self._error, None
            raise error

    def _write_queued(self) -> None:
        text = np.empty(0, dtype=np.uint8)  # reused from chunk to chunk
        try:  # load the compiled formatter now, while the loop starts, not with the first chunk
            from pneubend_cli.experiment.csv_rows import format_rows, row_text_bytes

            format_rows(np.zeros((0, len(self.columns))), self._time_decimals, text)
        except BaseException as exc:
            self._error = exc
        while (rows := self._queue.get()) is not None:
            if self._error is None:
                try:
                    needed = rows.shape[0] * row_text_bytes(rows.shape[1])
                    if text.size < needed:
                        text = np.empty(needed, dtype=np.uint8)
                    size = format_rows(rows, self._time_decimals, text)
                    self._write_bytes(memoryview(text[:size]))
                    self.rows_written += rows.shape[0]
                except BaseException as exc:
                    self._error = exc

    def _write_bytes(self, data) -> None:
        whole_rows_end = self._file.tell()
        written = 0
        try:
            while written < len(data):
                written += self._file.write(data[written:])
        except OSError:  # keep whole rows only, so that the file reads back as what was logged
            os.ftruncate(self._file.fileno(), whole_rows_end)
            self._file.seek(whole_rows_end)
            raise
