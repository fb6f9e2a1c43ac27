"""`identify`, `tune` and `robust`: the library functions those commands call, with the API's arguments.

Each study writes its directory, as its command does (an identification's model file is
what `--plant` and the inverse-model controllers read; a tuning study lives in its
storage; a robustness study keeps what finished): `out` is its parent, "results" unless
told. Each returns the library's result, which names that directory.
"""

from collections.abc import Sequence
from os import PathLike
from pathlib import Path

from pneubend_cli.api.arguments import checked
from pneubend_cli.api.configs import ConfigSource, PlantSource, loaded_config, method_of
from pneubend_cli.config.controller import PAPER_METHODS, Method
from pneubend_cli.errors import InputError
from pneubend_cli.output_dirs import output_parent


@checked
def identify(
    config: ConfigSource = None,
    *,
    out: str | PathLike = "results",
    seed: int | None = None,
    overrides: Sequence[str] = (),
    plant: PlantSource = None,
):
    """Identify the actuator's hysteresis on the config's backend, as `pneubend identify` does.

    The pressure loop alone drives a slow triangle and first-order reversal curves; the
    dead zones are tabulated and every model family is fitted, the best kept on held-out data.

    Parameters
    ----------
    config : str, path, dict, ExperimentConfig or None
        As `load_config` takes it (its ``identify`` section sets the waveform and the fit).
    out : str or path
        Parent of the new identification directory.
    seed, overrides, plant
        As `simulate`'s.

    Returns
    -------
    IdentifyResult
        ``run_dir`` (holding hysteresis_model.json and, for the twin family,
        plant_fit.yaml), ``dead_zones``, ``fitting`` (every family's fit).

    Examples
    --------
    >>> import tempfile, pneubend_cli as pb
    >>> quick = ["identify.max_pressure_kpa=120", "identify.rate_kpa_s=60", "identify.cycles=2",
    ...          "identify.reversal_curves.angles_deg=[]", "identify.model=pi"]
    >>> result = pb.identify(out=tempfile.mkdtemp(), overrides=quick)
    >>> sorted(p.name for p in result.run_dir.glob("*.json"))
    ['hysteresis_model.json', 'manifest.json']
    """
    from pneubend_cli.backends.factory import make_backend
    from pneubend_cli.experiment.identify import check_identify_size, identify_on_backend
    from pneubend_cli.experiment.rundir import new_run_dir, timestamp

    loaded = loaded_config(config, _with_seed(overrides, seed), plant)
    out = output_parent(out, "out")
    check_identify_size(loaded.config, out)
    backend = make_backend(loaded.config)
    try:
        run_dir = new_run_dir(out, f"{timestamp()}_identify")
        return identify_on_backend(loaded.config, backend, run_dir, show_progress=False)
    finally:
        backend.close()


@checked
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
    jobs: int = 1,
    seed: int | None = None,
    out: str | PathLike = "results",
    overrides: Sequence[str] = (),
    plant: PlantSource = None,
):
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
    jobs : int
        Threads.
    seed : int, optional
        Seeds the sampler and the noise.
    out : str or path
        Parent of the ``tune_<study>`` directory.
    overrides, plant
        As `simulate`'s.

    Returns
    -------
    TuneResult
        ``tune_dir``, ``table`` (paper and tuned gains on the held-out references),
        ``ranking`` and ``best`` (each method's best settings).

    Examples
    --------
    >>> import tempfile, pneubend_cli as pb
    >>> short = ["tune.train=[{kind: sine, name: train, duration_s: 2}]", "tune.pieces=1"]
    >>> result = pb.tune(methods=["pid"], trials=2, test=["train"], out=tempfile.mkdtemp(), overrides=short)
    >>> result.ranking, len(result.best["pid"]), result.best["pid"]["controller.outer.kp_kpa_per_deg"] > 0
    (['PID'], 3, True)
    """
    from pneubend_cli.experiment.sweep import check_jobs
    from pneubend_cli.tuning.request import prepare_request, tune_dir_for
    from pneubend_cli.tuning.tune import check_request, run_tune

    loaded = loaded_config(config, overrides, plant)
    chosen = list(dict.fromkeys(method_of(m) for m in methods)) if methods is not None else list(PAPER_METHODS)
    request = prepare_request(
        loaded.config, loaded.anchor, chosen, trials, budget_s, _listed(train), _listed(test), storage, study,
        check_jobs(jobs), seed, False,
    )  # fmt: skip
    check_request(request)
    return run_tune(request, tune_dir_for(output_parent(out, "out"), request.study), lambda method, trial: None)


@checked
def robust(
    config: str | PathLike,
    *,
    samples: int,
    vary: Sequence[str] | None = None,
    methods: Sequence[str] | None = None,
    references: Sequence[str] | None = None,
    jobs: int | None = None,
    scheduler: str | None = None,
    seed: int | None = None,
    out: str | PathLike = "results",
    overrides: Sequence[str] = (),
    plant: PlantSource = None,
):
    """Monte Carlo over plant variation, as `pneubend robust` does: every method on the same sampled plants.

    Parameters
    ----------
    config : str or path
        The nominal config file.
    samples : int
        Plants to draw around the config's twin.
    vary : sequence of str, optional
        ``PATH=DIST`` on plant parameters, e.g. ``"plant.mechanics.damping_ratio=+-20%"``;
        the twin's documented variation if not given.
    methods : sequence of str, optional
        Methods by name; the paper's five if not given.
    references : sequence of str, optional
        Reference names of the config or CSV files; the config's first if not given.
    jobs, scheduler : optional
        Local worker processes (default: the cores), or a Dask scheduler's address instead.
    seed : int, optional
        Seeds the plants, their noise and the confidence intervals.
    out : str or path
        Parent of the new robust directory.
    overrides, plant
        As `simulate`'s.

    Returns
    -------
    RobustResult
        ``samples`` (one row per plant, reference and method), ``summary`` (medians) and
        ``ratios`` (paired ratios to each baseline, with confidence intervals).

    Examples
    --------
    >>> import tempfile, pneubend_cli as pb
    >>> one_short = ["references=[{kind: sine, name: s2, duration_s: 2}]"]
    >>> result = pb.robust("configs/paper.yaml", samples=2, methods=["pid", "two_dof"], jobs=1,
    ...                    out=tempfile.mkdtemp(), overrides=one_short)
    >>> result.summary[["trajectory", "method"]].values.tolist()
    [['s2', 'pid'], ['s2', 'two_dof']]
    """
    from pneubend_cli.experiment.progress import LazyProgress
    from pneubend_cli.experiment.robust import DEFAULT_METHODS, robust_plan, run_robust
    from pneubend_cli.experiment.rundir import new_run_dir, timestamp
    from pneubend_cli.experiment.variation import default_variations, parse_variation
    from pneubend_cli.experiment.workers import ProcessRunner, check_local_jobs, open_runner

    if not isinstance(config, str | PathLike):
        raise InputError("robust: config must be a config file (its sampled plants are rebuilt from it in workers)")
    variations = [parse_variation(text) for text in vary] if vary else default_variations()
    chosen = list(dict.fromkeys(methods or DEFAULT_METHODS))
    fragments = [Path(p) for p in ([plant] if isinstance(plant, str | PathLike) else plant or [])]
    plan = robust_plan(Path(config), list(overrides), fragments, variations, chosen, _listed(references), samples, seed)
    parent = output_parent(out, "out")
    runner = open_runner(scheduler, check_local_jobs(jobs, scheduler), ProcessRunner)
    try:
        out_dir = new_run_dir(parent, f"{timestamp()}_robust")
        return run_robust(plan, runner, out_dir, lambda total: LazyProgress("robust", total, enabled=False))
    finally:
        runner.close()


def _listed(names: Sequence[str] | None) -> list[str] | None:
    return None if names is None else [str(name) for name in names]


def _with_seed(overrides: Sequence[str], seed: int | None) -> list[str]:
    overrides = list(overrides)
    return overrides if seed is None else [*overrides, f"seed={seed}"]
