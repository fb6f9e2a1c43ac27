"""`simulate` and `compare`: the closed loop on the config's backend, in memory or streamed to a directory.

`pneubend run` and `pneubend compare` call these: the same resolved config, loop wrapper
(`experiment.run.execute_run`), metrics and manifest. Only the sink differs: memory, unless ``out`` names
the parent of a new directory, which then gets the log chunk by chunk, the manifest, metrics and figures.
"""

from collections.abc import Sequence
from os import PathLike
from pathlib import Path

import numpy as np

from pneubend_cli.analysis.metrics import check_skip, skip_ticks
from pneubend_cli.api.arguments import validated
from pneubend_cli.api.configs import ConfigSource, PlantSource, Seed, configured, method_of, new_work_dir
from pneubend_cli.api.results import ARRAY_REFERENCE_FILE, Comparison, RunResult
from pneubend_cli.backends.factory import make_backend
from pneubend_cli.config.controller import INVERSE_METHODS, PAPER_METHODS, Method
from pneubend_cli.config.experiment import ExperimentConfig
from pneubend_cli.core.errors import InputError
from pneubend_cli.core.limits import IN_MEMORY_RUN_BYTES_PER_TICK
from pneubend_cli.core.output_dirs import output_parent
from pneubend_cli.core.progress import Progress, progress_of
from pneubend_cli.core.sizes import check_log_fits, check_memory, check_ticks
from pneubend_cli.experiment.inverse_model import ready_inverse_model, with_model_path
from pneubend_cli.experiment.run import DirectorySink, MemorySink, execute_run, resolve_run_config
from pneubend_cli.references.config import CsvReference, ReferenceConfig
from pneubend_cli.references.resolve import Reference, tracked_references

# A reference is a name in the config, a CSV file (t_s,angle_deg), or angles (deg), one per control tick.
ReferenceSource = str | PathLike[str] | Sequence[float] | np.ndarray
# The name of a reference given as an array.
ARRAY_REFERENCE_NAME = "array"
# The config of a reference given as an array, saved beside the run's config (`RunResult.save`).
_ARRAY_CONFIG = CsvReference(kind="csv", name=ARRAY_REFERENCE_NAME, path=Path(ARRAY_REFERENCE_FILE))
# Columns of a run's log, at most (LOG_COLUMNS and a backend's two): what a run directory's size is checked for.
LOG_WIDTH = 16


@validated
def simulate(
    config: ConfigSource = None,
    *,
    method: Method | str | None = None,
    reference: ReferenceSource | None = None,
    seed: Seed | None = None,
    overrides: Sequence[str] = (),
    plant: PlantSource = None,
    params: PlantSource = None,
    backend: str | None = None,
    out: str | PathLike[str] | None = None,
    progress: bool | Progress = False,
    keep_log: bool = True,
) -> RunResult:
    """Track one reference with one method on the config's backend (the twin by default), as `pneubend run`.

    Parameters
    ----------
    config : str, path, dict, ExperimentConfig or None
        As `load_config` takes it; None: the paper's defaults and shipped references.
    method : str or Method, optional
        ``"pid"``, ``"ff_static"``, ``"ff_adaptive"``, ``"fb_adaptive"`` or ``"two_dof"``
        (or an inverse-model method); the config's if not given.
    reference : str, path or array, optional
        A reference name of the config, a CSV file (``t_s,angle_deg``), or the reference
        angles in deg, one per control tick (``config.controller.dt_s`` apart); the
        config's first reference if not given.
    seed : int, optional
        Seeds the twin's sensor noise; the config's if not given.
    overrides : sequence of str
        ``PATH=VALUE`` settings, as ``--set``.
    plant : path or list of paths, optional
        Plant fragments (``plant:`` YAML files), as ``--plant``.
    params : path or list of paths, optional
        Settings files (a ``best_<method>.yaml`` of `tune`), as ``--params``.
    backend : str, optional
        ``"sim"`` or ``"daq"``, over the config's, as ``--backend``.
    out : str or path, optional
        The parent of a new run directory to stream the run into, as ``pneubend run
        --out``; an inverse-model method without a model file then identifies the twin
        first (cached under it). None: in memory, nothing written.
    progress : bool or Progress
        True draws a progress bar on stderr for a run longer than a second.
    keep_log : bool
        False: the run directory keeps no log (and no figures), only what its metrics need,
        as ``--no-log``; the metrics use every tick either way. The config's ``log`` section
        says how a kept log is written (``every``, ``format``).

    Returns
    -------
    RunResult
        Its log, metrics, config and manifest; with ``out``, ``directory`` is the run
        directory and ``log`` is read from its log file on first use.

    Raises
    ------
    InputError
        A bad config, method, reference, seed or ``out``, named, before anything is written.
    pneubend_cli.core.errors.Diverged
        The loop's state left physics (in memory the log up to it is lost; a run directory keeps it).

    Examples
    --------
    A 2 s rise and fall of the reference, with and without the adaptive gains:

    >>> import numpy as np, pneubend_cli as pb
    >>> t_s = np.arange(1000) * 0.002              # 2 s at the control rate, 500 Hz
    >>> wave = 15 - 10 * np.cos(np.pi * t_s)       # 5 -> 25 -> 5 deg
    >>> pid = pb.simulate(method="pid", reference=wave)
    >>> two_dof = pb.simulate(method="two_dof", reference=wave)
    >>> round(pid.metrics.rmse_deg, 2), round(two_dof.metrics.rmse_deg, 2)
    (2.56, 2.02)
    >>> pid.log[["t_s", "ref_deg", "angle_deg", "pressure_kpa", "valve_v"]].iloc[500].round(2).tolist()
    [1.0, 25.0, 25.22, 85.36, 5.11]
    """
    shown = progress_of(progress)
    loaded = configured(config, overrides, plant, params, backend, seed)
    base = loaded.config
    ((ref_config, built),) = _references(
        base, loaded.base_dir, [base.references[0].name if reference is None else reference]
    )
    chosen = _method(method, base)
    base = _inverse_model_ready(base, [chosen], out, shown)
    out_dir = _out_dir(out, built.angle_deg.size, f"run of {built.name!r}")
    run_config = resolve_run_config(base, ref_config, chosen, base.seed)
    run_backend = make_backend(run_config)
    try:
        stem = f"{chosen.value}_{built.name}"
        run_dir = None if out_dir is None else new_work_dir(out_dir, stem, shown, run_backend)
        sink = MemorySink() if run_dir is None else DirectorySink(run_dir, keep_log=keep_log)
        with shown.bar("run", built.angle_deg.size) as bar:
            outcome = execute_run(run_config, run_backend, built, sink, bar)
    finally:
        run_backend.close()
    return RunResult.of(outcome)


@validated
def compare(
    config: ConfigSource = None,
    *,
    methods: Sequence[Method | str] | None = None,
    references: Sequence[ReferenceSource] | None = None,
    seed: Seed | None = None,
    overrides: Sequence[str] = (),
    plant: PlantSource = None,
    params: PlantSource = None,
    backend: str | None = None,
    model: str | PathLike[str] | None = None,
    out: str | PathLike[str] | None = None,
    progress: bool | Progress = False,
    keep_log: bool = True,
) -> Comparison:
    """Each method on each reference, the same seed (the same sensor noise) for all, as `pneubend compare`.

    Parameters
    ----------
    config : str, path, dict, ExperimentConfig or None
        As `load_config` takes it; None: the paper's defaults and shipped references.
    methods : sequence of str or Method, optional
        The methods to compare, in this order; the paper's five if not given, and the two
        inverse-model methods after them when the config names a model file (or ``model``).
    references : sequence, optional
        Each as `simulate`'s ``reference`` (a name, a CSV file or an array); every
        reference of the config if not given. A name given twice runs once.
    seed, overrides, plant, params, backend, progress
        As `simulate`'s.
    model : str or path, optional
        A ``hysteresis_model.json`` for the inverse-model methods, as ``--model``.
    out : str or path, optional
        The parent of a new compare directory (a run directory per run, the summary tables,
        figures, report.html), as ``pneubend compare --out``. None: in memory.
    keep_log : bool
        False: the run directories keep no log and the compare directory no figures, as
        ``--no-log`` (the tables, metrics and report stay).

    Returns
    -------
    Comparison
        ``.runs``, ``.table`` (the metric summary), ``.plot(kind)``, ``.save(dir)``;
        ``.directory`` with ``out``.

    Examples
    --------
    >>> import numpy as np, pneubend_cli as pb
    >>> comparison = pb.compare(methods=["pid", "ff_static"], references=[np.full(1000, 20.0)])
    >>> comparison.table[["reference", "method"]].values.tolist()
    [['array', 'pid'], ['array', 'ff_static']]
    """
    from pneubend_cli.experiment.compare import run_compare  # matplotlib (report.html's figures): not for simulate

    shown = progress_of(progress)
    loaded = configured(config, overrides, plant, params, backend, seed)
    base = loaded.config
    if references is not None and not len(references):
        raise InputError("references: an empty list; give at least one reference, or None for all the config's")
    tracked = _references(base, loaded.base_dir, references)
    if model is not None:
        base = with_model_path(base, Path(model))
    if methods is None:
        chosen = [*PAPER_METHODS, *(INVERSE_METHODS if base.controller.inverse_model.path is not None else ())]
    else:
        chosen = list(dict.fromkeys(_method(m, base) for m in methods))
    if not chosen:
        raise InputError("methods: an empty list; give at least one method, or None for all five")
    if model is not None and not any(m.inverse_feedforward for m in chosen):
        raise InputError(
            f"model (--model) {model}: only the inverse-model methods use it, and methods (-m) lists none; "
            f"add {' or '.join(m.value for m in INVERSE_METHODS)}, or drop the model"
        )
    base = _inverse_model_ready(base, chosen, out, shown)
    ticks = sum(built.angle_deg.size for _, built in tracked) * len(chosen)
    out_dir = _out_dir(out, ticks, f"compare of {len(chosen)} methods on {len(tracked)} references")
    compare_backend = make_backend(base)
    try:
        compare_dir = None if out_dir is None else new_work_dir(out_dir, "compare", shown, compare_backend)
        result = run_compare(base, compare_backend, tracked, chosen, compare_dir, shown, keep_log)
    finally:
        compare_backend.close()
    runs = {(run.reference, run.method.value): RunResult.of(run) for run in result.runs}
    return Comparison(runs, base, result.manifest, compare_dir)


def _inverse_model_ready(
    config: ExperimentConfig, methods: list[Method], out: str | PathLike[str] | None, shown: Progress
) -> ExperimentConfig:
    """`config` with a checked inverse model if a method needs one: its file, or (writing under `out`) the
    twin identified first or its cached model."""
    if not any(m.inverse_feedforward for m in methods):
        return config
    return ready_inverse_model(config, None if out is None else Path(out), shown.note)


def _out_dir(out: str | PathLike[str] | None, ticks: int, what: str) -> Path | None:
    """The parent directory to write under, its disk checked for a log of `ticks` rows; None: in memory, the
    memory checked for the log instead."""
    if out is None:
        check_memory(ticks * IN_MEMORY_RUN_BYTES_PER_TICK, f"{what} kept in memory (no out)")
        return None
    out_dir = output_parent(out, "out")
    check_log_fits(ticks, LOG_WIDTH, out_dir, what)
    return out_dir


def _method(method: Method | str | None, config: ExperimentConfig) -> Method:
    return config.controller.method if method is None else method_of(method)


def _references(
    config: ExperimentConfig, base_dir: Path, sources: Sequence[ReferenceSource] | None
) -> list[tuple[ReferenceConfig, Reference]]:
    """Each reference's config (for the run's resolved config) and its angles at the control rate, each
    checked to outlast the settling window (metrics.skip_s): names and CSV files selected together (a name
    given twice runs once; None: all the config's), arrays each as its own reference."""
    dt_s, theta_max_deg = config.controller.dt_s, config.controller.tuner.theta_max_deg
    if sources is None or all(isinstance(source, str | PathLike) for source in sources):
        choices = None if sources is None else [str(source) for source in sources]
        tracked = tracked_references(config.references, base_dir, choices, dt_s, theta_max_deg)
    else:
        tracked = []
        for source in sources:
            if isinstance(source, str | PathLike):
                tracked += tracked_references(config.references, base_dir, [str(source)], dt_s, theta_max_deg)
            else:
                angles = _angles(source, dt_s, theta_max_deg)
                tracked.append(
                    (_ARRAY_CONFIG, Reference(ARRAY_REFERENCE_NAME, angles, f"array of {angles.size} angles"))
                )
        names = [built.name for _, built in tracked]
        if len(set(names)) != len(names):
            raise InputError(f"references: expected distinct names, got {names}")
    for _, built in tracked:
        check_skip(skip_ticks(config.metrics.skip_s, dt_s), built.angle_deg.size, built.name, config.metrics.skip_s)
    return tracked


def _angles(source: Sequence[float] | np.ndarray, dt_s: float, theta_max_deg: float) -> np.ndarray:
    """A reference given tick by tick (its type validated: numbers, or an array), checked as angles."""
    check_ticks(source.size if isinstance(source, np.ndarray) else len(source), dt_s, "reference (one angle per tick)")
    if isinstance(source, np.ndarray) and source.dtype.kind not in "iuf":
        raise InputError(f"reference: an array of {source.dtype}; expected an array of real numbers (deg)")
    angles = np.array(source, dtype=np.float64)
    if angles.ndim != 1 or angles.size == 0:
        raise InputError(f"reference: expected a 1-D array of angles (deg), one per tick; got shape {angles.shape}")
    bad = np.flatnonzero(~np.isfinite(angles) | (angles < 0.0) | (angles > theta_max_deg))
    if bad.size:
        k = int(bad[0])
        raise InputError(
            f"reference[{k}] = {angles[k]:g}: outside [0, {theta_max_deg:g}] deg (controller.tuner.theta_max_deg); "
            f"{bad.size} values outside"
        )
    return angles
