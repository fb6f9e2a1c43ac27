"""One `pneubend tune`: each method tuned on the training references, then judged with the paper's gains on both sets.

Writes into its directory: the study storage (SQLite by default), `best_<method>.yaml`
(a fragment `run --params` and `compare --params` accept), `trials_<method>.csv`,
`comparison.csv` (per method, gains, set and reference) and `comparison.md` (means per
set), the figures `history_<method>.png`, `importance_<method>.png` and
`tuned_vs_paper.png`, and a manifest.

On the rig (a daq backend, `rig.py`) the trials and the judgement run on the backend
given, and without `--test` the judgement is on the training references only.
"""

import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import optuna
import pandas as pd

from pneubend_cli.backends.base import Backend
from pneubend_cli.config.controller import Method
from pneubend_cli.errors import InputError
from pneubend_cli.evaluation import evaluate, evaluation_task
from pneubend_cli.experiment.stop_signals import StopFlag
from pneubend_cli.tuning import report
from pneubend_cli.tuning.objective import objective_name
from pneubend_cli.tuning.request import TuneRequest
from pneubend_cli.tuning.rig import optimise_on_rig, rig_runs
from pneubend_cli.tuning.space import check_paths, with_parameters, write_fragment
from pneubend_cli.tuning.study import create_study, open_storage, optimise, sampler_seed


@dataclass(frozen=True)
class TuneResult:
    tune_dir: Path
    table: pd.DataFrame
    ranking: list[str]
    best: dict[Method, dict[str, float]]
    ranked_on: str  # the set `ranking` is on: "test", or "train" if nothing is held out (`ranked_set`)


def check_request(request: TuneRequest) -> None:
    """Every search path and bound valid for the config, before any directory or study is made."""
    for method in request.methods:
        space = request.config.tune.search_space[method]
        where = f"tune.search_space.{method.value}"
        check_paths(request.config, space, where)
        for parameter in space:
            for bound in (parameter.low, parameter.high):
                try:
                    with_parameters(request.config, {parameter.path: bound})
                except InputError as exc:
                    raise InputError(f"{where}: {parameter.path} bound {bound:g} is not valid: {exc}") from None


def run_tune(
    request: TuneRequest,
    tune_dir: Path,
    on_trial: Callable[[Method, optuna.trial.FrozenTrial, str], None],
    rig: Backend | None = None,
) -> TuneResult:
    """Tune every method of `request`: on the twin's evaluation path, or with `rig` (the opened daq backend)
    on the rig, one trial at a time (`rig.py`)."""
    from pneubend_cli.experiment.endings import recorded
    from pneubend_cli.experiment.rundir import provenance, write_json, write_resolved_config
    from pneubend_cli.plots.style import save_figure
    from pneubend_cli.report import write_report

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    storage = open_storage(request.storage, tune_dir)
    shared = request.storage is not None
    seed = sampler_seed(request.seed, shared)
    write_resolved_config(tune_dir / "config.yaml", request.config)
    manifest = {
        **provenance(),
        "kind": "tune",
        "status": "running",
        "backend": request.config.backend,
        "methods": [m.value for m in request.methods],
        "study": request.study,
        "storage": request.storage or "sqlite (study.db in this directory)",
        "sampler": request.config.tune.sampler,
        "sampler_seed": seed,
        "noise_seed": request.seed,
        "budget": {"trials": request.budget.trials, "seconds": request.budget.seconds},
        "train": [r.name for r in request.train],
        "test": [r.name for r in request.test],
        "threads": request.threads,
    }
    write_json(tune_dir / "manifest.json", manifest)
    start = time.perf_counter()
    rows, best, made = [], {}, {}

    def final() -> dict:
        ended = {"trials": made, "wall_time_s": time.perf_counter() - start}
        # On the rig: the last run's timing, interlock and vent report (every trial keeps its own vents).
        return ended | ({"last_run": rig.run_report()} if rig is not None else {})

    objective = objective_name(request.config.tune)
    with recorded(manifest, tune_dir / "manifest.json", final):
        for method in request.methods:
            space = request.config.tune.search_space[method]
            study = create_study(
                f"{request.study}.{method.value}", storage, request.config.tune.sampler, seed, request.threads > 1
            )
            train = [r.angle_deg for r in request.train]

            def report_trial(trial: optuna.trial.FrozenTrial, m: Method = method) -> None:
                on_trial(m, trial, objective)

            if rig is None:
                made[method.value] = optimise(
                    study, request.config, method, space, train, request.config.tune, request.budget,
                    request.threads, request.seed, shared, report_trial,
                )  # fmt: skip
            else:
                made[method.value] = optimise_on_rig(
                    study, rig, request.config, method, space, train, request.config.tune, request.budget,
                    request.seed, report_trial,
                )  # fmt: skip
            if not any(t.state == optuna.trial.TrialState.COMPLETE for t in study.trials):
                raise InputError(f"{method.value}: no trial completed; raise --trials or --budget-s")
            best[method] = study.best_params
            rows += _judged(request, method, best[method], rig)
            _write_method_outputs(tune_dir, study, method, best[method], save_figure)
        frame = pd.DataFrame(rows)
        frame.to_csv(tune_dir / "comparison.csv", index=False)
        table = report.summary_table(frame)
        ranked_on = ranked_set(request)
        ranking = report.ranking(table, ranked_on)
        (tune_dir / "comparison.md").write_text(report.markdown_table(table, ranking, ranked_on))
        save_figure(report.tuned_vs_paper_figure(frame, ranked_on), tune_dir / "tuned_vs_paper.png")
        manifest.update(ranking=ranking, ranked_on=ranked_on)
    write_report(tune_dir)
    return TuneResult(tune_dir, table, ranking, best, ranked_set(request))


def ranked_set(request: TuneRequest) -> str:
    """The set the methods are ranked on: the held-out references, or the training ones if there are none
    (on the rig without --test)."""
    return "test" if request.test else "train"


def _judged(request: TuneRequest, method: Method, values: dict[str, float], rig: Backend | None) -> list[dict]:
    """The paper's gains (the config) and the tuned ones on every training and test reference."""
    tuned = with_parameters(request.config, values)
    rows = []
    for gains, config in (("paper", request.config), ("tuned", tuned)):
        for split, references in (("train", request.train), ("test", request.test)):
            angles = [r.angle_deg for r in references]
            if rig is None:
                outcomes = evaluate([evaluation_task(config, method, a, request.seed) for a in angles], request.threads)
            else:
                with StopFlag() as stop:
                    outcomes = [run.outcome for run in rig_runs(rig, config, method, angles, request.seed, stop)]
            rows += report.comparison_rows(method, gains, split, [r.name for r in references], outcomes)
    return rows


def _write_method_outputs(tune_dir: Path, study: optuna.Study, method: Method, values: dict, save_figure) -> None:
    best = study.best_trial
    write_fragment(
        tune_dir / f"best_{method.value}.yaml", values,
        f"{method.label}: best of study {study.study_name}, trial {best.number}, objective {best.value:.4g}; "
        f"use with: pneubend run CONFIG -m {method.value} --params FILE",
    )  # fmt: skip
    trials = study.trials_dataframe()
    trials.to_csv(tune_dir / f"trials_{method.value}.csv", index=False)
    save_figure(report.history_figure(trials, method.label), tune_dir / f"history_{method.value}.png")
    complete = [t for t in study.trials if t.state == optuna.trial.TrialState.COMPLETE]
    if len(complete) >= 2:
        # PED-ANOVA needs no scikit-learn (Optuna's default fANOVA does).
        importances = optuna.importance.get_param_importances(
            study, evaluator=optuna.importance.PedAnovaImportanceEvaluator()
        )
        pd.DataFrame({"parameter": list(importances), "importance": list(importances.values())}).to_csv(
            tune_dir / f"importance_{method.value}.csv", index=False
        )
        save_figure(report.importance_figure(importances, method.label), tune_dir / f"importance_{method.value}.png")
