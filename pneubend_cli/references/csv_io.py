"""Reading and writing reference CSVs (`t_s,angle_deg`), with line-precise validation."""

import csv
import math
from pathlib import Path

import numpy as np

from pneubend_cli.errors import InputError

COLUMNS = ("t_s", "angle_deg")


def read_reference_csv(path: Path) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Times, angles and file line numbers of a reference CSV; a malformed line is reported by number."""
    try:
        handle = path.open(newline="")
    except OSError as exc:
        raise InputError(f"{path}: cannot read reference CSV ({exc.strerror})") from None
    with handle:
        reader = csv.reader(handle)
        header = next(reader, None)
        if header is None:
            raise InputError(f"{path}: empty file; expected a header 't_s,angle_deg'")
        header = [name.strip() for name in header]
        missing = [c for c in COLUMNS if c not in header]
        if missing:
            raise InputError(f"{path}:1: missing column(s) {', '.join(missing)}; header is {','.join(header)}")
        t_col, a_col = header.index("t_s"), header.index("angle_deg")
        times, angles, lines = [], [], []
        for line_number, row in enumerate(reader, start=2):
            if not row or all(not cell.strip() for cell in row):
                continue
            t = _parse_number(path, line_number, row, t_col, "t_s")
            a = _parse_number(path, line_number, row, a_col, "angle_deg")
            if times and t <= times[-1]:
                raise InputError(
                    f"{path}:{line_number}: t_s={t:g} is not after the previous {times[-1]:g}; time must increase"
                )
            times.append(t)
            angles.append(a)
            lines.append(line_number)
    if len(times) < 2:
        raise InputError(f"{path}: needs at least two data rows, found {len(times)}")
    return np.asarray(times), np.asarray(angles), np.asarray(lines)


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


def write_reference_csv(path: Path, times_s: np.ndarray, angles_deg: np.ndarray) -> None:
    with path.open("w", newline="") as handle:
        handle.write("t_s,angle_deg\n")
        for t, a in zip(times_s, angles_deg):
            handle.write(f"{t:.3f},{a:.6f}\n")
