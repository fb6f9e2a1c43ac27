"""Robustness: every method on the same Monte Carlo samples of the plant, to distributions with CIs.

Each sample is a plant drawn around the config's nominal twin (`variation`) with its own
sensor-noise seed. Within a sample every method runs on that plant, on the same
reference and with the same noise seed (a paired design), on the evaluation path
(metrics only, no logs). The runs go in batches of whole samples to a runner
(`workers`): a local process pool, or a Dask cluster. Outcomes depend on the tasks
alone, so the study is the same bit for bit on either for the same seed.

An inverse-model method runs on the hysteresis model identified on the nominal plant (or
given by the config), loaded once and each reference inverted once: what the study
measures is its robustness to the mismatch between that model and each sampled plant.
"""

import hashlib
import math
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from pneubend_cli.analysis.robustness import ratio_table, summary_table, undefined_medians
from pneubend_cli.config.controller import INVERSE_METHODS, PAPER_METHODS, Method
from pneubend_cli.config.experiment import ExperimentConfig
from pneubend_cli.core.endings import recorded
from pneubend_cli.core.errors import InputError
from pneubend_cli.core.rundir import provenance, write_json, write_resolved_config
from pneubend_cli.core.stop_signals import StopFlag
from pneubend_cli.evaluation import Outcome, evaluation_task
from pneubend_cli.experiment.variation import PlantSample, Variation, check_variations, sample_plants
from pneubend_cli.experiment.workers import Runner
from pneubend_cli.identification.inverse import configured_model, feedforward_pressure_kpa
from pneubend_cli.references.resolve import build_reference, select_references
from pneubend_cli.report import write_report
from pneubend_cli.report.page import keep_figure

# More samples than this is refused (about an hour for the five methods on two cores).
MAX_SAMPLES = 20_000
# Batches per worker, so the pool stays busy while the last batches finish; and the
# largest batch, so progress and Ctrl-C are seen every second or so.
BATCHES_PER_WORKER = 4
MAX_SAMPLES_PER_BATCH = 8


DEFAULT_METHODS = [m.value for m in PAPER_METHODS]
INVERSE_METHOD_NAMES = [m.value for m in INVERSE_METHODS]  # these need the nominal config's model file


class InverseFeedforward:
    """The nominal plant's identified model, and its P_inv for each reference (computed once per reference)."""

    def __init__(self, nominal: ExperimentConfig):
        self.model = configured_model(nominal)
        self._pressure_kpa: dict[bytes, np.ndarray] = {}

    def pressure_kpa(self, reference_deg: np.ndarray) -> np.ndarray:
        key = hashlib.sha256(np.ascontiguousarray(reference_deg, dtype=float).tobytes()).digest()
        if key not in self._pressure_kpa:
            self._pressure_kpa[key] = feedforward_pressure_kpa(self.model, reference_deg)
        return self._pressure_kpa[key]


@dataclass(frozen=True)
class RobustPlan:
    """A validated study: the nominal config, what varies, the methods, the references and every sample."""

    nominal: ExperimentConfig
    variations: list[Variation]
    columns: list[str]  # the varied parameters, list elements expanded
    methods: list[str]
    references: list[tuple[str, np.ndarray]]  # name, angle per tick
    samples: list[PlantSample]
    seed: int

    @property
    def runs(self) -> int:
        return len(self.samples) * len(self.references) * len(self.methods)


def robust_plan(
    nominal: ExperimentConfig,
    base_dir: Path,
    variations: list[Variation],
    methods: list[str],
    reference_choices: list[str] | None,
    samples: int,
    seed: int | None,
) -> RobustPlan:
    """Validate everything (config, variations, methods, references, every sampled plant) before anything runs."""
    if not 1 <= samples <= MAX_SAMPLES:
        raise InputError(f"--samples {samples}: expected 1..{MAX_SAMPLES}")
    names = [m.value for m in Method]
    unknown = [m for m in methods if m not in names]
    if unknown:
        raise InputError(f"--method {unknown[0]}: expected one of {', '.join(names)}")
    if nominal.backend != "sim":
        raise InputError("robust runs on the sim backend only; set backend: sim")
    columns = check_variations(variations, nominal.plant)
    dt_s, theta_max_deg = nominal.controller.dt_s, nominal.controller.tuner.theta_max_deg
    chosen = select_references(nominal.references, base_dir, reference_choices)
    if reference_choices is None:
        chosen = chosen[:1]  # like `run`: the config's first reference unless others are named
    references = [(r.name, build_reference(r, dt_s, theta_max_deg, Path.cwd()).angle_deg) for r in chosen]
    study_seed = nominal.seed if seed is None else seed
    drawn = sample_plants(nominal.plant, variations, study_seed, samples)
    return RobustPlan(nominal, variations, columns, methods, references, drawn, study_seed)


@dataclass(frozen=True)
class RobustResult:
    samples: pd.DataFrame  # one row per (sample, reference, method)
    summary: pd.DataFrame  # one row per (reference, method)
    ratios: pd.DataFrame  # paired ratios of every metric to each baseline


def run_robust(plan: RobustPlan, runner: Runner, out_dir: Path, progress_factory: Callable[[int], Any]) -> RobustResult:
    """Run the study on `runner`; write samples.csv, summary.csv/.md, ratios.csv, the figures and the manifest.

    However it ends other than completed, it writes the samples that finished to
    partial_samples.csv (never samples.csv) and a manifest that says how it ended.
    """
    # scipy.stats and matplotlib (about 1.3 s): only once the plan is made and the runs start
    from pneubend_cli.analysis.robustness import markdown_summary
    from pneubend_cli.plots.robust import RATIOS_PNG, SPREAD_PNG, ratio_figure, spread_figure

    write_resolved_config(out_dir / "nominal_config.yaml", plan.nominal)
    manifest = {
        **provenance(),
        "kind": "robust",
        "status": "running",
        "samples": len(plan.samples),
        "methods": plan.methods,
        "references": [name for name, _ in plan.references],
        "variations": {v.path: v.text for v in plan.variations},
        "seed": plan.seed,
        "runs": plan.runs,
        "runner": runner.where,
        "redrawn_samples": sum(s.draws > 1 for s in plan.samples),
        "redraws": sum(s.draws - 1 for s in plan.samples),
    }
    write_json(out_dir / "manifest.json", manifest)
    start = time.perf_counter()
    rows: list[dict[str, Any]] = []
    finished = {"samples": False}

    def final() -> dict:
        if not finished["samples"]:
            samples_frame(plan, rows).to_csv(out_dir / "partial_samples.csv", index=False)
        return {"completed_runs": len(rows), "wall_time_s": time.perf_counter() - start}

    with recorded(manifest, out_dir / "manifest.json", final, prune_unfinished=True):
        with progress_factory(plan.runs) as progress:
            for batch_rows in _run_batches(plan, runner):
                rows.extend(batch_rows)
                progress.advance(len(batch_rows))
        frame = samples_frame(plan, rows)
        summary, ratios = summary_table(frame), ratio_table(frame)
        labels = {name: Method(name).label for name in plan.methods}
        frame.to_csv(out_dir / "samples.csv", index=False)
        summary.to_csv(out_dir / "summary.csv", index=False)
        ratios.to_csv(out_dir / "ratios.csv", index=False)
        (out_dir / "summary.md").write_text(markdown_summary(summary, labels))
        drawn: dict[str, str] = {}
        if (frame["status"] == "completed").any():
            keep_figure(spread_figure(frame, labels), out_dir / SPREAD_PNG, drawn)
            if not ratios.empty:
                keep_figure(ratio_figure(frame, labels), out_dir / RATIOS_PNG, drawn)
        diverged = frame[frame["status"] == "diverged"].groupby("method", sort=False).size()
        manifest.update(
            diverged_runs={m: int(n) for m, n in diverged.items()}, undefined_medians=undefined_medians(summary)
        )
        finished["samples"] = True  # only now: stopped before, it keeps partial_samples.csv instead
    write_report(out_dir, drawn)
    return RobustResult(frame, summary, ratios)


def samples_frame(plan: RobustPlan, rows: list[dict[str, Any]]) -> pd.DataFrame:
    """The rows in (sample, reference, method) order, whatever order they arrived in."""
    columns = ["sample", "reference", "method", "status", "noise_seed", "draws", *_METRIC_COLUMNS, *plan.columns]
    frame = pd.DataFrame(rows, columns=columns)
    order = {m: i for i, m in enumerate(plan.methods)}
    refs = {name: i for i, (name, _) in enumerate(plan.references)}
    keys = {"method": order, "reference": refs}
    return frame.sort_values(
        ["sample", "reference", "method"], key=lambda col: col.map(keys[col.name]) if col.name in keys else col
    ).reset_index(drop=True)


_METRIC_COLUMNS = ["rmse_deg", "var_deg2", "max_abs_e_deg", "e_max_deg", "e_min_deg", "e_abs_ave_pct",
                   "diverged_time_s", "diverged_quantity"]  # fmt: skip


def _run_batches(plan: RobustPlan, runner: Runner) -> Iterator[list[dict[str, Any]]]:
    """Tasks of whole samples in batches on the runner; yields each batch's rows. Ctrl-C is taken between batches."""
    inverse = InverseFeedforward(plan.nominal) if set(plan.methods) & set(INVERSE_METHOD_NAMES) else None
    per_batch = max(1, min(MAX_SAMPLES_PER_BATCH, math.ceil(len(plan.samples) / (BATCHES_PER_WORKER * runner.workers))))
    groups = [plan.samples[i : i + per_batch] for i in range(0, len(plan.samples), per_batch)]
    keyed = [_batch(plan, group, inverse) for group in groups]
    with StopFlag() as interrupt:
        for (keys, _tasks), outcomes in zip(keyed, runner.outcomes((tasks for _keys, tasks in keyed), interrupt)):
            yield [_row(plan, *key, outcome) for key, outcome in zip(keys, outcomes)]
            interrupt.check()


def _batch(plan: RobustPlan, group: list[PlantSample], inverse: InverseFeedforward | None):
    keys, tasks = [], []
    for sample in group:
        config = plan.nominal.model_copy(update={"plant": sample.plant})
        for name, reference_deg in plan.references:
            for method in plan.methods:
                keys.append((sample, name, method))
                # The sampled plant under the nominal plant's model: the mismatch is what the study measures.
                feedforward = None
                if inverse is not None and method in INVERSE_METHOD_NAMES:
                    feedforward = inverse.pressure_kpa(reference_deg)
                tasks.append(evaluation_task(config, Method(method), reference_deg, sample.noise_seed, feedforward))
    return keys, tasks


def _row(plan: RobustPlan, sample: PlantSample, reference: str, method: str, outcome: Outcome) -> dict[str, Any]:
    row: dict[str, Any] = {
        "sample": sample.index, "reference": reference, "method": method, "noise_seed": sample.noise_seed,
        "draws": sample.draws,
    }  # fmt: skip
    if outcome.metrics is not None:
        m = outcome.metrics
        row.update(status="completed", max_abs_e_deg=max(abs(m.e_max_deg), abs(m.e_min_deg)), **m._asdict())
    else:
        divergence = outcome.diverged
        row.update(status="diverged", diverged_time_s=divergence.time_s, diverged_quantity=divergence.quantity)
    return {**row, **sample.values}
