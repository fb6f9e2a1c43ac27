"""Tuning on the rig (`tune --backend daq --allow-rig`): every trial runs its references through the normal closed loop.

Asked for with `--allow-rig`, within `request.RIG_TRIALS_MAX` trials and
`RIG_BUDGET_S_MAX` seconds per method. One trial at a time, one reference at a time, on
the one backend `tune` opened (its interlocks as configured in `daq:`). Each run is
`run_closed_loop`, which vents the rig however the run ends, and the next run's `reset`
waits until the rig is at rest: so the rig is vented between references and between
trials; each trial keeps how every vent went (user attribute `vent`: reached, pressure,
seconds waited). A trial's value is the twin's objective (`objective_value`) over
outcomes built from the runs' logs, so the penalties for the pressure clamp and the
saturated valve are the same. A run that diverges scores as on the twin and the tuning
goes on (the rig was vented); a RigFault, Ctrl-C or SIGTERM marks the trial in flight
failed and ends the tuning, finished trials kept.

No pruning on the rig: a trial always runs all its references, one after another.
"""

import time
from collections.abc import Callable
from typing import NamedTuple

import numpy as np
import optuna

from pneubend_cli.analysis.metrics import settling_ticks, tracking_metrics
from pneubend_cli.backends.base import Backend
from pneubend_cli.config.controller import Method
from pneubend_cli.config.experiment import ExperimentConfig
from pneubend_cli.config.tune import SearchParameter, TuneConfig
from pneubend_cli.control.cascade import ControllerParams, controller_params
from pneubend_cli.core.errors import Diverged, Divergence
from pneubend_cli.core.log_schema import LOG_COLUMNS
from pneubend_cli.core.stop_signals import StopFlag
from pneubend_cli.evaluation import Outcome
from pneubend_cli.evaluation.closed_loop import run_closed_loop
from pneubend_cli.tuning.objective import objective_value
from pneubend_cli.tuning.space import with_parameters
from pneubend_cli.tuning.study import Budget, best_trial, budget_left, enqueue_initial, record_fractions

_COLUMN = {name: i for i, name in enumerate(LOG_COLUMNS)}


def log_outcome(
    log: np.ndarray, params: ControllerParams, skip_ticks: int, diverged: Divergence | None = None
) -> Outcome:
    """A run's log (ticks x LOG_COLUMNS and extras) as the evaluation path's Outcome: its metrics past the
    settling window of `skip_ticks` (None if it diverged), and the fractions of ticks at the pressure clamp
    and with the valve saturated, counted as the evaluation kernel counts them."""
    ticks = len(log)
    if not ticks:
        return Outcome(None, 0, 0.0, 0.0, diverged)
    pressure_ref_kpa, valve_v = log[:, _COLUMN["pressure_ref_kpa"]], log[:, _COLUMN["valve_v"]]
    clamp = float(np.count_nonzero(pressure_ref_kpa >= params.pressure_ref_max_kpa) / ticks)
    saturated = float(np.count_nonzero((valve_v <= params.valve_min_v) | (valve_v >= params.valve_max_v)) / ticks)
    metrics = (
        None if diverged else tracking_metrics(log[:, _COLUMN["ref_deg"]], log[:, _COLUMN["angle_deg"]], skip_ticks)
    )
    return Outcome(metrics, ticks, clamp, saturated, diverged)


class RigRun(NamedTuple):
    outcome: Outcome
    vent: dict | None  # the backend's report of the vent that ended the run


def rig_runs(
    backend: Backend,
    config: ExperimentConfig,
    method: Method,
    references: list[np.ndarray],
    seed: int,
    stop: StopFlag,
) -> list[RigRun]:
    """Run `method` of `config` on each reference in turn on `backend`, vented after each. A stop signal
    taken by `stop` (between runs) ends it before the next run; one during a run ends that run."""
    params = controller_params(config.controller, method)
    skip = settling_ticks(config)
    runs = []
    for reference_deg in references:
        stop.check()
        rows: list[np.ndarray] = []
        diverged = None
        try:
            keep = rows.append
            run_closed_loop(backend, params, reference_deg, seed, lambda chunk, *_, keep=keep: keep(chunk.copy()),
                            keep_log=False)  # fmt: skip
        except Diverged as exc:  # the rows before the bad tick reached `rows`
            diverged = exc.where
        log = np.concatenate(rows) if rows else np.empty((0, len(LOG_COLUMNS)))
        runs.append(RigRun(log_outcome(log, params, skip, diverged), backend.run_report().get("vent")))
    return runs


def optimise_on_rig(
    study: optuna.Study,
    backend: Backend,
    base: ExperimentConfig,
    method: Method,
    space: list[SearchParameter],
    train: list[np.ndarray],
    tune: TuneConfig,
    budget: Budget,
    seed: int,
    on_trial: Callable[[optuna.trial.FrozenTrial, optuna.trial.FrozenTrial | None], None],
    initial: dict[str, float] | None = None,
) -> int:
    """Run trials of `method` on the rig, one at a time, until the budget is spent, the first of them
    `initial` (the config's gains); returns the number made. `on_trial` is told each trial and the best so far.

    The study is worked in its storage directly: a trial takes seconds on the rig, so each
    is stored the moment it ends. Any exception (a fault, a stop signal) marks the trial
    in flight failed before it propagates.
    """
    start, made = time.perf_counter(), 0
    enqueue_initial(study, initial)
    with StopFlag() as stop:  # between runs a stop signal waits for a safe point: no trial is left half-told
        while budget_left(budget, made, start):
            stop.check()
            trial = study.ask()
            try:
                values = {p.path: trial.suggest_float(p.path, p.low, p.high, log=p.log) for p in space}
                runs = rig_runs(backend, with_parameters(base, values), method, train, seed, stop)
            except BaseException:
                study.tell(trial, state=optuna.trial.TrialState.FAIL)
                raise
            outcomes = [run.outcome for run in runs]
            trial.set_user_attr("vent", [run.vent for run in runs])
            diverged = next((o.diverged for o in outcomes if o.diverged), None)
            if diverged:
                trial.set_user_attr("diverged", f"{diverged.quantity} at t = {diverged.time_s:.3f} s")
            record_fractions(trial, outcomes)
            told = study.tell(trial, objective_value(outcomes, tune))
            on_trial(told, best_trial(study))
            made += 1
    return made
