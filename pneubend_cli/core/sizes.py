"""Sizes checked before anything is allocated or written: ticks, memory, disk for the log.

Each check takes figures computed from the validated config alone and raises
InputError with the figure and the limit (limits in `limits`).
"""

import shutil
from pathlib import Path

from pneubend_cli.core.errors import InputError
from pneubend_cli.core.limits import (
    CONFIRM_STUDY_RUNS,
    DISK_RESERVE_BYTES,
    LOG_BYTES_PER_VALUE,
    MAX_RUN_TICKS,
    MAX_STUDY_RUNS,
    MEMORY_RESERVE_BYTES,
)


def planned_ticks(duration_s: float, dt_s: float, what: str) -> int:
    """Ticks of `duration_s` at `dt_s` (both ends included), refused past MAX_RUN_TICKS."""
    ticks = float(duration_s) / float(dt_s) + 1  # Python floats: a huge duration gives inf, never a numpy warning
    if not ticks <= MAX_RUN_TICKS:
        raise InputError(
            f"{what}: {duration_s:.6g} s at {1 / dt_s:g} Hz is {ticks:.3g} ticks, more than the limit of "
            f"{MAX_RUN_TICKS:,} ticks ({MAX_RUN_TICKS * dt_s / 3600:.3g} h at this rate)"
        )
    return int(round(duration_s / dt_s)) + 1


def check_ticks(ticks: int, dt_s: float, what: str) -> None:
    """Refuse a reference given tick by tick (an array, a CSV) of `ticks` ticks past MAX_RUN_TICKS."""
    if ticks > MAX_RUN_TICKS:
        raise InputError(
            f"{what}: {ticks:,} ticks, more than the limit of {MAX_RUN_TICKS:,} ticks "
            f"({MAX_RUN_TICKS * dt_s / 3600:.3g} h at {1 / dt_s:g} Hz)"
        )


def check_study_runs(runs: int, yes: bool, what: str) -> None:
    """A study of `runs` runs from the command line: refused past MAX_STUDY_RUNS, past CONFIRM_STUDY_RUNS unless
    `yes` (--yes)."""
    check_study_limit(runs, what)
    if runs > CONFIRM_STUDY_RUNS and not yes:
        raise InputError(f"{what} of {runs} runs (more than {CONFIRM_STUDY_RUNS}): pass --yes to run it")


def check_study_limit(runs: int, what: str) -> None:
    """A study of `runs` runs refused past MAX_STUDY_RUNS, the limit named."""
    if runs > MAX_STUDY_RUNS:
        raise InputError(
            f"{what} of {runs} runs exceeds the limit of {MAX_STUDY_RUNS} runs (MAX_STUDY_RUNS); run fewer or split it"
        )


def check_memory(bytes_needed: float, what: str) -> None:
    """Refuse arrays of `bytes_needed` that the machine's available memory cannot hold (Linux; elsewhere no check)."""
    available = _available_memory_bytes()
    if available is not None and bytes_needed > available - MEMORY_RESERVE_BYTES:
        raise InputError(
            f"{what} needs {_size(bytes_needed)} of memory; {_size(available)} is available "
            f"(keeping {_size(MEMORY_RESERVE_BYTES)} free)"
        )


def check_log_fits(ticks: int, columns: int, out_dir: Path, what: str) -> None:
    """Refuse a log of `ticks` rows x `columns` that the disk under `out_dir` has no room for."""
    needed = ticks * columns * LOG_BYTES_PER_VALUE
    existing = out_dir.resolve()
    while not existing.exists() and existing != existing.parent:
        existing = existing.parent
    free = shutil.disk_usage(existing).free
    if needed > free - DISK_RESERVE_BYTES:
        raise InputError(
            f"{what}: its log needs up to {_size(needed)} ({ticks:,} ticks x {columns} columns) under {out_dir}; "
            f"the filesystem of {existing} has {_size(free)} free (keeping {_size(DISK_RESERVE_BYTES)} free)"
        )


def _available_memory_bytes() -> int | None:
    try:
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemAvailable:"):
                return int(line.split()[1]) * 1024
    except OSError:
        pass
    return None


def _size(n_bytes: float) -> str:
    for unit in ("B", "KiB", "MiB", "GiB", "TiB", "PiB"):
        if n_bytes < 1024 or unit == "PiB":
            return f"{n_bytes:.3g} {unit}"
        n_bytes /= 1024
