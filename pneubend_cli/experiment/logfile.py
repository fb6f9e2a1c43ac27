"""log.csv, written chunk by chunk and flushed, so an interrupted or failed run keeps what it logged."""

from pathlib import Path

import numpy as np


class CsvLog:
    def __init__(self, path: Path, columns: tuple[str, ...]):
        self.path = path
        self.rows_written = 0
        self._row_format = ",".join(["%.6g"] * len(columns)) + "\n"
        self._handle = path.open("w")
        self._handle.write(",".join(columns) + "\n")
        self._handle.flush()

    def append(self, rows: np.ndarray) -> None:
        if len(rows):
            self._handle.write((self._row_format * len(rows)) % tuple(rows.ravel().tolist()))
            self._handle.flush()
            self.rows_written += len(rows)

    def close(self) -> None:
        self._handle.close()

    def __enter__(self) -> "CsvLog":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
