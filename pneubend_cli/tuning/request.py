"""What one `pneubend tune` is asked to do, checked before anything is made."""

import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import optuna

from pneubend_cli.config.controller import Method
from pneubend_cli.config.experiment import ExperimentConfig
from pneubend_cli.core.errors import InputError
from pneubend_cli.core.rundir import timestamp
from pneubend_cli.references.resolve import Reference, build_reference, select_references
from pneubend_cli.tuning.space import check_paths, with_parameters
from pneubend_cli.tuning.study import Budget, open_storage

STUDY_NAME = re.compile(r"^[A-Za-z0-9_.-]{1,100}$")
# On the rig (`--allow-rig`): the most trials per method one `tune` makes, and the most wall seconds per method.
RIG_TRIALS_MAX = 20
RIG_BUDGET_S_MAX = 3600.0
REPEATS_MAX = 100


@dataclass(frozen=True)
class TuneRequest:
    config: ExperimentConfig  # its `backend`: sim (the twin) or daq (the rig, allowed)
    methods: list[Method]
    train: list[Reference]
    test: list[Reference]
    budget: Budget
    storage: str | None  # None: SQLite in the tune directory
    study: str
    threads: int
    seed: int  # the sampler's (repeat 0) and the training references' noise
    repeats: int = 1  # independent studies per method (`repeats.py`)

    @property
    def test_seed(self) -> int:
        """The held-out references' noise seed: derived from `seed`, never equal to it, so that train and test
        differ in noise as well as in reference."""
        return held_out_seed(self.seed)


def held_out_seed(seed: int) -> int:
    """The noise seed of the held-out references for training noise seed `seed`."""
    derived = int(np.random.SeedSequence(seed, spawn_key=(0,)).generate_state(1)[0])
    return derived if derived != seed else derived ^ 1


def prepare_request(
    config: ExperimentConfig,
    config_path: Path,
    methods: list[Method],
    trials: int | None,
    budget_s: float | None,
    train: list[str] | None,
    test: list[str] | None,
    storage: str | None,
    study: str | None,
    threads: int,
    seed: int | None,
    allow_rig: bool = False,
    repeats: int = 1,
) -> TuneRequest:
    """Validate the options against the config and sample the references (train: tune.train by default,
    test: the config's references; on the rig see `_check_rig`)."""
    rig = config.drives_hardware()
    if rig:
        _check_rig(allow_rig, trials, budget_s, train, threads)
        if repeats != 1:
            raise InputError(f"--repeats {repeats}: on the rig one study per method; repeat it on the twin")
        if config.tune.test_plants:
            raise InputError(f"tune.test_plants: {config.tune.test_plants}: the rig is one plant; leave it at 0")
    if trials is not None and budget_s is not None:
        raise InputError("give --trials or --budget-s, not both")
    if trials is not None and not 1 <= trials <= 100_000:
        raise InputError(f"--trials {trials}: expected 1..100000")
    if budget_s is not None and not 0 < budget_s <= 7 * 86400:
        raise InputError(f"--budget-s {budget_s:g}: expected more than 0 and at most a week (604800)")
    if not 1 <= repeats <= REPEATS_MAX:
        raise InputError(f"--repeats {repeats}: expected 1..{REPEATS_MAX}")
    if seed is not None and seed < 0:
        raise InputError(f"--seed {seed}: expected a non-negative integer")
    name = timestamp() if study is None else study
    if not STUDY_NAME.match(name):
        raise InputError(f"--study {name!r}: expected 1-100 letters, digits, '_', '.' or '-'")
    check_search_space(config, methods)
    base_dir = config_path.resolve().parent
    names = {r.name for r in config.references}
    available = [*config.references, *[r for r in config.tune.train if r.name not in names]]
    trained = _sampled(config, select_references(available, base_dir, train) if train else config.tune.train, base_dir)
    tested = (
        _sampled(config, select_references(available, base_dir, test), base_dir)
        if test
        else []
        if rig
        else _sampled(config, select_references(config.references, base_dir, None), base_dir)
    )
    if train or test:  # the defaults (tune.train, the config's references) are the config's to keep apart
        _check_held_out(trained, tested, bool(test))
    if storage is not None:  # last: a journal or SQLite file may be made by opening it, once all else is valid
        _check_resumed(open_storage(storage, Path(".")), name, methods, config, repeats)
    return TuneRequest(
        config=config,
        methods=methods,
        train=trained,
        test=tested,
        budget=_rig_budget(config.tune.trials, trials, budget_s)
        if rig
        else Budget(trials=config.tune.trials if trials is None and budget_s is None else trials, seconds=budget_s),
        storage=storage,
        study=name,
        threads=threads,
        seed=config.seed if seed is None else seed,
        repeats=repeats,
    )


def check_search_space(config: ExperimentConfig, methods: list[Method]) -> None:
    """Every search path and bound valid for the config, before any directory or study is made."""
    for method in methods:
        space = config.tune.search_space[method]
        where = f"tune.search_space.{method.value}"
        check_paths(config, space, where)
        for parameter in space:
            for bound in (parameter.low, parameter.high):
                try:
                    with_parameters(config, {parameter.path: bound})
                except InputError as exc:
                    raise InputError(f"{where}: {parameter.path} bound {bound:g} is not valid: {exc}") from None


def study_name(study: str, method: Method, repeat: int, repeats: int) -> str:
    """The name of one method's (and repeat's) study in the storage."""
    return f"{study}.{method.value}" + (f".r{repeat}" if repeats > 1 else "")


def study_record(config: ExperimentConfig, method: Method) -> dict[str, Any]:
    """What makes a study's trials comparable: its search space and objective, kept in the study's user attrs."""
    tune = config.tune
    return {
        "search_space": [p.model_dump(mode="json") for p in tune.search_space[method]],
        "objective": tune.model_dump(mode="json", include={"objective", "weights", "penalties"}),
    }


def _check_resumed(storage, study: str, methods: list[Method], config: ExperimentConfig, repeats: int) -> None:
    """A study resumed from `storage` must have the search space and objective this tune has (else its trials
    would be compared with values of another kind, or sampled on other ranges): refused naming what differs."""
    existing = set(optuna.get_all_study_names(storage))
    for method in methods:
        record = study_record(config, method)
        for repeat in range(repeats):
            name = study_name(study, method, repeat, repeats)
            if name not in existing:
                continue
            stored = optuna.load_study(study_name=name, storage=storage)
            kept = dict(stored.user_attrs)
            if "search_space" not in kept and stored.trials:  # made before the record: its trials' ranges
                distributions = stored.trials[0].distributions
                kept["search_space"] = [
                    {"path": path, "low": d.low, "high": d.high, "log": d.log} for path, d in distributions.items()
                ]
            for key, value in record.items():
                if key in kept and kept[key] != value:
                    was, now = kept[key], value
                    if isinstance(was, dict) and isinstance(now, dict):  # only the settings that differ
                        was, now = ({k: d.get(k) for k in now if was.get(k) != now.get(k)} for d in (was, now))
                    raise InputError(
                        f"--study {study}: study {name} in the storage was tuned with another {key.replace('_', ' ')} "
                        f"({was}), this tune has {now}; resume it with the same tune settings, or give a new --study"
                    )


def _check_rig(
    allow_rig: bool, trials: int | None, budget_s: float | None, train: list[str] | None, threads: int
) -> None:
    """On the rig: asked for explicitly, a bounded number of trials, only the references the user names."""
    if not allow_rig:
        raise InputError(
            "tune with backend: daq runs every trial on the real actuator; give --allow-rig to do so "
            f"(at most {RIG_TRIALS_MAX} trials per method, interlocks on, vented between runs), or tune on "
            "the twin (--backend sim, after identify with --plant plant_fit.yaml)"
        )
    if trials is not None and trials > RIG_TRIALS_MAX:
        raise InputError(f"--trials {trials}: on the rig at most {RIG_TRIALS_MAX} trials per method")
    if budget_s is not None and budget_s > RIG_BUDGET_S_MAX:
        raise InputError(f"--budget-s {budget_s:g}: on the rig at most {RIG_BUDGET_S_MAX:g} s per method")
    if not train:
        raise InputError(
            "--train: on the rig name the training references (a config reference or a CSV file); "
            "the generated tune.train references (30 s and 120 s each) are not run on the rig unasked"
        )
    if threads != 1:
        raise InputError(f"--jobs {threads}: on the rig trials run one at a time; leave --jobs out")


def _rig_budget(config_trials: int, trials: int | None, budget_s: float | None) -> Budget:
    """Trials as asked (or tune.trials), never more than RIG_TRIALS_MAX, also within a --budget-s."""
    if budget_s is not None:
        return Budget(trials=RIG_TRIALS_MAX, seconds=budget_s)
    return Budget(trials=min(config_trials, RIG_TRIALS_MAX) if trials is None else trials)


def tune_dir_for(out: Path, study: str) -> Path:
    """`out/tune_<study>`: made if new, reused if the study is resumed."""
    path = out / f"tune_{study}"
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(f"{path}: cannot create the tune directory ({exc.strerror})") from None
    return path


def _check_held_out(train: list[Reference], test: list[Reference], named: bool) -> None:
    """Refuse a held-out reference that is also a training one (by name, or tick for tick under another name or
    spelling): a ranking "on the held-out references" would then be on the training data."""
    for held_out in test:
        for trained in train:
            if held_out.name == trained.name or np.array_equal(held_out.angle_deg, trained.angle_deg):
                option = "--test" if named else "the config's references (the default --test)"
                raise InputError(
                    f"{option} {held_out.name}: also a training reference ({trained.name}); the held-out "
                    "references must differ from the ones tuned on"
                )


def _sampled(config: ExperimentConfig, references, base_dir: Path) -> list[Reference]:
    dt_s, theta_max_deg = config.controller.dt_s, config.controller.tuner.theta_max_deg
    return [build_reference(r, dt_s, theta_max_deg, base_dir) for r in references]
