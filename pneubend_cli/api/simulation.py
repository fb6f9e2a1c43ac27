"""`simulate` and `compare`: the closed loop on the twin, in memory, through the experiment's own loop.

A run here is what `pneubend run` does without the files: the same resolved config, the
same compiled loop (`experiment.closed_loop.run_closed_loop`), the same metrics and the
same manifest fields. `RunResult.save` then writes them through the run's own writers,
so a saved result and a `pneubend run` directory of the same run hold the same log.csv.
"""

import time
from collections.abc import Sequence
from os import PathLike
from pathlib import Path

import numpy as np

from pneubend_cli.analysis.metrics import RunningMetrics
from pneubend_cli.api.arguments import checked
from pneubend_cli.api.configs import ConfigSource, PlantSource, loaded_config, method_of
from pneubend_cli.api.results import ARRAY_REFERENCE_FILE, Comparison, RunResult, with_units
from pneubend_cli.backends.base import Backend
from pneubend_cli.config.controller import PAPER_METHODS, Method
from pneubend_cli.config.experiment import ExperimentConfig
from pneubend_cli.config.references import CsvReference, ReferenceConfig
from pneubend_cli.errors import InputError
from pneubend_cli.experiment.closed_loop import prepare_loop, run_closed_loop
from pneubend_cli.experiment.endings import ending_of
from pneubend_cli.experiment.log_schema import LOG_COLUMNS
from pneubend_cli.experiment.run import LoopTime, resolve_run_config, run_final, run_manifest, run_params
from pneubend_cli.references.resolve import Reference, build_reference, select_references

# A reference is a name in the config, a CSV file (t_s,angle_deg), or angles (deg), one per control tick.
ReferenceSource = str | PathLike | Sequence[float] | np.ndarray
# The name of a reference given as an array.
ARRAY_REFERENCE_NAME = "array"


@checked
def simulate(
    config: ConfigSource = None,
    *,
    method: Method | str | None = None,
    reference: ReferenceSource | None = None,
    seed: int | None = None,
    overrides: Sequence[str] = (),
    plant: PlantSource = None,
) -> RunResult:
    """Track one reference with one method on the config's backend (the twin by default), in memory.

    Parameters
    ----------
    config : str, path, dict, ExperimentConfig or None
        As `load_config` takes it; None: the paper's defaults and shipped references.
    method : str or Method, optional
        ``"pid"``, ``"ff_static"``, ``"ff_adaptive"``, ``"fb_adaptive"`` or ``"two_dof"``;
        the config's if not given.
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

    Returns
    -------
    RunResult
        Its log, metrics, config and manifest; nothing is written until ``save``.

    Raises
    ------
    InputError
        A bad config, method, reference or seed, named.
    pneubend_cli.errors.Diverged
        The loop's state left physics (the log up to it is lost in memory: save none).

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
    loaded = loaded_config(config, overrides, plant)
    run_config = _with_seed(loaded.config, seed)
    ref_config, built = _reference(run_config, loaded.base_dir, reference)
    run_config = resolve_run_config(run_config, ref_config, _method(method, run_config), run_config.seed)
    backend = _backend(run_config)
    try:
        return run_in_memory(run_config, backend, built)
    finally:
        backend.close()


@checked
def compare(
    config: ConfigSource = None,
    *,
    methods: Sequence[Method | str] | None = None,
    references: Sequence[ReferenceSource] | None = None,
    seed: int | None = None,
    overrides: Sequence[str] = (),
    plant: PlantSource = None,
) -> Comparison:
    """Each method on each reference, the same seed (the same sensor noise) for all, in memory.

    Parameters
    ----------
    config : str, path, dict, ExperimentConfig or None
        As `load_config` takes it; None: the paper's defaults and shipped references.
    methods : sequence of str or Method, optional
        The methods to compare, in this order; all five if not given.
    references : sequence, optional
        Each as `simulate`'s ``reference`` (a name, a CSV file or an array); every
        reference of the config if not given.
    seed, overrides, plant
        As `simulate`'s.

    Returns
    -------
    Comparison
        ``.runs``, ``.table`` (the metric summary), ``.plot(kind)``, ``.save(dir)``.

    Examples
    --------
    >>> import numpy as np, pneubend_cli as pb
    >>> comparison = pb.compare(methods=["pid", "ff_static"], references=[np.full(1000, 20.0)])
    >>> comparison.table[["trajectory", "method"]].values.tolist()
    [['array', 'pid'], ['array', 'ff_static']]
    """
    from pneubend_cli.experiment.compare import compare_final, compare_manifest  # loads report.html's writers

    loaded = loaded_config(config, overrides, plant)
    base = _with_seed(loaded.config, seed)
    chosen = [_method(m, base) for m in methods] if methods is not None else list(PAPER_METHODS)
    chosen = list(dict.fromkeys(chosen))
    if not chosen:
        raise InputError("methods: an empty list; give at least one method, or None for all five")
    sources = references if references is not None else [r.name for r in base.references]
    tracked = [_reference(base, loaded.base_dir, source) for source in sources]
    names = [built.name for _, built in tracked]
    if not tracked or len(set(names)) != len(names):
        raise InputError(f"references: expected one or more with distinct names, got {names}")
    manifest = compare_manifest(base, chosen, names, base.seed)
    wall_start = time.perf_counter()
    backend = _backend(base)
    runs: dict[tuple[str, str], RunResult] = {}
    try:
        for ref_config, built in tracked:
            for method in chosen:
                run_config = resolve_run_config(base, ref_config, method, base.seed)
                runs[built.name, method.value] = run_in_memory(run_config, backend, built)
    finally:
        backend.close()
    ticks = sum(len(run.log) for run in runs.values())
    run_names = [f"{reference}_{method}" for reference, method in runs]
    manifest.update(compare_final(run_names, len(runs), ticks, base, wall_start))
    manifest.update(_completed())
    return Comparison(runs, base, manifest)


def run_in_memory(config: ExperimentConfig, backend: Backend, reference: Reference) -> RunResult:
    """`experiment.run.execute_run` without files: the same loop, metrics and manifest fields, the log kept.

    `config` is resolved (its method, seed and reference); the caller owns the backend.
    """
    manifest = run_manifest(config, reference)
    wall_start = time.perf_counter()
    loop_time = LoopTime()
    params = run_params(config, reference)
    loop_time.compile_s = prepare_loop(backend, params)
    running = RunningMetrics()
    ref_col, angle_col = LOG_COLUMNS.index("ref_deg"), LOG_COLUMNS.index("angle_deg")
    chunk_clock = [time.perf_counter()]

    def on_chunk(rows: np.ndarray, start: int, stop: int) -> None:
        loop_time.chunk_s.append(time.perf_counter() - chunk_clock[0])
        running.add(rows[:, ref_col], rows[:, angle_col])
        chunk_clock[0] = time.perf_counter()

    log = run_closed_loop(backend, params, reference.angle_deg, config.seed, on_chunk, keep_log=True)
    manifest.update(run_final(loop_time, len(log), config.controller.dt_s, reference, wall_start, backend))
    manifest.update(_completed())
    import pandas as pd

    frame = with_units(pd.DataFrame(log, columns=list(LOG_COLUMNS + backend.extra_columns)))
    return RunResult(frame, running.result(), config, manifest)


def _completed() -> dict:
    ending = ending_of(None)
    return {"status": ending.status, "error": None}


def _backend(config: ExperimentConfig) -> Backend:
    from pneubend_cli.backends.factory import make_backend

    return make_backend(config)


def _with_seed(config: ExperimentConfig, seed: int | None) -> ExperimentConfig:
    if seed is None:
        return config
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
        raise InputError(f"seed {seed!r}: expected a whole number >= 0")
    return config.model_copy(update={"seed": int(seed)})


def _method(method: Method | str | None, config: ExperimentConfig) -> Method:
    return config.controller.method if method is None else method_of(method)


def _reference(
    config: ExperimentConfig, base_dir: Path, source: ReferenceSource | None
) -> tuple[ReferenceConfig, Reference]:
    """The reference's config (for the run's resolved config) and its angles at the control rate."""
    dt_s, theta_max_deg = config.controller.dt_s, config.controller.tuner.theta_max_deg
    if source is None:
        source = config.references[0].name
    if isinstance(source, str | PathLike):
        (selected,) = select_references(config.references, base_dir, [str(source)])
        return selected, build_reference(selected, dt_s, theta_max_deg, base_dir)
    angles = _angles(source, theta_max_deg)
    ref_config = CsvReference(kind="csv", name=ARRAY_REFERENCE_NAME, path=Path(ARRAY_REFERENCE_FILE))
    return ref_config, Reference(ARRAY_REFERENCE_NAME, angles, f"array of {angles.size} angles")


def _angles(source: Sequence[float] | np.ndarray, theta_max_deg: float) -> np.ndarray:
    try:
        angles = np.array(source, dtype=np.float64)
    except (TypeError, ValueError):
        raise InputError(
            f"reference: expected a name, a CSV path or angles in deg, got {type(source).__name__}"
        ) from None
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
