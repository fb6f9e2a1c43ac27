"""Turn a reference config (or a CSV path given on the command line) into angles at the control rate."""

import re
from pathlib import Path
from typing import NamedTuple

import numpy as np

from pneubend_cli.core.errors import InputError
from pneubend_cli.core.output_dirs import output_directory
from pneubend_cli.core.sizes import check_memory, check_ticks, planned_ticks
from pneubend_cli.core.text_files import regular_file_size
from pneubend_cli.references import generators
from pneubend_cli.references.config import REFERENCE_NAME_PATTERN, CsvReference, ReferenceConfig
from pneubend_cli.references.csv_io import read_reference_csv, write_reference_csv

# Two sample intervals agree when they differ by less than this fraction.
RATE_TOLERANCE = 1e-6
# Fewest ticks a reference may have: the pseudo-differentials settle and the metrics mean something.
MIN_REFERENCE_TICKS = 10
# Bytes per tick a generator or a resampling allocates at once (time, angle and temporaries, float64).
GENERATOR_BYTES_PER_TICK = 4 * 8


class Reference(NamedTuple):
    name: str
    angle_deg: np.ndarray  # one value per control tick, from t = 0
    source: str  # where it came from, for the manifest


def build_reference(config: ReferenceConfig, dt_s: float, theta_max_deg: float, base_dir: Path) -> Reference:
    """Sample a reference at the control rate and check it stays inside [0, theta_max] and lasts at least
    MIN_REFERENCE_TICKS ticks."""
    if isinstance(config, CsvReference):
        path = config.path if config.path.is_absolute() else base_dir / config.path
        return Reference(
            config.name, _long_enough(load_csv_reference(path, dt_s, theta_max_deg), dt_s, path), str(path)
        )
    ticks = planned_ticks(config.duration_s, dt_s, f"reference {config.name!r} ({config.kind})")
    check_memory(ticks * GENERATOR_BYTES_PER_TICK, f"reference {config.name!r} ({config.kind})")
    angle = generators.generate(config, dt_s)
    problem = generators.range_problem(config, angle, dt_s, theta_max_deg)
    if problem:  # validation reports this at the config's line, for all but the longest references
        raise InputError(problem)
    return Reference(
        config.name, _long_enough(angle, dt_s, f"reference {config.name!r} ({config.kind})"), f"generator {config.kind}"
    )


def _long_enough(angle_deg: np.ndarray, dt_s: float, what: str | Path) -> np.ndarray:
    """`angle_deg`, refused if it is too short to track: its derivatives and metrics need several ticks."""
    if angle_deg.size < MIN_REFERENCE_TICKS:
        raise InputError(
            f"{what}: spans {(angle_deg.size - 1) * dt_s:.6g} s, {angle_deg.size} control tick(s) at "
            f"{1 / dt_s:g} Hz; a reference needs at least {MIN_REFERENCE_TICKS} ticks "
            f"({(MIN_REFERENCE_TICKS - 1) * dt_s:.6g} s)"
        )
    return angle_deg


def csv_reference_config(path: Path) -> CsvReference:
    """A reference given as a CSV path on the command line; named after the file."""
    if not re.fullmatch(REFERENCE_NAME_PATTERN, path.stem):
        raise InputError(
            f"{path}: a CSV reference is named after its file, and {path.stem!r} is not a valid name "
            "(letters, digits, '_', '.', '-'); rename the file"
        )
    return CsvReference(kind="csv", name=path.stem, path=path.resolve())


def load_csv_reference(path: Path, dt_s: float, theta_max_deg: float) -> np.ndarray:
    """Angles of a CSV reference on the control grid, linearly resampled if its rate differs.

    Time is shifted to start at 0. Every angle must lie in [0, theta_max_deg].
    """
    times, angles, lines = read_reference_csv(path)
    outside = np.flatnonzero((angles < 0.0) | (angles > theta_max_deg))
    if outside.size:
        k = outside[0]
        raise InputError(
            f"{path}:{lines[k]}: angle_deg={angles[k]:g} is outside [0, {theta_max_deg:g}] deg "
            f"(controller.tuner.theta_max_deg); {outside.size} rows outside"
        )
    times = times - times[0]
    intervals = np.diff(times)
    if np.all(np.abs(intervals - dt_s) <= RATE_TOLERANCE * dt_s + 1e-9):
        check_ticks(angles.size, dt_s, f"{path}: {angles.size:,} rows at the control rate")
        return angles
    what = f"{path}: time {times[-1]:.6g} s after the first row"
    check_memory(planned_ticks(times[-1], dt_s, what) * GENERATOR_BYTES_PER_TICK, what)
    grid = generators.sample_times_s(times[-1], dt_s)
    grid = grid[grid <= times[-1] + 1e-9]
    return np.interp(grid, times, angles)


def tracked_references(
    available: list[ReferenceConfig], base_dir: Path, choices: list[str] | None, dt_s: float, theta_max_deg: float
) -> list[tuple[ReferenceConfig, Reference]]:
    """(config, sampled reference) for each chosen reference (`select_references`), checked before anything
    runs: the resolved config of a run names the first, the loop tracks the second."""
    selected = select_references(available, base_dir, choices)
    return [(r, build_reference(r, dt_s, theta_max_deg, base_dir)) for r in selected]


def select_references(
    available: list[ReferenceConfig], base_dir: Path, choices: list[str] | None
) -> list[ReferenceConfig]:
    """The references named in `choices` (config names or CSV paths), or all of `available`.

    CSV paths in the result are absolute, so a resolved config can be run from anywhere.
    """
    by_name = {r.name: r for r in available}
    selected = list(available) if not choices else []
    for choice in dict.fromkeys(choices or []):  # a reference named twice runs once
        if not choice.strip():  # Path("") would be the working directory
            raise InputError(f"reference {choice!r}: empty; give a reference name from the config or a CSV file")
        if choice in by_name:
            selected.append(by_name[choice])
        elif Path(choice).suffix.lower() == ".csv" or Path(choice).exists():
            regular_file_size(Path(choice), "reference CSV")  # a missing file, a directory, a device: refused
            selected.append(csv_reference_config(Path(choice)))
        else:
            raise InputError(
                f"unknown reference {choice!r}: not a reference name in the config "
                f"({', '.join(by_name)}) nor a CSV file"
            )
    selected = list(dict.fromkeys(_absolute(r, base_dir) for r in selected))  # one file spelled two ways: once
    names = [r.name for r in selected]
    for name in dict.fromkeys(n for n in names if names.count(n) > 1):
        sources = [_described(r) for r in selected if r.name == name]
        raise InputError(
            f"two references named {name!r} ({' and '.join(sources)}); each reference's outputs are named "
            "after it: rename one (a CSV is named after its file)"
        )
    return selected


def _described(config: ReferenceConfig) -> str:
    return f"CSV {config.path}" if isinstance(config, CsvReference) else f"{config.kind} in the config"


def _absolute(config: ReferenceConfig, base_dir: Path) -> ReferenceConfig:
    if isinstance(config, CsvReference) and not config.path.is_absolute():
        return config.model_copy(update={"path": (base_dir / config.path).resolve()})
    return config


def export_references(references: list[Reference], dt_s: float, out_dir: Path, force: bool) -> list[Path]:
    """Write each reference as `<name>.csv` (t_s,angle_deg) in `out_dir`: all of them or none.

    Every target is checked first (an existing file only with `force`, never a directory);
    each file is written beside its target and renamed into place once all are written.
    """
    paths = [out_dir / f"{r.name}.csv" for r in references]
    for path in paths:
        if path.exists() and not path.is_file():
            raise InputError(f"{path}: exists and is not a file; --force overwrites files only")
        if path.exists() and not force:
            raise InputError(f"{path}: already exists; pass --force to overwrite")
    partial = [path.with_name(f".{path.name}.partial") for path in paths]
    output_directory(out_dir)
    try:
        for reference, path in zip(references, partial):
            write_reference_csv(path, np.arange(reference.angle_deg.size) * dt_s, reference.angle_deg)
    except OSError as exc:
        for path in partial:
            path.unlink(missing_ok=True)
        raise InputError(
            f"{exc.filename or out_dir}: cannot write the references ({exc.strerror}); none written"
        ) from None
    for path, target in zip(partial, paths):
        path.replace(target)
    return paths
