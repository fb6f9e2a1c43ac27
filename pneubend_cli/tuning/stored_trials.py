"""Ended trials added to a study's RDB storage (SQLite, PostgreSQL) many in one transaction.

Optuna's `Study.add_trials` adds a trial at a time, and each parameter, attribute and
intermediate value with queries of its own (it checks each against the study's earlier
trials): some 30 ms of interpreter time for a trial of 19 parameters, more than its
simulation. Trials already told to an in-memory study of the same search space need no
such checks, so they are inserted here as rows of Optuna's own tables, in one commit per
batch: the file reads back through Optuna like trials it added itself.
"""

import json
from collections.abc import Sequence

import optuna
from optuna.storages._rdb import models
from optuna.storages._rdb.storage import _create_scoped_session
from optuna.trial import FrozenTrial


def add_trials(study: optuna.Study, trials: Sequence[FrozenTrial]) -> None:
    """Add ended `trials` to `study`, stored in an RDB storage, after its trials, numbered on from them."""
    storage = study._storage
    backend = getattr(storage, "_backend", storage)  # Optuna wraps an RDB storage in a cache
    if not isinstance(backend, optuna.storages.RDBStorage):
        raise TypeError(f"add_trials: {type(backend).__name__} is not an RDB storage")
    study_id = study._study_id
    with _create_scoped_session(backend.scoped_session) as session:
        models.StudyModel.find_or_raise_by_id(study_id, session, for_update=True)
        first = session.query(models.TrialModel).filter(models.TrialModel.study_id == study_id).count()
        session.add_all(_trial_row(study_id, number, trial) for number, trial in enumerate(trials, first))


def _trial_row(study_id: int, number: int, trial: FrozenTrial) -> models.TrialModel:
    if not trial.state.is_finished():
        raise ValueError(f"add_trials: trial {trial.number} has not ended ({trial.state.name})")
    row = models.TrialModel(study_id=study_id, number=number, state=trial.state,
                            datetime_start=trial.datetime_start, datetime_complete=trial.datetime_complete)  # fmt: skip
    row.params = [
        models.TrialParamModel(param_name=name, param_value=trial.distributions[name].to_internal_repr(value),
                               distribution_json=optuna.distributions.distribution_to_json(trial.distributions[name]))
        for name, value in trial.params.items()
    ]  # fmt: skip
    values = [] if trial.values is None else trial.values
    row.values = [
        models.TrialValueModel(objective=objective, value=stored, value_type=kind)
        for objective, (stored, kind) in enumerate(map(models.TrialValueModel.value_to_stored_repr, values))
    ]
    row.intermediate_values = [
        models.TrialIntermediateValueModel(step=step, intermediate_value=stored, intermediate_value_type=kind)
        for step, (stored, kind) in (
            (step, models.TrialIntermediateValueModel.intermediate_value_to_stored_repr(value))
            for step, value in trial.intermediate_values.items()
        )
    ]
    row.user_attributes = [
        models.TrialUserAttributeModel(key=key, value_json=json.dumps(value)) for key, value in trial.user_attrs.items()
    ]
    row.system_attributes = [
        models.TrialSystemAttributeModel(key=key, value_json=json.dumps(value))
        for key, value in trial.system_attrs.items()
    ]
    return row
