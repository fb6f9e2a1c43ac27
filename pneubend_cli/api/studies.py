"""`identify`, `tune` and `robust`: the library functions those commands call, with the API's arguments.

Each study writes its directory under ``out`` (``results`` if None), as its command does, and returns its
result (`study_results`), which names that directory. The arguments every API function shares mean the
same everywhere and default the same.
"""

from collections.abc import Sequence
from dataclasses import replace
from os import PathLike
from pathlib import Path

from pneubend_cli.api.arguments import validated
from pneubend_cli.api.configs import (
    ConfigSource,
    PlantSource,
    Seed,
    configured,
    method_of,
    new_work_dir,
)
from pneubend_cli.api.study_results import STUDY_UNITS, IdentifyResult, RobustResult, TuneResult
from pneubend_cli.backends.factory import make_backend
from pneubend_cli.config.controller import PAPER_METHODS, Method
from pneubend_cli.core.errors import InputError, only_with
from pneubend_cli.core.output_dirs import output_parent
from pneubend_cli.core.progress import Progress, progress_of
from pneubend_cli.core.rundir import new_run_dir, timestamp
from pneubend_cli.core.sizes import check_study_limit
from pneubend_cli.experiment import identify as identify_study
from pneubend_cli.experiment.inverse_model import ready_inverse_model
from pneubend_cli.experiment.robust import DEFAULT_METHODS, INVERSE_METHOD_NAMES, robust_plan, run_robust
from pneubend_cli.experiment.sweep import check_jobs, default_jobs
from pneubend_cli.experiment.variation import default_variations, parse_variation
from pneubend_cli.experiment.workers import ProcessRunner, check_local_jobs, open_runner
from pneubend_cli.identification.record import read_identification_csv, twin_misfit

# Where a study writes when `out` is None: a directory of the working directory, as the commands' --out.
DEFAULT_OUT = "results"


@validated
def identify(
    config: ConfigSource = None,
    *,
    out: str | PathLike[str] | None = None,
    seed: Seed | None = None,
    overrides: Sequence[str] = (),
    plant: PlantSource = None,
    backend: str | None = None,
    from_csv: str | PathLike[str] | None = None,
    input_col: str | None = None,
    output_col: str | None = None,
    time_col: str | None = None,
    time_unit: str | None = None,
    held_out_from: float | None = None,
    progress: bool | Progress = False,
) -> IdentifyResult:
    """Identify the actuator's hysteresis on the config's backend, or in a CSV, as `pneubend identify` does.

    The pressure loop alone drives a slow triangle and first-order reversal curves; the
    dead zones are tabulated and every model family is fitted, the best kept on held-out
    data. With ``from_csv`` the same analysis runs on an input/output pair recorded elsewhere.

    Parameters
    ----------
    config : str, path, dict, ExperimentConfig or None
        As `load_config` takes it (its ``identify`` section sets the waveform and the fit).
    out : str or path, optional
        Parent of the new identification directory; ``results`` if None.
    seed, overrides, plant, backend, progress
        As `simulate`'s (seed and backend drive a backend: not with ``from_csv``).
    from_csv : str or path, optional
        A CSV to fit instead of driving a backend, with its ``input_col`` (pressure, any
        unit) and ``output_col`` (angle), optionally ``time_col`` in ``time_unit`` (s, ms
        or us; default the unit its name carries, ``time_ms``, else s) and
        ``held_out_from`` (the time, or row, from which rows are held out).

    Returns
    -------
    IdentifyResult
        ``directory`` (holding hysteresis_model.json and, for the twin family,
        plant_fit.yaml), ``table`` (the dead zones), ``families`` (every family's fit).

    Examples
    --------
    >>> import tempfile, pneubend_cli as pb
    >>> quick = ["identify.max_pressure_kpa=120", "identify.rate_kpa_s=60", "identify.cycles=2",
    ...          "identify.reversal_curves.angles_deg=[]", "identify.model=pi"]
    >>> result = pb.identify(out=tempfile.mkdtemp(), overrides=quick)
    >>> sorted(p.name for p in result.directory.glob("*.json"))
    ['hysteresis_model.json', 'manifest.json']
    """
    shown = progress_of(progress)
    parent = output_parent(DEFAULT_OUT if out is None else out, "out")
    if from_csv is None:
        identify_config = configured(config, overrides, plant, None, backend, seed).config
        csv_options = {"--input-col": input_col, "--output-col": output_col, "--time-col": time_col,
                       "--time-unit": time_unit, "--held-out-from": held_out_from}  # fmt: skip
        only_with("--from-csv FILE", False, csv_options)
        identify_study.check_identify_size(identify_config, parent)
        identify_backend = make_backend(identify_config)
        try:
            run_dir = new_work_dir(parent, "identify", shown, identify_backend)
            analysis = identify_study.identify_on_backend(
                identify_config, identify_backend, run_dir, show_progress=shown.bars
            )
        finally:
            identify_backend.close()
        return IdentifyResult(analysis.run_dir, analysis)
    if backend is not None or seed is not None:
        raise InputError("backend and seed drive a backend; from_csv fits recorded data instead")
    csv_config = configured(config, overrides, plant, None, None).config
    if not input_col or not output_col:
        raise InputError("--from-csv needs --input-col NAME and --output-col NAME")
    if time_unit and not time_col:
        raise InputError("--time-unit gives the unit of --time-col NAME; without a time column rows are samples")
    path, settings = Path(from_csv), csv_config.identify
    identify_study.check_identify_csv_file(path)
    time_unit = identify_study.time_unit_of(time_col, time_unit) if time_col else "s"
    record = read_identification_csv(
        path, input_col, output_col, time_col, held_out_from, settings.min_reversal_swing_fraction, time_unit
    )
    identify_study.check_identify_samples(record.pressure_kpa.size, f"{path}: {record.pressure_kpa.size:,} rows")
    if settings.model == "twin":
        fitted = ~record.held_out
        misfit = twin_misfit(input_col, output_col, record.pressure_kpa[fitted], record.angle_deg[fitted])
        if misfit:
            raise InputError(f"--model twin: {misfit}")
    source = identify_study.CsvSource(path, input_col, output_col, time_col, held_out_from, time_unit)
    run_dir = new_work_dir(parent, f"identify_{path.stem}", shown)
    analysis = identify_study.identify_from_csv(csv_config, record, source, run_dir)
    return IdentifyResult(analysis.run_dir, analysis, analysis.columns.units(analysis.signals) | STUDY_UNITS)


@validated
def tune(
    config: ConfigSource = None,
    *,
    methods: Sequence[Method | str] | None = None,
    trials: int | None = None,
    budget_s: float | None = None,
    train: Sequence[str] | None = None,
    test: Sequence[str] | None = None,
    storage: str | None = None,
    study: str | None = None,
    jobs: int | None = None,
    seed: Seed | None = None,
    out: str | PathLike[str] | None = None,
    overrides: Sequence[str] = (),
    plant: PlantSource = None,
    params: PlantSource = None,
    backend: str | None = None,
    allow_rig: bool = False,
    repeats: int = 1,
    progress: bool | Progress = False,
) -> TuneResult:
    """Tune each method's gains on the twin with the same budget (Optuna), as `pneubend tune` does.

    Parameters
    ----------
    config : str, path, dict, ExperimentConfig or None
        As `load_config` takes it (its ``tune`` section: objective, search space, training references).
    methods : sequence of str or Method, optional
        The methods to tune; all five if not given.
    trials, budget_s : optional
        Trials per method, or wall seconds per method instead; ``tune.trials`` if neither.
    train, test : sequence of str, optional
        Reference names (of the config or ``tune.train``) or CSV files to tune on, and to
        judge on; ``tune.train`` and the config's references if not given.
    storage, study : str, optional
        An Optuna storage URL (``sqlite:///FILE``, ``journal:FILE``, ``postgresql://...``) and
        a study name (the same name resumes it).
    jobs : int, optional
        Threads; None: one per core (one on the rig).
    seed : int, optional
        Seeds the sampler (repeat 0; the other repeats' seeds are derived from it) and the training
        references' noise; the held-out references' noise seed is derived from it.
    out : str or path
        Parent of the ``tune_<study>`` directory.
    overrides, plant, params, backend, progress
        As `simulate`'s; ``progress`` is also told each finished trial (`Progress.trial`).
    allow_rig : bool
        With the ``daq`` backend: run the trials on the real rig (one at a time, through
        the interlocks, vented after every run, on the ``train`` references named).
    repeats : int
        Independent studies per method (other sampler seeds); the table gives the mean and
        the 95 % t interval across them, and how often the ranking held.

    Returns
    -------
    TuneResult
        ``tune_dir``, ``table`` (per method and set: paper gains, tuned mean and interval,
        repeats in which tuned was worse, trials and wall seconds), ``ranking``, ``best``
        (each method's best settings on the training references), ``lines`` (budget,
        warnings, ranking as the command prints them) and ``studies`` (one row per study).

    Examples
    --------
    >>> import tempfile, pneubend_cli as pb
    >>> short = ["tune.train=[{kind: sine, name: train, duration_s: 2}]", "tune.pieces=1",
    ...          "references=[{kind: sine, name: held, duration_s: 3}]"]
    >>> result = pb.tune(methods=["pid"], trials=2, test=["held"], out=tempfile.mkdtemp(), overrides=short)
    >>> result.ranking, len(result.best["pid"]), result.best["pid"]["controller.outer.kp_kpa_per_deg"] > 0
    (['PID'], 3, True)
    """
    from pneubend_cli.experiment.tune import kept_trials, run_tune  # Optuna (seconds): for tune alone
    from pneubend_cli.tuning.request import prepare_request, tune_dir_for

    shown = progress_of(progress)
    loaded = configured(config, overrides, plant, params, backend)
    chosen: list[Method] = (
        list(dict.fromkeys(method_of(m) for m in methods)) if methods is not None else list(PAPER_METHODS)
    )
    untunable = [m.value for m in chosen if m.inverse_feedforward]
    if untunable:
        raise InputError(f"--method {untunable[0]}: tune searches the paper's five methods' gains only")
    on_rig = loaded.config.drives_hardware()
    threads = check_jobs(jobs if jobs is not None else 1 if on_rig else default_jobs())
    request = prepare_request(
        loaded.config, loaded.anchor, chosen, trials, budget_s, _listed(train), _listed(test), storage, study,
        threads, seed, allow_rig, repeats,
    )  # fmt: skip
    rig = make_backend(loaded.config) if on_rig else None  # the boards opened: InputError if they cannot be
    try:
        tune_dir = tune_dir_for(output_parent(DEFAULT_OUT if out is None else out, "out"), request.study)
        shown.started(tune_dir, rig, kept=lambda: kept_trials(request.storage, tune_dir, request.study))
        tuned = run_tune(request, tune_dir, shown.trial, rig, shown.note)
    finally:
        if rig is not None:
            rig.close()
    return TuneResult(
        tuned.tune_dir, tuned.table, tuned.ranking, tuned.best, tuned.ranked_on, tuned.lines, tuned.studies
    )


@validated
def robust(
    config: ConfigSource = None,
    *,
    samples: int,
    vary: Sequence[str] | None = None,
    methods: Sequence[Method | str] | None = None,
    references: Sequence[str] | None = None,
    jobs: int | None = None,
    scheduler: str | None = None,
    seed: Seed | None = None,
    out: str | PathLike[str] | None = None,
    overrides: Sequence[str] = (),
    plant: PlantSource = None,
    progress: bool | Progress = False,
) -> RobustResult:
    """Monte Carlo over plant variation, as `pneubend robust` does: every method on the same sampled plants.

    Parameters
    ----------
    config : str, path, dict, ExperimentConfig or None
        As `load_config` takes it: the nominal config; None: the paper's.
    samples : int
        Plants to draw around the config's twin.
    vary : sequence of str, optional
        ``PATH=DIST`` on plant parameters, e.g. ``"plant.mechanics.damping_ratio=+-20%"``;
        the twin's documented variation if not given.
    methods : sequence of str or Method, optional
        The methods to run; the paper's five if not given.
    references : sequence of str, optional
        Reference names of the config or CSV files; the config's first if not given.
    jobs, scheduler : optional
        Local worker processes (None: one per core), or a Dask scheduler's address instead.
    seed : int, optional
        Seeds the plants and their noise (the order-statistic intervals need no seed).
    out : str or path
        Parent of the new robust directory (and of the inverse-model methods' cached
        identification of the nominal twin, if they need one); ``results`` if None.
    overrides, plant, progress
        As `simulate`'s. A study of more than 100000 runs (samples x references x
        methods) is refused (the limit ``MAX_STUDY_RUNS``); ``progress`` is told the size
        first (`Progress.planned`), and may refuse it.

    Returns
    -------
    RobustResult
        ``directory``, ``table`` (medians per reference and method), ``samples`` (one row
        per plant, reference and method) and ``ratios`` (paired ratios to each baseline,
        with confidence intervals).

    Examples
    --------
    >>> import tempfile, pneubend_cli as pb
    >>> one_short = ["references=[{kind: sine, name: s2, duration_s: 2}]"]
    >>> result = pb.robust(samples=2, methods=["pid", "two_dof"], jobs=1, out=tempfile.mkdtemp(),
    ...                    overrides=one_short)
    >>> result.table[["reference", "method"]].values.tolist()
    [['s2', 'pid'], ['s2', 'two_dof']]
    """

    shown = progress_of(progress)
    loaded = configured(config, overrides, plant, None, None)
    variations = [parse_variation(text) for text in vary] if vary else default_variations()
    names = [m.value if isinstance(m, Method) else m for m in methods] if methods else DEFAULT_METHODS
    chosen = list(dict.fromkeys(names))
    local_jobs = check_local_jobs(jobs, scheduler)
    plan = robust_plan(loaded.config, loaded.base_dir, variations, chosen, _listed(references), samples, seed)
    parent = output_parent(DEFAULT_OUT if out is None else out, "out")
    if any(name in INVERSE_METHOD_NAMES for name in chosen):  # identified once, on the nominal plant
        plan = replace(plan, nominal=ready_inverse_model(plan.nominal, parent, shown.note))
    shown.note(
        f"robust: {samples} plants x {len(plan.references)} references x {len(chosen)} methods = {plan.runs} runs"
    )
    check_study_limit(plan.runs, "robust")
    shown.planned("robust", plan.runs)
    runner = open_runner(scheduler, local_jobs, ProcessRunner)
    try:
        out_dir = new_run_dir(parent, f"{timestamp()}_robust")
        shown.started(out_dir, kept=f"finished runs are in {out_dir / 'partial_samples.csv'}")
        study = run_robust(plan, runner, out_dir, lambda total: shown.bar("robust", total))
    finally:
        runner.close()
    return RobustResult(out_dir, study.summary, study.samples, study.ratios)


def _listed(names: Sequence[str] | None) -> list[str] | None:
    return None if names is None else list(names)
