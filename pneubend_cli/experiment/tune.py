"""One `pneubend tune`: each method tuned on the training references, then judged with the paper's gains on both sets.

Every study's first trial is the config's gains (the paper's by default), so the best
trial is never worse than them on the training references; the held-out references run
with another noise seed (`TuneRequest.test_seed`), and with `tune.test_plants` on plants
drawn around the config's (`held_out_plants`). With `repeats` > 1 each method is
tuned that many times, independently (`repeats.py`).

Writes into its directory: the study storage (SQLite by default), `best_<method>.yaml`
(a fragment `run --params` and `compare --params` accept: the best trial on the
training references over all repeats, which may be the config's gains themselves),
`trials_<method>.csv` (every repeat's trials), `studies.csv` (per method and repeat:
sampler seed, trials, wall seconds, best trial), `comparison.csv` (per method, repeat,
gains, set and reference) and `comparison.md` (means per set with intervals across
repeats), the figures `history_<method>.png`, `importance_<method>.png` (only with
enough completed trials, `sufficiency.py`) and `tuned_vs_paper.png`, and a manifest.

On the rig (a daq backend, `rig.py`) the trials and the judgement run on the backend
given, and without `--test` the judgement is on the training references only.
"""

import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import optuna
import pandas as pd

from pneubend_cli.analysis.metrics import settling_ticks
from pneubend_cli.backends.base import Backend
from pneubend_cli.config.controller import Method
from pneubend_cli.core.endings import recorded
from pneubend_cli.core.errors import InputError
from pneubend_cli.core.rundir import provenance, write_json, write_resolved_config
from pneubend_cli.core.stop_signals import StopFlag
from pneubend_cli.evaluation import evaluate, evaluation_task
from pneubend_cli.experiment.variation import PlantSample, default_variations, sample_plants
from pneubend_cli.report import write_report
from pneubend_cli.report.page import keep_figure
from pneubend_cli.tuning import report
from pneubend_cli.tuning.objective import objective_name
from pneubend_cli.tuning.repeats import repeat_seeds
from pneubend_cli.tuning.request import TuneRequest, study_name, study_record
from pneubend_cli.tuning.rig import optimise_on_rig, rig_runs
from pneubend_cli.tuning.space import config_values, with_parameters, write_fragment
from pneubend_cli.tuning.study import STUDY_FILE, create_study, open_storage, optimise, sampler_seed
from pneubend_cli.tuning.sufficiency import budget_warning, importance_note


@dataclass(frozen=True)
class TuneResult:
    tune_dir: Path
    table: pd.DataFrame
    ranking: list[str]
    best: dict[Method, dict[str, float]]
    ranked_on: str  # the set `ranking` is on: "test", or "train" if nothing is held out (`ranked_set`)
    lines: list[str]  # what the command prints under its table: budget, warnings, ranking, what best_*.yaml holds
    studies: pd.DataFrame  # one row per method and repeat: sampler seed, trials, wall seconds, best trial


def kept_trials(storage: str | None, tune_dir: Path, study: str) -> str:
    """What an early end of a tune keeps: the ended trials its storage holds, counted there (trials are told to
    the study before they are written, so a failed write keeps fewer than were shown)."""
    if storage is None and not (tune_dir / STUDY_FILE).exists():  # ended before its study file was made
        return f"no trial is kept: the study {study!r} was not made"
    try:
        summaries = optuna.get_all_study_summaries(open_storage(storage, tune_dir), include_best_trial=False)
    except Exception as exc:  # a storage that cannot be read back (a full disk, a lost server): say so
        return f"the study {study!r} could not be read back to count what it kept ({type(exc).__name__})"
    kept = sum(s.n_trials for s in summaries if s.study_name.startswith(f"{study}."))
    return f"{kept} trials are kept in the study {study!r}"


def run_tune(
    request: TuneRequest,
    tune_dir: Path,
    on_trial: Callable[[Method, int | None, str, optuna.trial.FrozenTrial, optuna.trial.FrozenTrial | None], None],
    rig: Backend | None = None,
    note: Callable[[str], None] = lambda text: None,
) -> TuneResult:
    """Tune every method of `request`: on the twin's evaluation path, or with `rig` (the opened daq backend)
    on the rig, one trial at a time (`rig.py`). `on_trial(method, repeat, objective, trial, best)` is told
    every ended trial (repeat None with one repeat), `note` each warning as it arises."""

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    storage = open_storage(request.storage, tune_dir)
    shared = request.storage is not None
    seeds = [sampler_seed(seed, shared) for seed in repeat_seeds(request.seed, request.repeats)]
    objective = objective_name(request.config.tune)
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
        "sampler_seed": seeds[0],
        "sampler_seeds": seeds,
        "repeats": request.repeats,
        "noise_seed": request.seed,
        "test_noise_seed": request.test_seed,
        "objective": objective,
        "budget": {"trials": request.budget.trials, "seconds": request.budget.seconds},
        "train": [r.name for r in request.train],
        "test": [r.name for r in request.test],
        "test_plants": request.config.tune.test_plants,
        "threads": request.threads,
    }
    write_json(tune_dir / "manifest.json", manifest)
    start = time.perf_counter()
    rows, studies, best, made, warnings, notes = [], [], {}, {}, [], []
    drawn: dict[str, str] = {}  # the figures, as the report shows them

    def warn(text: str) -> None:
        warnings.append(text)
        note(f"warning: {text}")

    def final() -> dict:
        ended = {"trials": made, "wall_time_s": time.perf_counter() - start, "warnings": warnings, "notes": notes}
        # On the rig: the last run's timing, interlock and vent report (every trial keeps its own vents).
        return ended | ({"last_run": rig.run_report()} if rig is not None else {})

    objective = objective_name(request.config.tune)
    with recorded(manifest, tune_dir / "manifest.json", final):  # a stop while the compiled loop loads is recorded too
        if rig is None:
            _warm_up(request)
            start = time.perf_counter()  # the studies' wall time, without the loading
        for method in request.methods:
            space = request.config.tune.search_space[method]
            if request.budget.trials is not None and (text := budget_warning(method.label, request.budget.trials,
                                                                             len(space))):  # fmt: skip
                warn(text)
            initial, tuned_studies = config_values(request.config, space), []
            for repeat, seed in enumerate(seeds):
                name = study_name(request.study, method, repeat, request.repeats)
                study, created = create_study(name, storage, request.config.tune.sampler, seed, request.threads > 1)
                for key, value in study_record(request.config, method).items():
                    study.set_user_attr(key, value)
                shown = None if request.repeats == 1 else repeat
                report_trial = lambda trial, best, m=method, r=shown: on_trial(m, r, objective, trial, best)  # noqa: E731
                began = time.perf_counter()
                count = _optimise(request, study, method, space, report_trial, rig, initial if created or not shared
                                  else None)  # fmt: skip
                wall_s = time.perf_counter() - began
                made[method.value] = made.get(method.value, 0) + count
                complete = [t for t in study.trials if t.state == optuna.trial.TrialState.COMPLETE]
                if not complete:
                    raise InputError(f"{method.value}: no trial completed; raise --trials or --budget-s")
                chosen = study.best_trial
                studies.append({"method": method.value, "repeat": repeat, "study": name, "sampler_seed": seed,
                                "trials": count, "completed": len(complete), "wall_s": wall_s,
                                "best_trial": chosen.number, "best_objective": chosen.value,
                                "best_is_config": chosen.params == initial})  # fmt: skip
                tuned_studies.append(study)
                rows += _judged(request, method, repeat, "tuned", with_parameters(request.config, chosen.params), rig)
            fewest = min(s["trials"] for s in studies if s["method"] == method.value)
            if request.budget.seconds is not None and (text := budget_warning(method.label, fewest, len(space))):
                warn(text)
            paper = _judged(request, method, 0, "paper", request.config, rig)
            rows += [row | {"repeat": repeat} for repeat in range(request.repeats) for row in paper]
            best[method], missing = _write_method_outputs(tune_dir, tuned_studies, method, initial, drawn)
            notes += [missing] if missing else []
        frame = pd.DataFrame(rows)
        frame.to_csv(tune_dir / "comparison.csv", index=False)
        studies_frame = pd.DataFrame(studies)
        studies_frame.to_csv(tune_dir / "studies.csv", index=False)
        table = report.summary_table(frame, studies_frame)
        ranked_on = ranked_set(request)
        ranking = report.ranking(table, ranked_on)
        worse = report.worse_than_config(table, ranked_on)
        for text in worse.values():
            warn(text + "; its best_<method>.yaml holds them all the same (the best on the training references)")
        lines = [
            report.budget_line(table, request.budget.trials, request.budget.seconds),
            *(f"warning: {text}" for text in warnings),
            *(f"note: {text}" for text in notes),
            report.ranking_line(ranking, report.agreement(frame, ranking, ranked_on), request.repeats, ranked_on),
            BEST_FILES,
        ]
        (tune_dir / "comparison.md").write_text(report.markdown_table(table, lines))
        keep_figure(report.tuned_vs_paper_figure(table, ranked_on), tune_dir / report.TUNED_VS_PAPER_PNG, drawn)
        labels = {m.label: m.value for m in request.methods}
        manifest.update(ranking=ranking, ranked_on=ranked_on, summary_lines=lines,
                        worse_than_config=[labels[label] for label in worse])  # fmt: skip
    write_report(tune_dir, drawn)
    return TuneResult(tune_dir, table, ranking, best, ranked_on, lines, studies_frame)


BEST_FILES = (
    "best_<method>.yaml: each method's best trial on the training references over all repeats "
    "(the config's gains if no trial beat them), for run --params"
)


def _warm_up(request: TuneRequest) -> None:
    """Load the compiled loop before any study's clock starts, so that no method's wall time includes it."""
    reference = request.train[0].angle_deg[: settling_ticks(request.config) + 2]  # two ticks past the window
    evaluate([evaluation_task(request.config, m, reference, request.seed) for m in request.methods], 1)


def _optimise(request: TuneRequest, study: optuna.Study, method: Method, space, report_trial, rig, initial) -> int:
    train = [r.angle_deg for r in request.train]
    if rig is None:
        return optimise(
            study, request.config, method, space, train, request.config.tune, request.budget, request.threads,
            request.seed, request.storage is not None, report_trial, initial,
        )  # fmt: skip
    return optimise_on_rig(
        study, rig, request.config, method, space, train, request.config.tune, request.budget, request.seed,
        report_trial, initial,
    )  # fmt: skip


def ranked_set(request: TuneRequest) -> str:
    """The set the methods are ranked on: the held-out references, or the training ones if there are none
    (on the rig without --test)."""
    return "test" if request.test else "train"


def _judged(request: TuneRequest, method: Method, repeat: int, gains: str, config, rig: Backend | None) -> list[dict]:
    """`config`'s gains (the paper's or a repeat's tuned ones) on every training reference with the training
    noise seed, and every held-out one with the held-out seed, or on each held-out plant (`held_out_plants`)
    with that plant's seed."""
    rows = report.comparison_rows(method, repeat, gains, "train", [r.name for r in request.train],
                                  _outcomes(request, config, method, request.train, request.seed, rig))  # fmt: skip
    plants = held_out_plants(request)
    if not plants:
        outcomes = _outcomes(request, config, method, request.test, request.test_seed, rig)
        return rows + report.comparison_rows(method, repeat, gains, "test", [r.name for r in request.test], outcomes)
    for sample in plants:
        drawn = config.model_copy(update={"plant": sample.plant})
        names = [f"{r.name}@plant{sample.index}" for r in request.test]
        outcomes = _outcomes(request, drawn, method, request.test, sample.noise_seed, rig)
        rows += report.comparison_rows(method, repeat, gains, "test", names, outcomes)
    return rows


def held_out_plants(request: TuneRequest) -> list[PlantSample]:
    """The held-out plants `tune.test_plants` asks for: drawn with robust's default variation around the
    config's plant, from the held-out seed (none: the config's plant)."""
    count = request.config.tune.test_plants
    return sample_plants(request.config.plant, default_variations(), request.test_seed, count) if count else []


def _outcomes(request: TuneRequest, config, method: Method, references, seed: int, rig: Backend | None) -> list:
    angles = [r.angle_deg for r in references]
    if rig is None:
        return evaluate([evaluation_task(config, method, a, seed) for a in angles], request.threads)
    with StopFlag() as stop:
        return [run.outcome for run in rig_runs(rig, config, method, angles, seed, stop)]


def _write_method_outputs(
    tune_dir: Path, studies: list[optuna.Study], method: Method, initial: dict, drawn: dict[str, str]
) -> tuple[dict[str, float], str | None]:
    """best_<method>.yaml (the best trial of all repeats), the trials, the history and, with enough completed
    trials, the importances (of the first repeat); returns the best parameters, and why the importances are
    not drawn (None if they are). The figures are kept in `drawn` for the report."""

    chosen_study = min(studies, key=lambda s: s.best_value)
    best = chosen_study.best_trial
    kept = "the config's gains (no trial beat them)" if best.params == initial else f"trial {best.number}"
    write_fragment(
        tune_dir / f"best_{method.value}.yaml", best.params,
        f"{method.label}: the best on the training references of study {chosen_study.study_name}: {kept}, "
        f"objective {best.value:.4g}; use with: pneubend run CONFIG -m {method.value} --params FILE",
    )  # fmt: skip
    trials = pd.concat([s.trials_dataframe().assign(repeat=k) for k, s in enumerate(studies)], ignore_index=True)
    trials.to_csv(tune_dir / f"trials_{method.value}.csv", index=False)
    keep_figure(report.history_figure(trials, method.label), tune_dir / f"history_{method.value}.png", drawn)
    complete = [t for t in studies[0].trials if t.state == optuna.trial.TrialState.COMPLETE]
    missing = importance_note(method.label, len(complete))
    if not missing:
        # PED-ANOVA needs no scikit-learn (Optuna's default fANOVA does).
        importances = optuna.importance.get_param_importances(
            studies[0], evaluator=optuna.importance.PedAnovaImportanceEvaluator()
        )
        pd.DataFrame({"parameter": list(importances), "importance": list(importances.values())}).to_csv(
            tune_dir / f"importance_{method.value}.csv", index=False
        )
        keep_figure(
            report.importance_figure(importances, method.label), tune_dir / f"importance_{method.value}.png", drawn
        )
    return best.params, missing
