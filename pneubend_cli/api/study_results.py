"""What `identify`, `tune` and `robust` return: each study's directory and its tables, shaped as `RunResult`.

Each has ``directory``, ``table`` (a DataFrame, units in the column names), ``units``, ``to_pandas()``,
``plot(kind)`` (a figure, never shown) and ``save(directory)`` (a copy of the directory the study wrote).
"""

import shutil
from dataclasses import dataclass, field
from os import PathLike
from pathlib import Path
from typing import TYPE_CHECKING

import pandas as pd

from pneubend_cli.api.arguments import validated
from pneubend_cli.api.results import LOG_UNITS, METRIC_UNITS, empty_directory
from pneubend_cli.config.controller import Method
from pneubend_cli.core.errors import InputError
from pneubend_cli.experiment import identify as identify_study
from pneubend_cli.identification.modelfile import MODEL_FILE
from pneubend_cli.plots.robust import ratio_figure, spread_figure
from pneubend_cli.plots.saved import identification_figure

if TYPE_CHECKING:
    from matplotlib.figure import Figure

# The unit of each column of the studies' tables (a column not named has no unit).
STUDY_UNITS = {
    **{column: LOG_UNITS[column] for column in ("angle_deg", "pressure_kpa")},
    "width_kpa": "kPa",
    "rate_kpa_s": "kPa/s",
    "t_s": "s",
    "model_deg": "deg",
    **METRIC_UNITS,
    "max_abs_e_deg": "deg",
    "ratio": "1",
}
IDENTIFY_KINDS = identify_study.IDENTIFY_FIGURES
ROBUST_KINDS = ("metrics", "ratios")


class _StudyResult:
    """What every study's result shares: the directory the study wrote, its columns' units, and `save`."""

    directory: Path
    column_units: dict[str, str] = STUDY_UNITS  # an identification of a CSV: in the record's own names

    @property
    def units(self) -> dict[str, str]:
        """The unit of each column of the study's tables (a column not named has no unit)."""
        return dict(self.column_units)

    @validated
    def save(self, directory: str | PathLike[str]) -> Path:
        """Copy the study's directory to `directory`, which must not exist or be empty.

        Returns
        -------
        pathlib.Path
            `directory`.
        """
        return Path(shutil.copytree(self.directory, empty_directory(directory), dirs_exist_ok=True))


@dataclass(frozen=True, repr=False, eq=False)
class IdentifyResult(_StudyResult):
    """An identification of the actuator's hysteresis (`identify`).

    Attributes
    ----------
    directory : pathlib.Path
        The identification directory: hysteresis_model.json (what ``--plant``-style
        fragments and the inverse-model controllers read), deadzones.csv, fit.csv,
        families.csv, log.csv, figures; plant_fit.yaml when the twin's family was fitted.
    table : pandas.DataFrame
        The dead zones, one row per reversal: ``direction``, ``angle_deg``,
        ``pressure_kpa``, ``width_kpa`` (how far the pressure moved back before the angle
        did) and ``rate_kpa_s`` (the pressure rate of the segment the reversal is on).
    families : pandas.DataFrame
        Every model family's fit (families.csv).
    analysis : pneubend_cli.experiment.identify.IdentifyResult
        Everything the analysis computed (the record, the fits, the thresholds).

    Examples
    --------
    >>> import tempfile, pneubend_cli as pb
    >>> quick = ["identify.max_pressure_kpa=120", "identify.rate_kpa_s=60", "identify.cycles=2",
    ...          "identify.reversal_curves.angles_deg=[]", "identify.model=pi"]
    >>> result = pb.identify(out=tempfile.mkdtemp(), overrides=quick)
    >>> list(result.table.columns)
    ['direction', 'angle_deg', 'pressure_kpa', 'width_kpa', 'rate_kpa_s']
    >>> result.model_file.name, result.units["width_kpa"]
    ('hysteresis_model.json', 'kPa')
    """

    directory: Path
    analysis: identify_study.IdentifyResult
    column_units: dict[str, str] = field(default_factory=lambda: dict(STUDY_UNITS))

    @property
    def table(self) -> pd.DataFrame:
        return pd.read_csv(self.directory / "deadzones.csv")

    @property
    def families(self) -> pd.DataFrame:
        return self.analysis.fitting.table.copy()

    @property
    def model_file(self) -> Path:
        """The hysteresis model file (``hysteresis_model.json``)."""
        return self.directory / MODEL_FILE

    def to_pandas(self) -> pd.DataFrame:
        """The measured and modelled output at every sample (fit.csv: ``t_s``, ``pressure_kpa``,
        ``angle_deg``, ``model_deg``, ``segment``: 0 fitted, > 0 held out, and each family's prediction)."""
        return pd.read_csv(self.directory / "fit.csv")

    def plot(self, kind: str = "hysteresis") -> "Figure":
        """A figure of the identification, as its directory's figures draw it; never shown.

        Parameters
        ----------
        kind : str
            ``"hysteresis"`` (the record), ``"deadzones"`` or ``"fit"``.

        Returns
        -------
        matplotlib.figure.Figure
        """
        if kind not in IDENTIFY_KINDS:
            raise InputError(f"figure kind {kind!r}: expected one of {', '.join(IDENTIFY_KINDS)}")
        return identification_figure(self.directory, kind)

    def __repr__(self) -> str:
        return f"<IdentifyResult {self.analysis.fitting.chosen.family} in {self.directory}>"


@dataclass(frozen=True, repr=False, eq=False)
class TuneResult(_StudyResult):
    """A tuning study of each method's gains (`tune`).

    Attributes
    ----------
    directory : pathlib.Path
        The ``tune_<study>`` directory: comparison.csv/.md, trials_<method>.csv,
        best_<method>.yaml (a ``--params`` file), figures.
    table : pandas.DataFrame
        The paper's and the tuned gains of each method on the held-out references (and
        the training ones): one row per method, gains and set; metric columns with units.
    ranking : list of str
        The methods' labels, best first (mean RMSE of the tuned gains on ``ranked_on``).
    best : dict
        ``Method -> {config path: value}``: each method's best settings.
    ranked_on : str
        ``"test"``, or ``"train"`` when nothing is held out.
    lines : list of str
        What the command prints under its table: the budget, warnings (tuned gains worse than the
        config's, a small budget), the ranking and what each best_<method>.yaml holds.
    studies : pandas.DataFrame
        One row per method and repeat: the study, sampler seed, trials, wall seconds, best trial.

    Examples
    --------
    >>> import tempfile, pneubend_cli as pb
    >>> short = ["tune.train=[{kind: sine, name: train, duration_s: 2}]", "tune.pieces=1",
    ...          "references=[{kind: sine, name: held, duration_s: 3}]"]
    >>> result = pb.tune(methods=["pid"], trials=2, test=["held"], out=tempfile.mkdtemp(), overrides=short)
    >>> result.ranking, sorted(result.to_pandas()["method"].unique())
    (['PID'], ['pid'])
    """

    directory: Path
    table: pd.DataFrame
    ranking: list[str]
    best: dict[Method, dict[str, float]]
    ranked_on: str
    lines: list[str]
    studies: pd.DataFrame

    def to_pandas(self) -> pd.DataFrame:
        """Every trial of every method (Optuna's trials table, with a ``method`` column first)."""
        frames = [
            pd.read_csv(path).assign(method=path.stem.removeprefix("trials_"))
            for path in sorted(self.directory.glob("trials_*.csv"))
        ]
        trials = pd.concat(frames, ignore_index=True)
        return trials[["method", *[c for c in trials.columns if c != "method"]]]

    def plot(self, kind: str = "comparison", method: Method | str | None = None) -> "Figure":
        """A figure of the study; never shown.

        Parameters
        ----------
        kind : str
            ``"comparison"`` (tuned against the paper's gains) or ``"history"`` (a method's
            trials and the best so far).
        method : str or Method, optional
            The method of a ``"history"`` figure; the first one tuned if not given.

        Returns
        -------
        matplotlib.figure.Figure
        """
        from pneubend_cli.tuning import report  # Optuna (seconds): on use

        if kind == "comparison":
            return report.tuned_vs_paper_figure(pd.read_csv(self.directory / "comparison.csv"), self.ranked_on)
        if kind != "history":
            raise InputError(f"figure kind {kind!r}: expected comparison or history")
        tuned = [m.value for m in self.best]
        chosen = Method(method).value if method is not None else tuned[0]
        if chosen not in tuned:
            raise InputError(f"method {chosen!r}: not tuned; tuned: {', '.join(tuned)}")
        trials = pd.read_csv(self.directory / f"trials_{chosen}.csv")
        return report.history_figure(trials, Method(chosen).label)

    def __repr__(self) -> str:
        return f"<TuneResult {' < '.join(self.ranking)} in {self.directory}>"


@dataclass(frozen=True, repr=False, eq=False)
class RobustResult(_StudyResult):
    """A Monte Carlo study over plant variation (`robust`).

    Attributes
    ----------
    directory : pathlib.Path
        The robust directory: samples.csv, summary.csv/.md, ratios.csv, figures.
    table : pandas.DataFrame
        The summary: one row per reference and method, medians of the metrics with
        confidence intervals, counts of diverged runs.
    samples : pandas.DataFrame
        One row per plant, reference and method (also `to_pandas`).
    ratios : pandas.DataFrame
        The paired ratios of every metric to each baseline, with confidence intervals.

    Examples
    --------
    >>> import tempfile, pneubend_cli as pb
    >>> one_short = ["references=[{kind: sine, name: s2, duration_s: 2}]"]
    >>> result = pb.robust(samples=2, methods=["pid", "two_dof"], jobs=1, out=tempfile.mkdtemp(),
    ...                    overrides=one_short)
    >>> result.table[["reference", "method"]].values.tolist()
    [['s2', 'pid'], ['s2', 'two_dof']]
    """

    directory: Path
    table: pd.DataFrame
    samples: pd.DataFrame
    ratios: pd.DataFrame

    def to_pandas(self) -> pd.DataFrame:
        """Every run: one row per plant, reference and method, its status and metrics."""
        return self.samples.copy()

    def plot(self, kind: str = "metrics") -> "Figure":
        """A figure of the study, as its directory's figures draw it; never shown.

        Parameters
        ----------
        kind : str
            ``"metrics"`` (each metric's spread per method) or ``"ratios"`` (the paired
            RMSE ratios to the baselines).

        Returns
        -------
        matplotlib.figure.Figure
        """

        if kind not in ROBUST_KINDS:
            raise InputError(f"figure kind {kind!r}: expected one of {', '.join(ROBUST_KINDS)}")
        labels = {name: Method(name).label for name in self.samples["method"].unique()}
        figure = spread_figure if kind == "metrics" else ratio_figure
        return figure(self.samples, labels)

    def __repr__(self) -> str:
        return f"<RobustResult of {len(self.samples)} runs in {self.directory}>"
