"""Optuna studies: storage, sampler, and the ask-and-tell loop that feeds trials to the evaluation path in batches.

Each batch asks a few trials, evaluates all of them on every training reference, piece
by piece, and after each piece reports the objective so far: the pruner (median) stops
a trial that is already worse than the median of earlier trials at the same piece.
Finished, pruned and failed trials are in the storage as soon as they end, so Ctrl-C
(taken between pieces) loses only the batch in flight, which is marked failed.

With more than one thread the next batch is asked while the batch in flight runs, a
trial per piece: the sampler (Python, holding the GIL) beside the compiled loop (which
releases it), where it would otherwise leave the kernel threads idle. A trial so asked
sees every trial told before it, and the batch in flight as running (TPE's constant
liar); the study's asks and tells come in one order whichever of the two finishes first,
so a seed and a thread count give one study. The next batch's trials, which have not
run, are failed by Ctrl-C only in a shared study, where they are already stored; an
in-memory one's are never copied.

A study that only this process uses (the default SQLite file) is worked in memory and
the ended trials are copied to the file by a writer thread (those ended within half a
second in one transaction, `stored_trials`), while the next trials
simulate (the compiled loop releases the GIL): the sampler reads every trial at every
ask, and from SQLite that costs more than a trial's simulation. A shared study (`--storage`) is
worked in its storage directly, so that every worker sees the others' trials.
"""

import hashlib
import json
import os
import queue
import socket
import sqlite3
import threading
import time
from collections.abc import Callable
from concurrent import futures
from dataclasses import dataclass
from functools import cache
from pathlib import Path
from typing import NamedTuple

import numpy as np
import optuna
import sqlalchemy.exc
from optuna.storages.journal import JournalFileBackend, JournalStorage

from pneubend_cli.config.controller import Method
from pneubend_cli.config.experiment import ExperimentConfig
from pneubend_cli.config.tune import SearchParameter, TuneConfig
from pneubend_cli.core.errors import InputError
from pneubend_cli.core.stop_signals import StopFlag
from pneubend_cli.evaluation import Evaluation, EvaluationTask, evaluation_task
from pneubend_cli.tuning.objective import objective_value
from pneubend_cli.tuning.space import with_parameters
from pneubend_cli.tuning.stored_trials import add_trials

# Trials before the pruner may stop one.
PRUNER_STARTUP_TRIALS = 10
# Tasks one thread runs at once (`evaluation.batch`: a pair of tasks of one control period in one kernel call).
PAIR_TASKS = 2
# How long the writer thread gathers ended trials into one transaction: a transaction costs some 6 ms of
# interpreter time whatever it holds, and a crash that skips the copy on leaving loses no more than this.
COPY_EVERY_S = 0.5
# Tries to open an RDB storage whose tables another worker may be creating at the same moment.
SCHEMA_ATTEMPTS = 4
# How long a database server may take to accept a connection (libpq's connect_timeout, in whole seconds), unless
# the URL sets its own.
DATABASE_CONNECT_TIMEOUT_S = 10


@dataclass(frozen=True)
class Budget:
    trials: int | None = None  # trials this process makes
    seconds: float | None = None  # wall seconds this process spends (the batch in flight is finished)


# The study file of a tune directory when no --storage is given.
STUDY_FILE = "study.db"


def open_storage(url: str | None, out_dir: Path) -> optuna.storages.BaseStorage | str:
    """None -> an SQLite file in `out_dir`; `journal:PATH` -> a journal file (for a shared filesystem);
    anything else -> an RDB URL (`postgresql://user@host/db`, `sqlite:///file.db`)."""
    if url is None:
        return sqlite_storage(out_dir / STUDY_FILE)
    if url.startswith("journal:"):
        named = url.removeprefix("journal:")
        path = Path(named)
        if not named.strip() or path.is_dir():
            raise InputError(f"--storage {url!r}: expected journal:FILE, a file (made if missing), not a directory")
        if not path.parent.is_dir():
            raise InputError(f"--storage {url}: directory {path.parent} does not exist")
        if os.path.lexists(path) and not _is_journal(path):  # the journal appends: never to another file
            raise InputError(
                f"--storage {url}: {path} exists and is not an Optuna journal (or is not a regular file); "
                "give a new file or an existing journal"
            )
        try:
            return JournalStorage(JournalFileBackend(str(path)))
        except OSError as exc:  # not writable, not a regular file, a name too long
            raise InputError(f"--storage {url}: cannot open the journal file ({exc.strerror or exc})") from None
    if "://" not in url:
        raise InputError(f"--storage {url!r}: expected an RDB URL (postgresql://..., sqlite:///...) or journal:PATH")
    if url.rstrip("/") in ("sqlite:", "sqlite:///:memory:") or url == "sqlite:///":
        raise InputError(f"--storage {url}: an in-memory study is lost at exit; give a file (sqlite:///study.db)")
    for attempt in range(SCHEMA_ATTEMPTS):
        try:
            return optuna.storages.RDBStorage(url, engine_kwargs=_connect_args(url))
        except Exception as exc:  # the driver's own error types: a wrong host, user, database or a missing driver
            # Workers started together race to create the tables; the loser finds them made on a retry.
            if attempt + 1 == SCHEMA_ATTEMPTS or not _lost_schema_race(exc):
                problem = " ".join(str(exc).split())  # a driver's message spans lines
                raise InputError(f"--storage {url}: cannot open ({type(exc).__name__}: {problem})") from None
            time.sleep(0.5 * (attempt + 1))


def _lost_schema_race(exc: Exception) -> bool:
    """Whether `exc` is what opening a storage meets while another process creates the same tables: a table
    that already exists, or the schema version row inserted twice (a unique constraint)."""
    return isinstance(exc, sqlalchemy.exc.IntegrityError) or "already exists" in str(exc)


def _connect_args(url: str) -> dict:
    """A PostgreSQL storage gets a connect timeout (libpq has none by default: a server that accepts and never
    answers would hang the tune); others need none."""
    if not url.startswith("postgresql") or "connect_timeout=" in url:
        return {}
    return {"connect_args": {"connect_timeout": DATABASE_CONNECT_TIMEOUT_S}}


def _is_journal(path: Path) -> bool:
    """Whether `path` is a regular file that is empty or starts with a journal record (a JSON object with an
    `op_code`), as Optuna's journal file backend writes them."""
    if path.is_symlink() or not path.is_file():
        return False
    with path.open("rb") as handle:
        first = handle.readline(1 << 16)
    if not first:
        return True
    try:
        record = json.loads(first)
    except ValueError:
        return False
    return isinstance(record, dict) and "op_code" in record


def sqlite_storage(path: Path) -> optuna.storages.RDBStorage:
    """An SQLite study file in write-ahead-log mode without a sync per commit: a trial writes some thirty
    commits, which at a disk's ~10 ms per sync would cost more than its simulation. A crashed or
    interrupted process still keeps every committed trial; only a power cut may lose the last ones."""

    def connect() -> sqlite3.Connection:
        connection = sqlite3.connect(str(path), timeout=30.0, check_same_thread=False)
        connection.execute("PRAGMA journal_mode=WAL")
        connection.execute("PRAGMA synchronous=NORMAL")
        return connection

    return optuna.storages.RDBStorage(f"sqlite:///{path.resolve()}", engine_kwargs={"creator": connect})


def sampler_seed(seed: int, shared: bool) -> int:
    """The sampler's seed: `seed` itself, or with a shared storage mixed with this host and process, so that
    several workers on one study do not propose the same parameters."""
    if not shared:
        return seed
    digest = hashlib.sha256(f"{seed}:{socket.gethostname()}:{os.getpid()}".encode()).digest()
    return int.from_bytes(digest[:4], "little")


def create_study(name: str, storage, sampler: str, seed: int, parallel: bool) -> tuple[optuna.Study, bool]:
    """The study `name` in `storage`, made if new; and whether this call made it (in a shared storage only the
    process that made a study enqueues the config's gains, so that two workers do not both run them)."""
    if sampler == "cmaes":
        chosen = optuna.samplers.CmaEsSampler(seed=seed, warn_independent_sampling=False)
    else:
        chosen = optuna.samplers.TPESampler(seed=seed, constant_liar=parallel)
    pruner = optuna.pruners.MedianPruner(n_startup_trials=PRUNER_STARTUP_TRIALS, n_warmup_steps=0)
    try:
        made = optuna.create_study(study_name=name, storage=storage, sampler=chosen, pruner=pruner,
                                   direction="minimize")  # fmt: skip
        return made, True
    except optuna.exceptions.DuplicatedStudyError:
        return optuna.load_study(study_name=name, storage=storage, sampler=chosen, pruner=pruner), False


def enqueue_initial(study: optuna.Study, initial: dict[str, float] | None) -> None:
    """The config's gains as the next trial, unless the study already has a trial of them: so the best trial
    is never worse than the config's on the training references."""
    if initial is not None:
        study.enqueue_trial(initial, user_attrs={"gains": "config"}, skip_if_exists=True)


def optimise(
    study: optuna.Study,
    base: ExperimentConfig,
    method: Method,
    space: list[SearchParameter],
    train: list[np.ndarray],
    tune: TuneConfig,
    budget: Budget,
    threads: int,
    seed: int,
    shared: bool,
    on_trial: Callable[[optuna.trial.FrozenTrial, optuna.trial.FrozenTrial | None], None],
    initial: dict[str, float] | None = None,
) -> int:
    """Run trials of `method` until the budget is spent, the first of them `initial` (the config's gains, see
    `enqueue_initial`); returns the number this process made. `on_trial` is told each ended trial and the
    best so far.

    Every trial uses the same noise seed (common random numbers), so two trials differ
    only by their parameters. With more than one thread the next batch is asked a trial
    per piece while the kernel threads run the batch in flight (`_run_batch`).
    """
    per_batch = batch_trials(threads, len(train))
    working = study if shared else _in_memory_copy(study)
    enqueue_initial(working, initial)
    start, asked, made = time.perf_counter(), 0, 0
    batch: list[_Asked] = []  # the batch in flight
    upcoming: list[_Asked] = []  # the next batch's trials asked beside it

    with StopFlag() as interrupt, _Copier(study if working is not study else None) as copier:
        told = _Told(working, copier)

        def ask_into(trials: list[_Asked]) -> None:
            """Ask a trial into `trials`, if it has room for one and the budget leaves one."""
            nonlocal asked
            if len(trials) < per_batch and budget_left(budget, asked, start):
                trial = working.ask()
                asked += 1
                try:
                    trials.append(_with_tasks(trial, base, method, space, train, seed))
                except BaseException:
                    told(trial, state=optuna.trial.TrialState.FAIL)
                    raise

        beside = (lambda: ask_into(upcoming)) if threads > 1 else (lambda: None)
        try:
            while True:
                batch, upcoming = upcoming, []
                while len(batch) < per_batch and budget_left(budget, asked, start):
                    ask_into(batch)
                if not batch:
                    break
                _run_batch(batch, told, tune, threads, interrupt, beside)
                made += len(batch)
                best = best_trial(working)
                for ended in batch:
                    on_trial(told.trials[ended.trial.number], best)
        except BaseException:
            # The batch in flight is marked failed, not lost silently; the next batch's trials, which never ran,
            # only where they are already stored (a shared study): an in-memory one's are never copied.
            for trial in (a.trial for a in batch + (upcoming if working is study else [])):
                if trial.number not in told.trials:
                    told(trial, state=optuna.trial.TrialState.FAIL)
            raise
    return made


def batch_trials(threads: int, references: int) -> int:
    """Trials asked together: enough that each thread runs a pair of tasks (the kernel's fastest unit, one
    trial on one reference each), as few as that so the sampler sees the most told trials at every ask."""
    return max(1, -(-PAIR_TASKS * threads // references))


def best_trial(study: optuna.Study) -> optuna.trial.FrozenTrial | None:
    """The study's best completed trial so far, None before one completed."""
    try:
        return study.best_trial
    except ValueError:
        return None


class _Told:
    """Tell the working study how a trial ended, and have it copied to the storage."""

    def __init__(self, working: optuna.Study, copier: "_Copier"):
        self.working, self.copier = working, copier
        self.trials: dict[int, optuna.trial.FrozenTrial] = {}

    def __call__(self, trial: optuna.Trial, value: float | None = None, state=None) -> None:
        frozen = self.working.tell(trial, value, state=state)
        self.copier.put(frozen)
        self.trials[trial.number] = frozen


class _Copier:
    """Adds ended trials to a stored study from a thread of its own, those ended within COPY_EVERY_S of each other
    in one transaction; leaving the block waits until all are in."""

    def __init__(self, stored: optuna.Study | None):
        self.stored = stored
        self._queue: queue.Queue = queue.Queue()
        self._thread = threading.Thread(target=self._run, name="trial-copier", daemon=True)
        self._error: BaseException | None = None

    def __enter__(self) -> "_Copier":
        if self.stored is not None:
            self._thread.start()
        return self

    def put(self, trial: optuna.trial.FrozenTrial) -> None:
        """Queue `trial` for the storage; a write that failed ends the study here, at the next trial told."""
        if self._error is not None:
            raise self._error
        if self.stored is not None:
            self._queue.put(trial)

    def __exit__(self, *exc_info) -> None:
        if self.stored is not None:
            self._queue.put(None)
            self._thread.join()
            if self._error is not None and exc_info[0] is None:
                raise self._error

    def _run(self) -> None:
        ended = False
        while not ended:
            batch = [self._queue.get()]  # waits for the next trial, then takes those that end within COPY_EVERY_S
            until = time.monotonic() + COPY_EVERY_S
            while batch[-1] is not None and (left := until - time.monotonic()) > 0:
                try:
                    batch.append(self._queue.get(timeout=left))
                except queue.Empty:
                    break
            ended = batch[-1] is None
            trials = [trial for trial in batch if trial is not None]
            if trials and self._error is None:
                try:
                    add_trials(self.stored, trials)
                except Exception as exc:  # reported by __exit__, in the main thread
                    self._error = exc


def _in_memory_copy(study: optuna.Study) -> optuna.Study:
    working = optuna.create_study(
        sampler=study.sampler, pruner=study.pruner, direction="minimize", study_name=study.study_name
    )
    working.add_trials([t for t in study.get_trials(deepcopy=False) if t.state.is_finished()])
    return working


def budget_left(budget: Budget, made: int, start: float) -> bool:
    """Trials and seconds both left, of those the budget sets; the first trial (the config's gains) always runs,
    however short the budget in seconds, so that every study has a result."""
    if budget.trials is not None and made >= budget.trials:
        return False
    return made == 0 or budget.seconds is None or time.perf_counter() - start < budget.seconds


class _Asked(NamedTuple):
    """A trial asked of the sampler, with its parameters, and its evaluation task on each training reference."""

    trial: optuna.Trial
    tasks: list[EvaluationTask]


def _with_tasks(trial: optuna.Trial, base, method: Method, space: list[SearchParameter], train, seed: int) -> _Asked:
    """`trial` with its parameters suggested (the sampler's work) and its tasks built."""
    config = with_parameters(base, {p.path: trial.suggest_float(p.path, p.low, p.high, log=p.log) for p in space})
    return _Asked(trial, [evaluation_task(config, method, reference, seed) for reference in train])


def _run_batch(batch: list[_Asked], told, tune: TuneConfig, threads: int, interrupt, beside: Callable[[], None]):
    """Run the batch's trials piece by piece, all their tasks in one evaluation, each trial told as it ends
    (pruned, diverged or done). The kernel runs each piece on a thread of its own (`_piece_runner`), while this
    thread calls `beside` (asks the next batch's trial: the sampler, in Python, beside the compiled loop that
    releases the GIL); the trials are judged and told only after, so the order of the study's asks and tells,
    and so its trials, do not depend on which of the two finished first."""
    evaluation = Evaluation([task for asked in batch for task in asked.tasks])
    refs = len(batch[0].tasks)
    open_trials = list(range(len(batch)))
    for piece in range(1, tune.pieces + 1):
        active = np.zeros(len(evaluation.tasks), dtype=bool)
        for j in open_trials:
            active[j * refs : (j + 1) * refs] = True
        running = _piece_runner().submit(evaluation.advance, piece / tune.pieces, threads, active)
        try:
            beside()
        finally:
            futures.wait([running])
        running.result()
        outcomes = evaluation.outcomes()
        for j in list(open_trials):
            trial, mine = batch[j].trial, outcomes[j * refs : (j + 1) * refs]
            value = objective_value(mine, tune)
            diverged = next((o.diverged for o in mine if o.diverged), None)
            if diverged:
                trial.set_user_attr("diverged", f"{diverged.quantity} at t = {diverged.time_s:.3f} s")
            if diverged or piece == tune.pieces:
                record_fractions(trial, mine)
                told(trial, value)
                open_trials.remove(j)
                continue
            trial.report(value, piece)
            if trial.should_prune():
                told(trial, state=optuna.trial.TrialState.PRUNED)
                open_trials.remove(j)
        interrupt.check()
        if not open_trials:
            break


@cache
def _piece_runner() -> futures.ThreadPoolExecutor:
    """The thread that runs a batch's piece (and hands its tasks to the evaluation's threads), kept for the
    process."""
    return futures.ThreadPoolExecutor(max_workers=1, thread_name_prefix="tune-piece")


def record_fractions(trial: optuna.Trial, outcomes) -> None:
    trial.set_user_attr("clamp_fraction", max(o.clamp_fraction for o in outcomes))
    trial.set_user_attr("valve_saturated_fraction", max(o.valve_saturated_fraction for o in outcomes))
