"""Sweep: the Cartesian product of config settings, every method on every reference, on the evaluation path.

Each point is the base config with the point's settings applied as `--set` overrides,
validated like any config before anything runs. Runs are on the sim backend, seeded,
so a point rerun gives the same numbers. Only metrics are kept (no per-run logs): the
runs go in compiled batches over numba's threads (`pneubend_cli.evaluation`), or to
the workers of a Dask cluster with `--scheduler` (the same numbers), one
summary row per completed (point, reference, method); a run that diverged is listed in
failed.csv instead, and the sweep goes on.
"""

import itertools
import math
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import yaml
from pydantic import TypeAdapter

from pneubend_cli.analysis.metrics import TrackingMetrics
from pneubend_cli.config.controller import Method
from pneubend_cli.config.experiment import ExperimentConfig
from pneubend_cli.config.loading import OptionValue, load_config, override_path
from pneubend_cli.config.yaml_files import YamlReader, parse_yaml, read_once, read_yaml
from pneubend_cli.core.endings import recorded
from pneubend_cli.core.errors import InputError
from pneubend_cli.core.rundir import provenance, write_json, write_resolved_config
from pneubend_cli.core.stop_signals import StopFlag
from pneubend_cli.evaluation import EvaluationTask, Outcome, evaluation_task, max_threads
from pneubend_cli.experiment.workers import Runner, ThreadRunner
from pneubend_cli.identification.inverse import method_feedforward
from pneubend_cli.references.config import ReferenceConfig
from pneubend_cli.references.resolve import build_reference, select_references
from pneubend_cli.report import write_report
from pneubend_cli.report.page import keep_figure

# Runs per compiled batch and thread: large enough to amortise a call, small enough
# that progress and Ctrl-C are seen every few tenths of a second.
BATCH_RUNS_PER_THREAD = 8


@dataclass(frozen=True)
class SweepAxis:
    path: str
    values: tuple[Any, ...]

    @property
    def column(self) -> str:
        return self.path


@dataclass(frozen=True)
class SweepTask:
    """One run: where it sits in the grid, and the evaluation task it is."""

    reference: str
    method: Method
    seed: int
    point: tuple[Any, ...]
    evaluation: EvaluationTask = field(compare=False, repr=False)


def parse_axis(text: str) -> SweepAxis:
    """`PATH=V1,V2,...`; the values are read as one YAML flow list, so `[0.1,0.2],[0.3,0.4]` gives two lists."""
    path, sep, values_text = text.partition("=")
    if not sep or not path or not values_text:
        raise InputError(f"--set {text!r}: expected PATH=V1,V2,..., e.g. plant.mechanics.damping_ratio=0.6,0.8")
    # The strict reader of every YAML the project takes: duplicate keys, alias bombs and size refused.
    values = parse_yaml(f"[{values_text}]", f"--set {text}").data
    return SweepAxis(path, tuple(values))


def check_method_not_set(axes: list[SweepAxis], fixed: list[str], methods: list[Method] | None) -> None:
    """Refuse a sweep or `--fix` of the method (`controller.method`, or a `controller` mapping that holds it):
    the sweep runs each method `-m` names (the paper's five without it) at every point, so a method set beside
    it would run silently as another."""
    named = f"-m {', '.join(m.value for m in methods)}" if methods else "-m (default: the paper's five)"
    settings = [(f"--set {a.path}", a.path, list(a.values)) for a in axes]
    settings += [(f"--fix {t}", override_path(t), [parse_yaml(t.partition("=")[2], f"--fix {t}").data]) for t in fixed]
    for flag, path, values in settings:
        if path == "controller.method" or (
            path == "controller" and any(isinstance(v, dict) and "method" in v for v in values)
        ):
            raise InputError(f"{flag} sets the method, which {named} names; give the methods once, with -m")


def check_jobs(jobs: int) -> int:
    """Threads for the sweep: 1 up to the cores numba may use (more would only queue)."""
    limit = max_threads()
    if not 1 <= jobs <= limit:
        raise InputError(f"--jobs {jobs}: expected 1..{limit} (the cores available to this process)")
    return jobs


def sweep_size(
    config_path: Path,
    fixed: list[str],
    plant_fragments: list[Path],
    axes: list[SweepAxis],
    methods: list[Method],
    reference_choices: list[str] | None,
    read: YamlReader = read_yaml,
) -> tuple[int, int, int]:
    """(points, references, runs) of the grid, from the base config alone, before any point is validated;
    `read` reads the YAML files (as `sweep_tasks`: pass both one `read_once`, and the files are read once)."""
    paths = [a.path for a in axes]
    if len(set(paths)) != len(paths):
        raise InputError(f"--set: a setting is swept twice ({', '.join(paths)})")
    for setting in fixed:
        path = override_path(setting)
        if path in paths:
            raise InputError(f"--fix {setting!r}: {path} is also swept by --set; give it once")
    base = load_config(config_path, fixed, plant_fragments, read=read)
    references = select_references(base.references, config_path.resolve().parent, reference_choices)
    points = math.prod(len(a.values) for a in axes)
    return points, len(references), points * len(references) * len(methods)


def sweep_tasks(
    config_path: Path,
    base_overrides: list[str],
    plant_fragments: list[Path],
    axes: list[SweepAxis],
    methods: list[Method],
    reference_choices: list[str] | None,
    seed: int | None,
    read: YamlReader | None = None,
) -> tuple[ExperimentConfig, list[SweepTask]]:
    """Validate every point (so a bad value fails before anything runs) and list the runs.

    The config and its fragments are read once (`read`, a `read_once` by default) and each point is layered
    over that document: an edit to a file while the points are validated changes none of them.

    Two points whose configs are the same once validated (`seed=1,1`, or `0.1` and `1e-1`,
    which YAML reads as text and validation as 0.1) are refused: each would run twice.
    Returns the first point's config (the others differ only in the swept settings) and the runs.
    """
    paths = [a.path for a in axes]
    if len(set(paths)) != len(paths):
        raise InputError(f"--set: a setting is swept twice ({', '.join(paths)})")
    base_dir = config_path.resolve().parent
    read = read or read_once()
    tasks = []
    first: ExperimentConfig | None = None
    settings_of: dict[str, str] = {}  # a point's validated config: its settings as given
    for point in itertools.product(*(a.values for a in axes)):
        overrides = [*base_overrides, *(f"{a.path}={_yaml_scalar(v)}" for a, v in zip(axes, point))]
        setting = ", ".join(f"{a.path}={v!r}" for a, v in zip(axes, point))
        try:
            # --seed is validated as the config's `seed` field is (a negative seed is bad input).
            options = [OptionValue("--seed", "seed", seed)] if seed is not None else []
            config = load_config(config_path, overrides, plant_fragments, options, read=read)
            if config.backend != "sim":
                raise InputError("sweep runs on the sim backend only; set backend: sim")
            validated = config.model_dump_json()
            if validated in settings_of:
                raise InputError(f"the same config as point {settings_of[validated]}; give each value once")
            settings_of[validated] = setting
            point_seed = config.seed
            for reference in select_references(config.references, base_dir, reference_choices):
                angle_deg = _built_reference(
                    reference.model_dump_json(), config.controller.dt_s, config.controller.tuner.theta_max_deg
                )
                for method in methods:
                    feedforward = method_feedforward(config, method, angle_deg)
                    run = evaluation_task(config, method, angle_deg, point_seed, feedforward)
                    tasks.append(SweepTask(_reference_key(reference), method, point_seed, point, run))
        except InputError as exc:
            raise InputError(f"sweep point {setting}: {exc}" if axes else str(exc)) from None
        first = first or config
    return first, tasks


def run_tasks(
    tasks: list[SweepTask], jobs: int, on_done: Callable[[int], None], runner: Runner | None = None
) -> Iterator[tuple[SweepTask, Outcome]]:
    """Evaluate tasks in compiled batches on `jobs` threads of this process, or on `runner` (a Dask cluster, say),
    yielding each task with its outcome, in order.

    Ctrl-C is taken between batches (KeyboardInterrupt after the finished ones are yielded).
    """
    runner = runner or ThreadRunner(jobs)
    batch = BATCH_RUNS_PER_THREAD * runner.threads_per_batch
    chunks = [tasks[start : start + batch] for start in range(0, len(tasks), batch)]
    with StopFlag() as interrupt:
        batches = ([t.evaluation for t in chunk] for chunk in chunks)
        for chunk, outcomes in zip(chunks, runner.outcomes(batches, interrupt)):
            yield from zip(chunk, outcomes)
            on_done(len(chunk))
            interrupt.check()


def summary_frame(axes: list[SweepAxis], results: list[tuple[SweepTask, Outcome]]) -> pd.DataFrame:
    """One row per completed run: the swept settings, then `reference, method` and the metric columns of compare."""
    rows = [{**_grid_cells(axes, task), **outcome.metrics._asdict()} for task, outcome in results if outcome.metrics]
    return _sorted(pd.DataFrame(rows, columns=[*_grid_columns(axes), *TrackingMetrics._fields]), axes)


def failed_frame(axes: list[SweepAxis], results: list[tuple[SweepTask, Outcome]]) -> pd.DataFrame:
    """One row per run that diverged: where in the grid, the status, the tick, time and first bad quantity."""
    rows = [
        {**_grid_cells(axes, task), "status": "diverged", **outcome.diverged._asdict()}
        for task, outcome in results
        if outcome.diverged
    ]
    columns = [*_grid_columns(axes), "status", "tick", "time_s", "quantity"]
    return _sorted(pd.DataFrame(rows, columns=columns), axes)


def default_jobs() -> int:
    """Every core numba may use."""
    return max_threads()


def _grid_columns(axes: list[SweepAxis]) -> list[str]:
    return [a.column for a in axes] + ["reference", "method"]


def _grid_cells(axes: list[SweepAxis], task: SweepTask) -> dict[str, Any]:
    settings = {a.column: _cell(v) for a, v in zip(axes, task.point)}
    return {**settings, "reference": _reference_name(task.reference), "method": task.method.value}


def _sorted(frame: pd.DataFrame, axes: list[SweepAxis]) -> pd.DataFrame:
    order = {m.value: i for i, m in enumerate(Method)}
    return frame.sort_values(
        _grid_columns(axes), key=lambda col: col.map(order) if col.name == "method" else col, kind="stable"
    ).reset_index(drop=True)


def _reference_key(reference) -> str:
    """A CSV reference travels as its path, a generated one by name."""
    return str(reference.path) if getattr(reference, "kind", None) == "csv" else reference.name


def _reference_name(key: str) -> str:
    return Path(key).stem if key.endswith(".csv") else key


@lru_cache(maxsize=64)
def _built_reference(reference_json: str, dt_s: float, theta_max_deg: float) -> np.ndarray:
    """A reference is sampled once, however many points use it."""
    reference = TypeAdapter(ReferenceConfig).validate_json(reference_json)
    return build_reference(reference, dt_s, theta_max_deg, Path.cwd()).angle_deg


def _yaml_scalar(value: Any) -> str:
    return yaml.safe_dump(value, default_flow_style=True).strip().removesuffix("...").strip()


def _cell(value: Any) -> Any:
    return value if isinstance(value, (int, float, str, bool)) else _yaml_scalar(value)


def run_sweep(
    first: ExperimentConfig,
    tasks: list[SweepTask],
    axes: list[SweepAxis],
    methods: list[Method],
    fixed: list[str],
    jobs: int,
    sweep_dir: Path,
    progress_factory: Callable[[int], Any],
    runner: Runner | None = None,
) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Run the tasks `sweep_tasks` built (on `jobs` threads, or on `runner`); write summary.csv, failed.csv, the RMSE
    figures and the manifest.

    Returns (summary, failed). Interrupted, it writes what finished to
    partial_summary.csv (never summary.csv) and a manifest that says so.
    """
    from pneubend_cli.plots.sweep import sweep_figure, sweep_figure_name  # matplotlib: only once the runs are done

    write_resolved_config(sweep_dir / "first_point_config.yaml", first)
    manifest = {
        "kind": "sweep",
        **provenance(),
        "status": "running",
        "axes": {a.path: [_cell(v) for v in a.values] for a in axes},
        "fixed": list(fixed),
        "methods": [m.value for m in methods],
        "runs": len(tasks),
        "jobs": None if runner else jobs,
        "runner": (runner or ThreadRunner(jobs)).where,
        "seed": tasks[0].seed if tasks else first.seed,
    }
    write_json(sweep_dir / "manifest.json", manifest)
    start = time.perf_counter()
    results: list[tuple[SweepTask, Outcome]] = []
    finished = {"summary": False}

    def final() -> dict:
        if not finished["summary"]:
            summary_frame(axes, results).to_csv(sweep_dir / "partial_summary.csv", index=False)
        failed_runs = sum(1 for _, outcome in results if outcome.diverged)
        return {
            "completed_runs": len(results),
            "diverged_runs": failed_runs,
            "wall_time_s": time.perf_counter() - start,
        }

    with recorded(manifest, sweep_dir / "manifest.json", final, prune_unfinished=True):
        with progress_factory(len(tasks)) as progress:
            for result in run_tasks(tasks, jobs, progress.advance, runner):
                results.append(result)
        frame, failed = summary_frame(axes, results), failed_frame(axes, results)
        frame.to_csv(sweep_dir / "summary.csv", index=False)
        failed.to_csv(sweep_dir / "failed.csv", index=False)
        drawn: dict[str, str] = {}
        if not frame.empty:
            for axis in axes:
                keep_figure(sweep_figure(frame, axis.column), sweep_dir / sweep_figure_name(axis.path), drawn)
        finished["summary"] = True  # only now: stopped before, the sweep keeps partial_summary.csv instead
    write_report(sweep_dir, drawn)
    return frame, failed
