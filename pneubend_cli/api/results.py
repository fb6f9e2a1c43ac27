"""What `simulate` and `compare` return, and `load_run`, which reads a saved directory back into them.

A result holds its whole log in memory as a pandas DataFrame (the columns of log.csv)
and saves itself as the directory `pneubend run` (or `pneubend compare`) writes,
through the same writers: `RunResult.save` then `load_run` gives the same log back.
"""

from dataclasses import dataclass
from html import escape
from os import PathLike
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import pandas as pd

from pneubend_cli.analysis.metrics import METRIC_LABELS, TrackingMetrics
from pneubend_cli.api.arguments import validated
from pneubend_cli.config.controller import Method
from pneubend_cli.config.experiment import ExperimentConfig
from pneubend_cli.config.loading import load_config
from pneubend_cli.core.errors import InputError
from pneubend_cli.core.log_schema import LOG_COLUMNS
from pneubend_cli.core.rundir import is_run_name, read_manifest, write_json, write_resolved_config
from pneubend_cli.core.saved_logs import log_file, read_log
from pneubend_cli.core.text_files import read_json_object
from pneubend_cli.experiment import run as run_dir
from pneubend_cli.plots.names import TRACE_KIND_NAMES
from pneubend_cli.references.csv_io import write_reference_csv

if TYPE_CHECKING:
    from matplotlib.figure import Figure

# The unit of each log column (design reference §4); `RunResult.log.attrs["units"]`.
LOG_UNITS = {
    "t_s": "s",
    "ref_deg": "deg",
    "thd1_deg_s": "deg/s",
    "thd2_deg_s2": "deg/s^2",
    "angle_deg": "deg",
    "err_deg": "deg",
    "pressure_kpa": "kPa (gauge)",
    "pressure_ref_kpa": "kPa (gauge)",
    "dp_ff_kpa": "kPa",
    "dp_fb_kpa": "kPa",
    "valve_v": "V",
    "kp_fb": "kPa/deg",
    "kff": "kPa s/deg",
    "direction": "1 (D(t) in {-1, 0, +1})",
    "angle_true_deg": "deg",
    "pressure_true_kpa": "kPa (gauge)",
}
# The unit of each metric column of `RunResult.table` and `Comparison.table`.
METRIC_UNITS = {"e_max_deg": "deg", "e_min_deg": "deg", "e_abs_ave_pct": "%", "rmse_deg": "deg", "var_deg2": "deg^2"}
# The columns naming a run in the summary tables, before the metrics: as summary.csv.
RUN_COLUMNS = ("reference", "method")
# A reference given as an array is saved beside the run's config, which names it.
ARRAY_REFERENCE_FILE = "reference.csv"


class RunResult:
    """One method tracking one reference: log, metrics, the config it ran on and its manifest.

    Attributes
    ----------
    log : pandas.DataFrame
        One row per control tick, the columns of log.csv, each unit in its name
        (``units`` spells them out). A run streamed to a directory reads it from there
        on first use. Also `to_pandas`.
    metrics : TrackingMetrics
        ``e_max_deg, e_min_deg, e_abs_ave_pct, rmse_deg, var_deg2`` on
        ``e = theta_d - theta_measured`` (the paper's Tables III and IV).
    table : pandas.DataFrame
        The metrics as one row of `Comparison.table`: ``reference``, ``method`` and the
        metrics' columns.
    units : dict
        The unit of every column of ``log`` and ``table``.
    config : ExperimentConfig
        The config of exactly this run (its method, seed and reference).
    manifest : dict
        What ``manifest.json`` holds: provenance, status, timing.
    directory : pathlib.Path or None
        The run directory it was streamed to or read from; None for a run in memory.

    Examples
    --------
    >>> import numpy as np, pneubend_cli as pb
    >>> run = pb.simulate(method="pid", reference=np.full(1000, 20.0))
    >>> run.method, run.reference, len(run.log), run.units["pressure_kpa"]
    ('pid', 'array', 1000, 'kPa (gauge)')
    >>> run.table.columns.tolist()
    ['reference', 'method', 'e_max_deg', 'e_min_deg', 'e_abs_ave_pct', 'rmse_deg', 'var_deg2']
    """

    def __init__(
        self,
        log: pd.DataFrame | None,
        metrics: TrackingMetrics,
        config: ExperimentConfig,
        manifest: dict[str, Any],
        directory: Path | None = None,
    ):
        if log is None and directory is None:
            raise ValueError("a RunResult needs its log or the directory holding it")
        self._log = log
        self.metrics, self.config, self.manifest, self.directory = metrics, config, manifest, directory

    @classmethod
    def of(cls, outcome: run_dir.RunOutcome) -> "RunResult":
        """The result of a run the loop wrapper completed: its log from memory, or streamed to its directory."""
        log = None if outcome.log is None else with_units(pd.DataFrame(outcome.log, columns=list(outcome.columns)))
        return cls(log, outcome.metrics, outcome.config, outcome.manifest, outcome.run_dir)

    @property
    def log(self) -> pd.DataFrame:
        if self._log is None:
            assert self.directory is not None  # a result without its log has its directory (`__init__`)
            self._log = with_units(read_log(log_file(self.directory)))
        return self._log

    @property
    def table(self) -> pd.DataFrame:
        return metrics_table([self])

    @property
    def units(self) -> dict[str, str]:
        return {**{column: LOG_UNITS.get(column, "") for column in self.log.columns}, **METRIC_UNITS}

    def to_pandas(self) -> pd.DataFrame:
        """The log, one row per control tick (``log``)."""
        return self.log

    @property
    def method(self) -> str:
        """The control method's value, e.g. ``"two_dof"``."""
        return self.config.controller.method.value

    @property
    def reference(self) -> str:
        """The reference's name (``"array"`` for one given as an array)."""
        return self.config.references[0].name

    @validated
    def save(self, directory: str | PathLike[str], *, figures: bool = True) -> Path:
        """Write the run directory `pneubend run` writes (config.yaml, manifest.json, log.csv, metrics.json,
        figures) into `directory`, which must not exist or be empty.

        Parameters
        ----------
        directory : str or path
            The run directory itself (created, with its parents).
        figures : bool
            Also draw the run's figures (tracking, pressure, gains), as `pneubend run` does.

        Returns
        -------
        pathlib.Path
            `directory`.

        Examples
        --------
        >>> import numpy as np, tempfile, pneubend_cli as pb
        >>> run = pb.simulate(method="pid", reference=np.full(1000, 20.0))
        >>> saved = run.save(tempfile.mkdtemp() + "/pid_run", figures=False)
        >>> sorted(p.name for p in saved.iterdir())
        ['config.yaml', 'log.csv', 'manifest.json', 'metrics.json', 'reference.csv']
        >>> pb.load_run(saved).metrics == run.metrics
        True
        """
        directory = empty_directory(directory)
        config = self.config
        reference = config.references[0]
        if getattr(reference, "path", None) == Path(ARRAY_REFERENCE_FILE):
            reference_csv = directory / ARRAY_REFERENCE_FILE
            write_reference_csv(reference_csv, self.log["t_s"].to_numpy(), self.log["ref_deg"].to_numpy(), exact=True)
        sink = run_dir.DirectorySink(directory, figures)
        sink.start(config, self.manifest)
        with sink.log(tuple(self.log.columns)):
            sink.append(self.log.to_numpy())
        write_json(directory / "manifest.json", {**self.manifest, **sink.log_record()})
        sink.complete(_saved_outcome(self, directory))
        return directory

    def plot(self, kind: str = "tracking") -> "Figure":
        """A figure of this run, as `pneubend plot` draws it; never shown (display it, or ``fig.savefig``).

        Parameters
        ----------
        kind : str
            ``"tracking"``, ``"error"``, ``"pressure"``, ``"gains"`` or ``"loop"``.

        Returns
        -------
        matplotlib.figure.Figure

        Examples
        --------
        >>> import numpy as np, pneubend_cli as pb
        >>> fig = pb.simulate(method="pid", reference=np.full(1000, 20.0)).plot("pressure")
        >>> fig.axes[0].get_ylabel()
        'pressure [kPa]'
        """
        return trace_figure(kind, [self], self.reference)

    def _repr_html_(self) -> str:
        return _metrics_html([self], f"{Method(self.method).label} on {self.reference}")

    def __repr__(self) -> str:
        m = self.metrics
        return f"<RunResult {self.method} on {self.reference}: {len(self.log)} ticks, RMSE {m.rmse_deg:.3g} deg>"


@dataclass(frozen=True, repr=False, eq=False)
class Comparison:
    """Several methods on several references, the same seed for all (`compare`).

    Attributes
    ----------
    runs : dict
        ``(reference, method) -> RunResult``, e.g. ``comparison.runs["short_30s", "pid"]``,
        in the order they ran.
    config : ExperimentConfig
        The config the comparison ran on.
    manifest : dict
        What the compare directory's ``manifest.json`` holds.
    directory : pathlib.Path or None
        The compare directory it was streamed to or read from; None for a comparison in memory.
    table : pandas.DataFrame
        The summary: one row per run, as summary.csv (``reference``, ``method`` and the
        metrics, each unit in its column's name).
    units : dict
        The unit of every column of ``table`` and of `to_pandas`.

    Examples
    --------
    >>> import numpy as np, pneubend_cli as pb
    >>> comparison = pb.compare(methods=["pid", "two_dof"], references=[np.full(1000, 20.0)])
    >>> list(comparison.runs)
    [('array', 'pid'), ('array', 'two_dof')]
    """

    runs: dict[tuple[str, str], RunResult]
    config: ExperimentConfig
    manifest: dict[str, Any]
    directory: Path | None = None

    @property
    def table(self) -> pd.DataFrame:
        """The summary: one row per run, columns as summary.csv (reference, method and the metrics).

        Examples
        --------
        >>> import numpy as np, pneubend_cli as pb
        >>> comparison = pb.compare(methods=["pid", "two_dof"], references=[np.full(1000, 20.0)])
        >>> list(comparison.table.columns)
        ['reference', 'method', 'e_max_deg', 'e_min_deg', 'e_abs_ave_pct', 'rmse_deg', 'var_deg2']
        """
        return metrics_table(list(self.runs.values()))

    @property
    def units(self) -> dict[str, str]:
        return {column: unit for run in self.runs.values() for column, unit in run.units.items()}

    def to_pandas(self) -> pd.DataFrame:
        """Every run's log, one after the other: ``reference`` and ``method`` columns, then the log's."""
        return pd.concat(
            [run.log.assign(reference=reference, method=method) for (reference, method), run in self.runs.items()],
            ignore_index=True,
        ).pipe(lambda logs: logs[[*RUN_COLUMNS, *[c for c in logs.columns if c not in RUN_COLUMNS]]])

    @validated
    def save(self, directory: str | PathLike[str]) -> Path:
        """Write the compare directory `pneubend compare` writes (one run directory per run, summary tables,
        figures, report.html) into `directory`, which must not exist or be empty.

        Parameters
        ----------
        directory : str or path
            The compare directory itself (created, with its parents).

        Returns
        -------
        pathlib.Path
            `directory`.

        Examples
        --------
        >>> import numpy as np, tempfile, pneubend_cli as pb
        >>> comparison = pb.compare(methods=["pid", "two_dof"], references=[np.full(1000, 20.0)])
        >>> saved = comparison.save(tempfile.mkdtemp() + "/compare")
        >>> (saved / "report.html").is_file(), pb.load_run(saved).table.equals(comparison.table)
        (True, True)
        """
        from pneubend_cli.experiment import compare as compare_dir  # matplotlib: not for a run in memory
        from pneubend_cli.report import write_report

        directory = empty_directory(directory)
        write_resolved_config(directory / "config.yaml", self.config)
        saved: list[run_dir.RunOutcome] = []
        for (reference, method), run in self.runs.items():
            saved.append(_saved_outcome(run, run.save(directory / f"{reference}_{method}", figures=False)))
        drawn = compare_dir.write_compare_outputs(compare_dir.CompareResult(directory, saved, self.manifest))
        write_json(directory / "manifest.json", self.manifest)
        write_report(directory, drawn)
        return directory

    def plot(self, kind: str = "tracking", reference: str | None = None) -> "Figure":
        """Every method on one reference overlaid, as the compare directory's figures draw them.

        Parameters
        ----------
        kind : str
            ``"tracking"``, ``"error"``, ``"pressure"``, ``"gains"`` or ``"loop"``.
        reference : str, optional
            The reference's name; the first one compared if not given.

        Returns
        -------
        matplotlib.figure.Figure

        Examples
        --------
        >>> import numpy as np, pneubend_cli as pb
        >>> comparison = pb.compare(methods=["pid", "two_dof"], references=[np.full(1000, 20.0)])
        >>> comparison.plot("error").axes[0].get_legend_handles_labels()[1]
        ['PID', '2DoF']
        """
        names = list(dict.fromkeys(name for name, _ in self.runs))
        reference = reference or names[0]
        if reference not in names:
            raise InputError(f"reference {reference!r}: not compared; compared: {', '.join(names)}")
        return trace_figure(kind, [r for (name, _), r in self.runs.items() if name == reference], reference)

    def _repr_html_(self) -> str:
        return _metrics_html(list(self.runs.values()), "Tracking metrics")

    def __repr__(self) -> str:
        return f"<Comparison of {len(self.runs)} runs: {', '.join(f'{r}/{m}' for r, m in self.runs)}>"


@validated
def load_run(directory: str | PathLike[str]) -> RunResult | Comparison:
    """Read a saved run directory (`pneubend run`, `RunResult.save`) or compare directory back.

    Parameters
    ----------
    directory : str or path
        A directory holding manifest.json, config.yaml, metrics.json and its log (log.csv,
        log.csv.gz or log.parquet; none for a run kept with ``--no-log``) (a run), or one
        run directory per run (a compare).

    Returns
    -------
    RunResult or Comparison
        As `simulate` or `compare` returned it; every logged value is the exact float64
        (the rows kept, for a thinned log).

    Raises
    ------
    InputError
        Not such a directory, or one whose work did not complete (its status says how
        it ended).

    Examples
    --------
    >>> import numpy as np, tempfile, pneubend_cli as pb
    >>> run = pb.simulate(method="pid", reference=np.full(1000, 20.0))
    >>> back = pb.load_run(run.save(tempfile.mkdtemp() + "/run", figures=False))
    >>> back.log.equals(run.log)
    True
    """
    directory = Path(directory)
    manifest = read_manifest(directory, "a saved run or compare directory")
    status = manifest.get("status")
    if status != "completed":
        raise InputError(f"{directory}: its work ended with status {status!r}, not 'completed'; nothing to load")
    config = load_config(directory / "config.yaml")
    if manifest.get("kind") == "compare":
        names = manifest.get("completed_runs")
        if not isinstance(names, list) or not names or not all(is_run_name(name) for name in names):
            raise InputError(
                f"{directory / 'manifest.json'}: completed_runs: expected the names of the run directories in it, "
                f"at least one (got {names!r})"
            )
        runs: dict[tuple[str, str], RunResult] = {}
        for name in names:
            run = load_run(directory / name)
            if not isinstance(run, RunResult):
                raise InputError(f"{directory / name}: expected a run directory")
            runs[run.reference, run.method] = run
        return Comparison(runs, config, manifest, directory)
    if "kind" in manifest:
        raise InputError(f"{directory}: a {manifest['kind']} directory; load_run reads run and compare directories")
    record = manifest.get("log", {})
    if record is None:  # kept for its metrics alone (--no-log): the log is refused when asked for
        return RunResult(None, _read_metrics(directory), config, manifest, directory)
    path = log_file(directory)
    log = with_units(read_log(path))
    missing = [column for column in LOG_COLUMNS if column not in log.columns]
    if missing:
        raise InputError(f"{path}: missing column(s) {', '.join(missing)} of a run's log")
    values = log[list(LOG_COLUMNS)].to_numpy()
    if not np.isfinite(values).all():  # a completed run never logs one: a diverged run stops before
        row, column = np.argwhere(~np.isfinite(values))[0]
        raise InputError(f"{path}:{row + 2}: {LOG_COLUMNS[column]} is {values[row, column]}, "
                         "which no completed run logs")  # fmt: skip
    steps = np.diff(log["t_s"].to_numpy())
    if (steps <= 0).any():
        row = int(np.flatnonzero(steps <= 0)[0]) + 1
        raise InputError(f"{path}:{row + 2}: t_s does not increase from the row before")
    rows = record.get("rows") if isinstance(record, dict) and "rows" in record else manifest.get("ticks_logged")
    if rows != len(log):
        raise InputError(
            f"{path}: {len(log)} rows, but the manifest says {rows!r} rows were logged; the file was cut or edited"
        )
    return RunResult(log, _read_metrics(directory), config, manifest, directory)


def _saved_outcome(run: RunResult, directory: Path) -> run_dir.RunOutcome:
    """`run` as the experiment's writers know it, once saved in `directory`."""
    columns = tuple(run.log.columns)
    return run_dir.RunOutcome(run.config, run.metrics, run.manifest, len(run.log), columns, run_dir=directory)


def trace_figure(kind: str, runs: list[RunResult], reference: str) -> "Figure":
    """A figure of `kind` of `runs` on `reference`, drawn and titled as `run`, `compare` and `plot` draw theirs."""
    from pneubend_cli.plots import kinds  # matplotlib: on use
    from pneubend_cli.plots.style import Trace
    from pneubend_cli.plots.tracking import figure_title

    if kind not in TRACE_KIND_NAMES:
        raise InputError(f"figure kind {kind!r}: expected one of {', '.join(TRACE_KIND_NAMES)}")
    traces = [Trace(Method(r.method).label, Method(r.method).label, r.log) for r in runs]
    return kinds.trace_figure(kind, traces, figure_title(reference, traces))


def metrics_table(runs: list[RunResult]) -> pd.DataFrame:
    """One row per run: its reference, method and metrics, the columns of summary.csv."""
    rows = [(run.reference, run.method, *run.metrics) for run in runs]
    return pd.DataFrame(rows, columns=[*RUN_COLUMNS, *TrackingMetrics._fields])


def with_units(log: pd.DataFrame) -> pd.DataFrame:
    log.attrs["units"] = {column: LOG_UNITS.get(column, "") for column in log.columns}
    return log


def _metrics_html(runs: list[RunResult], caption: str) -> str:
    head = "".join(f"<th>{escape(label)}</th>" for label in METRIC_LABELS.values())
    rows: list[str] = []
    for run in runs:
        cells = "".join(f"<td>{'undefined' if value is None else f'{value:.3g}'}</td>" for value in run.metrics)
        rows.append(f"<tr><th>{escape(run.reference)}</th><th>{escape(Method(run.method).label)}</th>{cells}</tr>")
    return (
        f"<table><caption>{escape(caption)}</caption>"
        f"<tr><th>reference</th><th>method</th>{head}</tr>{''.join(rows)}</table>"
    )


def empty_directory(directory: str | PathLike[str]) -> Path:
    """`directory`, made if missing; refused (nothing written) if it exists and is not an empty directory."""
    directory = Path(directory)
    if directory.exists() and (not directory.is_dir() or any(directory.iterdir())):
        raise InputError(f"{directory}: exists and is not an empty directory; save into a new one")
    try:
        directory.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(f"{directory}: cannot create it ({exc.strerror})") from None
    return directory


def _read_metrics(directory: Path) -> TrackingMetrics:
    """metrics.json of a run directory whose manifest was read (`read_manifest`)."""
    path = directory / "metrics.json"
    if not path.exists():
        raise InputError(f"{directory}: no metrics.json; not a saved run or compare directory")
    data = read_json_object(path, "metrics")
    for name in TrackingMetrics._fields:
        if name not in data:
            raise InputError(f"{path}: no {name}")
        value = data[name]
        if value is not None and (isinstance(value, bool) or not isinstance(value, int | float)):
            raise InputError(f"{path}: {name}: expected a number, or null for an undefined one (got {value!r})")
    return TrackingMetrics(**{name: data[name] for name in TrackingMetrics._fields})
