"""Ended trials added to a study's RDB storage (SQLite, PostgreSQL) many in one transaction.

Optuna's `Study.add_trials` adds a trial at a time, and each parameter, attribute and
intermediate value with queries of its own (it checks each against the study's earlier
trials): some 30 ms of interpreter time for a trial of 19 parameters, more than its
simulation. Trials already told to an in-memory study of the same search space need no
such checks, so they are inserted here as rows of Optuna's own tables, each table's rows
of a batch in one statement (no ORM objects) and the batch in one commit: the file reads
back through Optuna like trials it added itself.
"""

import datetime
import json
from collections.abc import Sequence

import optuna
import sqlalchemy as sa
from optuna.storages._rdb import models
from optuna.storages._rdb.storage import _create_scoped_session
from optuna.trial import FrozenTrial


def add_trials(study: optuna.Study, trials: Sequence[FrozenTrial]) -> None:
    """Add ended `trials` to `study`, stored in an RDB storage, after its trials, numbered on from them."""
    storage = study._storage
    backend = getattr(storage, "_backend", storage)  # Optuna wraps an RDB storage in a cache
    if not isinstance(backend, optuna.storages.RDBStorage):
        raise TypeError(f"add_trials: {type(backend).__name__} is not an RDB storage")
    for trial in trials:
        if not trial.state.is_finished():
            raise ValueError(f"add_trials: trial {trial.number} has not ended ({trial.state.name})")
    study_id = study._study_id
    table = models.TrialModel.__table__
    with _create_scoped_session(backend.scoped_session) as session:
        models.StudyModel.find_or_raise_by_id(study_id, session, for_update=True)
        first = session.query(models.TrialModel).filter(models.TrialModel.study_id == study_id).count()
        rows = [
            {"study_id": study_id, "number": number, "state": trial.state, "datetime_start": _utc(trial.datetime_start),
             "datetime_complete": _utc(trial.datetime_complete)}
            for number, trial in enumerate(trials, first)
        ]  # fmt: skip
        inserted = session.execute(sa.insert(table).returning(table.c.trial_id, sort_by_parameter_order=True), rows)
        for model, children in _child_rows(list(zip(inserted.scalars(), trials))).items():
            if children:
                session.execute(sa.insert(model.__table__), children)


def _child_rows(trials: list[tuple[int, FrozenTrial]]) -> dict[type, list[dict]]:
    """The rows of each trial's parameters, values, intermediate values and attributes, by table."""
    rows: dict[type, list[dict]] = {
        models.TrialParamModel: [],
        models.TrialValueModel: [],
        models.TrialIntermediateValueModel: [],
        models.TrialUserAttributeModel: [],
        models.TrialSystemAttributeModel: [],
    }
    for trial_id, trial in trials:
        for name, value in trial.params.items():
            distribution = trial.distributions[name]
            rows[models.TrialParamModel].append(
                {"trial_id": trial_id, "param_name": name, "param_value": distribution.to_internal_repr(value),
                 "distribution_json": optuna.distributions.distribution_to_json(distribution)}
            )  # fmt: skip
        for objective, value in enumerate(trial.values or []):
            stored, kind = models.TrialValueModel.value_to_stored_repr(value)
            rows[models.TrialValueModel].append(
                {"trial_id": trial_id, "objective": objective, "value": stored, "value_type": kind}
            )
        for step, value in trial.intermediate_values.items():
            stored, kind = models.TrialIntermediateValueModel.intermediate_value_to_stored_repr(value)
            rows[models.TrialIntermediateValueModel].append(
                {"trial_id": trial_id, "step": step, "intermediate_value": stored, "intermediate_value_type": kind}
            )
        for model, attributes in ((models.TrialUserAttributeModel, trial.user_attrs),
                                  (models.TrialSystemAttributeModel, trial.system_attrs)):  # fmt: skip
            rows[model] += [{"trial_id": trial_id, "key": key, "value_json": json.dumps(value)}
                            for key, value in attributes.items()]  # fmt: skip
    return rows


def _utc(moment: datetime.datetime | None) -> datetime.datetime | None:
    """A trial's local time as the naive UTC time Optuna's RDB tables hold."""
    return None if moment is None else moment.astimezone(datetime.UTC).replace(tzinfo=None)
