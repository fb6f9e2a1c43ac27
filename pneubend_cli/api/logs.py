"""`load_log` and `import_logs`: a log recorded by another loop, scored and drawn as pneubend's runs are."""

import re
from collections.abc import Mapping, Sequence
from os import PathLike
from pathlib import Path

import pandas as pd

from pneubend_cli.api.arguments import validated
from pneubend_cli.core.errors import InputError
from pneubend_cli.core.output_dirs import output_parent
from pneubend_cli.experiment.imported_log import ImportedRun, imported_run, parse_columns, write_imported

_LABEL = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.-]{0,63}")


@validated
def load_log(data: pd.DataFrame, columns: str | Mapping[str, str], label: str = "log") -> ImportedRun:
    """A log recorded by any loop, in pneubend's columns and units, with its metrics.

    Parameters
    ----------
    data : pandas.DataFrame
        One row per sample.
    columns : str or mapping
        Which column is which quantity, as ``import-log --columns`` takes it
        (``"t=time[ms],reference=theta_d,angle=theta_deg,pressure=p_kpa"``) or as a mapping
        ``{"t": "time[ms]", ...}``. Roles: t, reference, angle, pressure and, optionally, valve.
        A unit in brackets, or read from the column's name (``_deg``, ``_rad``, ``_kpa``, ``_ms``, ...).
    label : str
        The run's name in tables and figures.

    Returns
    -------
    ImportedRun
        ``log`` (t_s from 0, ref_deg, angle_deg, err_deg, pressure_kpa[, valve_v]), ``metrics``
        (the definitions of every run), ``sample_rate_hz``.

    Raises
    ------
    InputError
        A column missing or without a unit, a value that is not finite, a time that does not increase,
        or irregular sampling (an interval more than 1 % from the mean), naming the row.

    Examples
    --------
    >>> import numpy as np, pandas as pd
    >>> import pneubend_cli as pb
    >>> t = np.arange(500) * 2.0  # ms, 500 Hz
    >>> data = pd.DataFrame({"t": t, "ref_deg": 20.0, "theta_deg": 19.0, "p_kpa": 50.0})
    >>> run = pb.load_log(data, "t=t[ms],reference=ref_deg,angle=theta_deg,pressure=p_kpa")
    >>> round(run.metrics.rmse_deg, 6), round(run.sample_rate_hz, 6)
    (1.0, 500.0)
    """
    text = columns if isinstance(columns, str) else ",".join(f"{k}={v}" for k, v in columns.items())
    return imported_run(data, parse_columns(text), _checked_label(label), "dataframe")


@validated
def import_logs(
    paths: Sequence[str | PathLike[str]],
    columns: str,
    labels: Sequence[str] = (),
    out_dir: str | PathLike[str] = "results",
) -> Path:
    """Import CSV logs into a new `imported` directory (`pneubend import-log`).

    Parameters
    ----------
    paths : sequence of paths
        CSV files, one row per sample.
    columns : str
        The column mapping, as `load_log` takes it.
    labels : sequence of str, optional
        A name per file, in order; by default the files' names.
    out_dir : path
        Where the new directory goes.

    Returns
    -------
    pathlib.Path
        The directory: a run directory per log, summary.csv, figures and report.html.

    Examples
    --------
    >>> import pneubend_cli as pb
    >>> pb.import_logs(["a.csv", "b.csv"], "t=t_s,reference=ref_deg,angle=theta_deg,pressure=p_kpa")  # doctest: +SKIP
    PosixPath('results/20260101-120000_imported')
    """
    from pneubend_cli.report import write_report  # the report's page builders: only when writing one

    mapping = parse_columns(columns)
    if labels and len(labels) != len(paths):
        raise InputError(f"--label given {len(labels)} times for {len(paths)} file(s); give one per file or none")
    names = [_checked_label(label) for label in labels] or [_checked_label(Path(p).stem) for p in paths]
    repeated = sorted({n for n in names if names.count(n) > 1})
    if repeated:
        raise InputError(f"labels repeat ({', '.join(repeated)}); give each file its own --label")
    parent = output_parent(out_dir, "out")
    runs = [imported_run(_read_csv(Path(path)), mapping, name, str(path)) for path, name in zip(paths, names)]
    directory = write_imported(runs, [Path(p) for p in paths], parent)
    write_report(directory)
    return directory


def _read_csv(path: Path) -> pd.DataFrame:
    if not path.is_file():
        raise InputError(f"{path}: not found (or not a file)")
    try:
        return pd.read_csv(path)
    except (ValueError, pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError) as exc:
        raise InputError(f"{path}: cannot read it as CSV ({exc})") from None


def _checked_label(label: str) -> str:
    if not _LABEL.fullmatch(label):
        raise InputError(
            f"label {label!r}: expected letters, digits, '_', '.', '-' (at most 64, starting with a letter or digit)"
        )
    return label
