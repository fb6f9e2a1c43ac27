"""Compare: every method on every reference, one run directory each (or in memory), and the paper's metric tables.

`run_compare` is the one implementation, for `pneubend compare` and the API's `compare`.
The compare directory holds one run directory per (reference, method), summary.csv
(`reference,method,e_max_deg,e_min_deg,e_abs_ave_pct,rmse_deg,var_deg2`), the tables
as Markdown (summary.md) and LaTeX (summary.tex), comparison figures, the resolved
config (config.yaml), a manifest and, once every run completed, report.html.
"""

import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pandas as pd

from pneubend_cli import plots
from pneubend_cli.analysis.metrics import ABS_AVE_DEFINITION, TrackingMetrics
from pneubend_cli.analysis.paper_tables import PAPER_TABLES
from pneubend_cli.analysis.tables import latex_table, markdown_table
from pneubend_cli.backends.base import Backend
from pneubend_cli.config.controller import Method
from pneubend_cli.config.experiment import ExperimentConfig
from pneubend_cli.core.endings import recorded
from pneubend_cli.core.progress import Progress
from pneubend_cli.core.rundir import provenance, write_json, write_resolved_config
from pneubend_cli.experiment.run import (
    RUN_FIGURES,
    DirectorySink,
    MemorySink,
    RunOutcome,
    RunSink,
    execute_run,
    resolve_run_config,
)
from pneubend_cli.references.config import ReferenceConfig
from pneubend_cli.references.resolve import Reference
from pneubend_cli.report import write_report
from pneubend_cli.report.page import keep_figure

SUMMARY_COLUMNS = ("reference", "method", *TrackingMetrics._fields)


@dataclass(frozen=True)
class CompareResult:
    compare_dir: Path | None  # None: the runs' logs are kept in memory
    runs: list[RunOutcome]
    manifest: dict[str, Any]

    def table(self, reference: str) -> dict[Method, TrackingMetrics]:
        return {r.method: r.metrics for r in self.runs if r.reference == reference}

    @property
    def references(self) -> list[str]:
        return list(dict.fromkeys(r.reference for r in self.runs))


def run_compare(
    config: ExperimentConfig,
    backend: Backend,
    references: list[tuple[ReferenceConfig, Reference]],
    methods: list[Method],
    compare_dir: Path | None,
    progress: Progress,
    keep_logs: bool = True,
) -> CompareResult:
    """Run each method on each reference (the config's seed for all: the same noise for every method).

    Each run streams into its own directory under `compare_dir`, which then gets the
    summary tables, figures and report.html; with no `compare_dir` the runs' logs are
    kept in memory and nothing is written. Without `keep_logs` the run directories keep
    no log, and the compare directory no figures (the tables and report stay). The
    caller owns the backend.
    """
    seed = config.seed
    manifest = compare_manifest(config, methods, [ref.name for _, ref in references], seed)
    manifest["logs_kept"] = keep_logs
    manifest_path = None if compare_dir is None else compare_dir / "manifest.json"
    if compare_dir is not None:
        write_resolved_config(compare_dir / "config.yaml", config)
        write_json(manifest_path, manifest)
    wall_start = time.perf_counter()
    total_ticks = sum(ref.angle_deg.size for _, ref in references) * len(methods)
    runs: list[RunOutcome] = []

    def final() -> dict:
        names = [run_name(r.reference, r.method) for r in runs]
        return compare_final(names, len(references) * len(methods), sum(r.ticks for r in runs), config, wall_start)

    # A compare that does not complete writes no summary: only its completed runs' own directories.
    with recorded(manifest, manifest_path, final, prune_unfinished=True):
        with progress.bar("compare", total_ticks) as bar:
            for ref_config, reference in references:
                for method in methods:
                    run_config = resolve_run_config(config, ref_config, method, seed)
                    sink = _sink(compare_dir, reference, method, keep_logs)
                    runs.append(execute_run(run_config, backend, reference, sink, bar))
        result = CompareResult(compare_dir, runs, manifest)
        if compare_dir is not None:
            figures = write_compare_outputs(result)
    if compare_dir is not None:
        write_report(compare_dir, figures)
    return result


def run_name(reference: str, method: Method) -> str:
    """A compared run's name: its directory's in the compare directory."""
    return f"{reference}_{method.value}"


def _sink(compare_dir: Path | None, reference: Reference, method: Method, keep_log: bool) -> RunSink:
    if compare_dir is None:
        return MemorySink()
    run_dir = compare_dir / run_name(reference.name, method)
    run_dir.mkdir()
    return DirectorySink(run_dir, figures=False, keep_log=keep_log)


def compare_manifest(config: ExperimentConfig, methods: list[Method], references: list[str], seed: int) -> dict:
    """A compare's manifest as it starts (status "running"); `compare_final` adds what ran."""
    return {
        "kind": "compare",
        **provenance(),
        "status": "running",
        "seed": seed,
        "backend": config.backend,
        "methods": [m.value for m in methods],
        "references": references,
        "e_abs_ave_definition": ABS_AVE_DEFINITION,
    }


def compare_final(run_names: list[str], planned: int, ticks: int, config: ExperimentConfig, wall_start: float) -> dict:
    """The manifest's fields known once a compare ends: the runs completed (their directories' names)."""
    return {
        "completed_runs": run_names,
        "runs_planned": planned,
        "wall_time_s": time.perf_counter() - wall_start,
        "simulated_time_s": ticks * config.controller.dt_s,
    }


def write_compare_outputs(result: CompareResult) -> dict[str, str]:
    """The compare directory's summary tables and figures, from its runs' saved directories; returns the
    figures as the report's SVGs, by file name (none for runs kept without their logs)."""
    _write_summary(result)
    return _write_figures(result) if all(r.logged for r in result.runs) else {}


def _write_summary(result: CompareResult) -> None:
    rows = [(r.reference, r.method.value, *r.metrics) for r in result.runs]
    pd.DataFrame(rows, columns=SUMMARY_COLUMNS).to_csv(result.compare_dir / "summary.csv", index=False)
    markdown = [f"# Tracking metrics\n\n{ABS_AVE_DEFINITION}; e = theta_d - theta_measured.\n"]
    latex = []
    for reference in result.references:
        markdown.append(markdown_table(reference, result.table(reference), PAPER_TABLES.get(reference)))
        latex.append(latex_table(reference, result.table(reference), PAPER_TABLES.get(reference)))
    (result.compare_dir / "summary.md").write_text("\n".join(markdown))
    (result.compare_dir / "summary.tex").write_text("\n".join(latex))


def _write_figures(result: CompareResult) -> dict[str, str]:
    """Per reference, every method overlaid (one colour each), as `pneubend plot` draws them from the saved logs:
    each figure drawn once, saved as PNG and returned as the report's SVG (the one `pneubend report` draws)."""
    drawn: dict[str, str] = {}
    for reference in result.references:
        traces = [
            plots.Trace(r.method.label, r.method.label, r.read_log()) for r in result.runs if r.reference == reference
        ]
        title = plots.figure_title(reference, traces)
        for kind in RUN_FIGURES:
            figure = plots.trace_figure(kind, traces, title)
            keep_figure(figure, result.compare_dir / plots.compare_figure_name(kind, reference), drawn)
    return drawn
