"""Which families an identification fits, with what settings, and which one it chooses (docs/identification.md).

Each family is fitted on the record's fitted samples and simulated over the whole record,
so held-out samples follow their own history. With nothing held out, the branches between
the input's reversals are dealt into folds; the first branch, the loading curve from rest,
is always fitted, never a fold: without it the output at rest (the models' offset) is not
identifiable, as every later rest keeps some of the operators' memory.
"""

import json
import time
from collections.abc import Callable
from functools import partial
from typing import NamedTuple

import numpy as np
import pandas as pd
from threadpoolctl import threadpool_limits

from pneubend_cli.config.identify import IdentifyConfig
from pneubend_cli.config.plant import MechanicsConfig
from pneubend_cli.core.errors import InputError
from pneubend_cli.identification.deadzones import Turn
from pneubend_cli.identification.models import FAMILIES, HYSTERESIS_FAMILIES, FitData, Fitted, HysteresisModel
from pneubend_cli.identification.models.base import rms
from pneubend_cli.identification.models.prandtl_ishlinskii import PrandtlIshlinskiiModel
from pneubend_cli.identification.models.twin import HysteresisFit, TwinModel
from pneubend_cli.identification.record import IdentificationRecord, twin_misfit

CROSS_VALIDATION_FOLDS = 4
TABLE_COLUMNS = (
    "family", "validation", "rmse_fitted", "rmse_fitted_percent", "rmse_validation", "rmse_validation_percent",
    "max_error_validation", "fit_time_s", "evaluations", "warnings", "chosen",
)  # fmt: skip

Fitter = Callable[[FitData], Fitted]


class FamilyResult(NamedTuple):
    family: str
    model: HysteresisModel  # fitted on all fitted samples
    prediction: np.ndarray  # that model over the whole record
    validation: str  # "held-out" or "cross-validation (k folds by branch)"
    rmse_fitted: float
    rmse_validation: float
    max_error_validation: float
    fit_time_s: float
    evaluations: int
    warnings: list[str]


class Signals(NamedTuple):
    """Names and units of the identified pair (unit None when the column name gives none)."""

    input_name: str
    input_unit: str | None
    output_name: str
    output_unit: str | None


class FamilyFits(NamedTuple):
    results: list[FamilyResult]
    chosen: FamilyResult
    table: pd.DataFrame  # selection.TABLE_COLUMNS, one row per family
    warnings: list[str]  # every family's, and the selection's
    twin_fit: HysteresisFit | None


def fit_families(
    record: IdentificationRecord,
    settings: IdentifyConfig,
    mechanics: MechanicsConfig,
    smoothing: int,
    signals: Signals,
    on_evaluation: Callable[[], None],
) -> FamilyFits:
    """Fit the families `settings.model` asks for on `record` (its input smoothed over `smoothing`)."""
    data = fit_data(record, smoothing)
    notes: list[str] = []
    names = list(HYSTERESIS_FAMILIES) if settings.model == "auto" else [settings.model]
    misfit = twin_misfit(signals.input_name, signals.output_name, data.input_values[data.fitted],
                         data.output_values[data.fitted])  # fmt: skip
    if "twin" in names and misfit:
        if settings.model == "twin":
            raise InputError(f"--model twin: {misfit}")
        names.remove("twin")
        notes.append(f"twin family not fitted: {misfit}")
    fitters = {name: FAMILIES[name].fit for name in [*names, "linear"]}
    if "pi" in fitters:
        fitters["pi"] = partial(PrandtlIshlinskiiModel.fit, radii_config=settings.fit.pi_radii)
    if "twin" in fitters:
        fitters["twin"] = partial(TwinModel.fit, config=settings.fit, mechanics=mechanics, on_evaluation=on_evaluation)
    # The fits' matrices have at most a few hundred columns: extra BLAS threads only contend for
    # the cores (a 200x200 Cholesky factorisation was 50x slower threaded on a busy 2-core machine).
    with threadpool_limits(limits=1, user_api="blas"):
        results = compare_families(data, fitters, record.turns(settings.min_reversal_swing_fraction))
    chosen = choose(results)
    for result in results:
        notes += result.warnings
    linear = next(r for r in results if r.family == "linear")
    if linear.rmse_validation <= chosen.rmse_validation:
        notes.append(
            f"the linear baseline predicts as well as the best hysteresis family ({chosen.family}): "
            "the data show little hysteresis, or too little of it to fit"
        )
    table = family_table(results, chosen.family, float(np.ptp(record.angle_deg)))
    twin = next((r.model for r in results if r.family == "twin"), None)
    return FamilyFits(results, chosen, table, notes, twin.fit_result if twin is not None else None)


def fit_data(record: IdentificationRecord, smoothing: int) -> FitData:
    interval = None if record.time_s is None else np.append(np.diff(record.time_s), 0.0)
    return FitData(
        record.smoothed_pressure_kpa(smoothing),
        np.asarray(record.angle_deg, dtype=float),
        ~record.held_out,
        np.asarray(record.run_starts, dtype=np.int64),
        interval,
    )


def compare_families(data: FitData, fitters: dict[str, Fitter], turns: list[Turn]) -> list[FamilyResult]:
    """Fit and validate each family in `fitters` (name -> fit function) on `data`."""
    held_out = ~data.fitted
    folds = None if held_out.any() else branch_folds(data.fitted, turns)
    return [_evaluate(name, fit, data, folds) for name, fit in fitters.items()]


def choose(results: list[FamilyResult]) -> FamilyResult:
    candidates = [r for r in results if r.family in HYSTERESIS_FAMILIES] or results
    return min(candidates, key=lambda r: r.rmse_validation)


def family_table(results: list[FamilyResult], chosen: str, output_range: float) -> pd.DataFrame:
    def percent(value: float) -> float:
        return 100.0 * value / output_range if output_range > 0 else float("nan")

    rows = [
        (r.family, r.validation, r.rmse_fitted, percent(r.rmse_fitted), r.rmse_validation,
         percent(r.rmse_validation), r.max_error_validation, r.fit_time_s, r.evaluations, len(r.warnings),
         r.family == chosen)
        for r in results
    ]  # fmt: skip
    return pd.DataFrame(rows, columns=list(TABLE_COLUMNS))


def table_records(table: pd.DataFrame) -> list[dict]:
    """The family table as JSON-ready rows (plain numbers, NaN as None)."""
    return json.loads(table.to_json(orient="records"))


def branch_folds(fitted: np.ndarray, turns: list[Turn]) -> np.ndarray:
    """Fold of each sample (-1: in no fold, as the first branch and samples not fitted):
    branches between reversals after the first, dealt out in turn."""
    branch = np.zeros(fitted.size, dtype=int)
    for index, _ in turns:
        branch[index + 1 :] += 1
    later = fitted & (branch > 0)
    used = np.unique(branch[later])
    count = min(CROSS_VALIDATION_FOLDS, used.size)
    if count < 2:
        raise ValueError("cross-validation needs at least three branches (two reversals) in the fitted data")
    rank = np.searchsorted(used, branch)
    return np.where(later, rank % count, -1)


def _evaluate(name: str, fit: Fitter, data: FitData, folds: np.ndarray | None) -> FamilyResult:
    started = time.perf_counter()
    fitted = fit(data)
    fit_time_s = time.perf_counter() - started
    prediction = fitted.model.simulate(data.input_values, data.run_starts, data.interval_s)
    error = prediction - data.output_values
    if folds is None:
        validation, validation_error = "held-out", error[~data.fitted]
    else:
        count = int(folds.max()) + 1
        validation = f"cross-validation ({count} folds by branch)"
        validation_error = np.concatenate([_fold_error(fit, data, folds == f) for f in range(count)])
    return FamilyResult(
        name, fitted.model, prediction, validation, rms(error[data.fitted]), rms(validation_error),
        float(np.max(np.abs(validation_error))), fit_time_s, fitted.evaluations, fitted.warnings,
    )  # fmt: skip


def _fold_error(fit: Fitter, data: FitData, fold: np.ndarray) -> np.ndarray:
    model = fit(data._replace(fitted=data.fitted & ~fold)).model
    return (model.simulate(data.input_values, data.run_starts, data.interval_s) - data.output_values)[fold]
