"""Ended trials added to an SQLite study many in one transaction read back as Optuna's own `add_trials` writes them."""

import math

import optuna

from pneubend_cli.tuning.stored_trials import add_trials
from pneubend_cli.tuning.study import sqlite_storage


def _ended_trials() -> list[optuna.trial.FrozenTrial]:
    """Complete, pruned and failed trials of two float parameters (one on a log scale), with reports and
    attributes, an infinite objective and a NaN report among them."""
    study = optuna.create_study(sampler=optuna.samplers.RandomSampler(seed=3))
    study.enqueue_trial({"x": 0.5, "y": 2.0}, user_attrs={"gains": "config"})
    for number in range(7):
        trial = study.ask()
        x, y = trial.suggest_float("x", -1.0, 1.0), trial.suggest_float("y", 0.1, 10.0, log=True)
        trial.report(x * y, 1)
        trial.report(math.nan if number == 4 else x + y, 2)
        trial.set_user_attr("clamp_fraction", number / 10)
        if number == 2:
            study.tell(trial, state=optuna.trial.TrialState.PRUNED)
        elif number == 5:
            study.tell(trial, state=optuna.trial.TrialState.FAIL)
        else:
            study.tell(trial, math.inf if number == 6 else x**2 + y)
    return study.get_trials()


def _same(read: optuna.trial.FrozenTrial, wanted: optuna.trial.FrozenTrial) -> bool:
    fields = ("number", "state", "params", "distributions", "user_attrs", "datetime_start", "datetime_complete")
    reports = {step: (math.isnan(v), v if not math.isnan(v) else 0) for step, v in read.intermediate_values.items()}
    expected = {step: (math.isnan(v), v if not math.isnan(v) else 0) for step, v in wanted.intermediate_values.items()}
    return (
        all(getattr(read, f) == getattr(wanted, f) for f in fields)
        and read.values == wanted.values
        and (reports == expected)
    )


def test_trials_added_at_once_read_back_as_optunas_own(tmp_path):
    trials = _ended_trials()
    mine = optuna.create_study(storage=sqlite_storage(tmp_path / "mine.db"), study_name="s")
    theirs = optuna.create_study(storage=sqlite_storage(tmp_path / "theirs.db"), study_name="s")
    add_trials(mine, trials[:3])
    add_trials(mine, trials[3:])  # a second batch numbered on from the first
    theirs.add_trials(trials)
    read = optuna.load_study(study_name="s", storage=f"sqlite:///{tmp_path / 'mine.db'}").get_trials()
    wanted = theirs.get_trials()
    assert [t.number for t in read] == list(range(len(trials)))
    assert all(_same(r, w) for r, w in zip(read, wanted, strict=True))
    assert read[6].value == math.inf and read[2].state == optuna.trial.TrialState.PRUNED
    assert mine.best_trial.number == theirs.best_trial.number
