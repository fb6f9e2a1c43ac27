"""Reading and writing reference CSVs (`t_s,angle_deg`), with line-precise validation."""

from pathlib import Path

import numpy as np

from pneubend_cli.core.csv_columns import read_numeric_columns

COLUMNS = ("t_s", "angle_deg")


def read_reference_csv(path: Path) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Times, angles and file line numbers of a reference CSV; a malformed line is reported by number."""
    columns, lines = read_numeric_columns(path, list(COLUMNS), increasing="t_s", what="reference CSV")
    return columns["t_s"], columns["angle_deg"], lines


def write_reference_csv(path: Path, times_s: np.ndarray, angles_deg: np.ndarray, exact: bool = False) -> None:
    """Times to the millisecond; angles to 6 decimals (a micro-degree), or `exact`: the shortest text that reads
    back as the same float."""
    import pandas as pd  # only the commands that write a reference need it

    frame = pd.DataFrame({"t_s": np.char.mod("%.3f", times_s), "angle_deg": np.asarray(angles_deg, dtype=float)})
    frame.to_csv(path, index=False, float_format=None if exact else "%.6f", lineterminator="\n")
