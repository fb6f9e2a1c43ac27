"""Which families an identification fits, with what settings, and what it concludes.

`identify.model` is `auto` (every family, the best on validation chosen) or one family
(that one, beside the linear baseline). The twin's family is fitted only to data it can
describe (`record.twin_misfit`): in `auto` it is otherwise left out with a warning.
"""

from collections.abc import Callable
from functools import partial
from typing import NamedTuple

import numpy as np
import pandas as pd
from threadpoolctl import threadpool_limits

from pneubend_cli.config.identify import IdentifyConfig
from pneubend_cli.config.plant import MechanicsConfig
from pneubend_cli.core.errors import InputError
from pneubend_cli.identification.fit import HysteresisFit
from pneubend_cli.identification.models import FAMILIES, HYSTERESIS_FAMILIES, FitData
from pneubend_cli.identification.models.prandtl_ishlinskii import PrandtlIshlinskiiModel
from pneubend_cli.identification.models.twin import TwinModel
from pneubend_cli.identification.record import IdentificationRecord, twin_misfit
from pneubend_cli.identification.selection import FamilyResult, choose, compare_families, family_table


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
