"""The report of a sweep directory: the grid, the lowest RMSE per method beside the paper's values,
RMSE against each setting, and every run.

Reads summary.csv (the completed runs), failed.csv (the diverged ones), manifest.json (the
swept settings and their values) and first_point_config.yaml. A sweep in which every run
diverged completed too (every point has a result): its page lists the diverged runs.
"""

from functools import partial
from pathlib import Path

from pneubend_cli.analysis.metrics import METRIC_LABELS
from pneubend_cli.analysis.tables import format_value
from pneubend_cli.config.controller import Method
from pneubend_cli.core.csv_columns import read_table
from pneubend_cli.core.errors import InputError
from pneubend_cli.plots.sweep import sweep_figure, sweep_figure_name
from pneubend_cli.report.common import (
    METHOD_COLUMN,
    METRIC_FIELDS,
    METRICS_NOTE,
    config_section,
    metric_table,
    metrics_of,
    provenance_section,
)
from pneubend_cli.report.page import Cell, Collapsible, Facts, Figure, Paragraph, Report, Section, Table, drawn_svg


def sweep_report(directory: Path, manifest: dict, drawn: dict[str, str]) -> Report:
    axes = manifest.get("axes")
    if not isinstance(axes, dict) or not axes:
        raise InputError(f"{directory / 'manifest.json'}: 'axes' (the swept settings and their values) missing")
    summary_path, failed_path = directory / "summary.csv", directory / "failed.csv"
    summary = read_table(
        summary_path, list(axes), numbers=METRIC_FIELDS, texts=("reference",), choices=METHOD_COLUMN, allow_empty=True
    )
    failed = read_table(
        failed_path, list(axes), numbers=("tick", "time_s"), texts=("reference", "status", "quantity"),
        choices=METHOD_COLUMN, allow_empty=True,
    )  # fmt: skip
    if summary.empty and failed.empty:
        raise InputError(f"{summary_path}: no rows, and none in {failed_path}: the sweep has no result")
    references = list(dict.fromkeys([*summary["reference"], *failed["reference"]]))
    grid = Facts(
        [
            *((f"swept: {path}", ", ".join(map(str, values))) for path, values in axes.items()),
            (
                "runs",
                f"{len(summary) + len(failed)} ({(len(summary) + len(failed)) // max(1, len(references))} per "
                "reference)",
            ),
            ("diverged runs", str(len(failed))),
            ("references", ", ".join(references)),
        ]
    )
    best_tables = []
    for reference, rows in summary.groupby("reference", sort=False):
        best = rows.loc[rows.groupby("method", sort=False)["rmse_deg"].idxmin()]
        methods = [Method(m) for m in best["method"]]
        lead = [(path, {m: str(v) for m, v in zip(methods, best[path])}) for path in axes]
        metrics = {m: metrics_of(row) for m, row in zip(methods, best.itertuples())}
        best_tables.append(
            metric_table(f"Reference {reference}: each method at its lowest RMSE", metrics, reference, lead)
        )
    if summary.empty:
        results = [Section("Lowest RMSE per method", [Paragraph("No run completed: every run diverged (below).")])]
    else:
        wide = len(references) > 1
        figures = [
            Figure(
                f"RMSE against {path}, one line per method, one panel per reference"
                + ("; each point the mean over the other settings." if len(axes) > 1 else "."),
                drawn_svg(drawn, sweep_figure_name(path), partial(sweep_figure, summary, path)),
                wide=wide,
            )
            for path in axes
        ]
        results = [
            Section(
                "Lowest RMSE per method",
                [Paragraph(METRICS_NOTE + " The paper's values are at its own settings."), *best_tables],
            ),
            Section("Figures", figures),
            Section(
                "Every completed run",
                [Collapsible(f"summary.csv ({len(summary)} rows)", [_every_run(summary, list(axes))])],
            ),
        ]
    if not failed.empty:
        diverged = _diverged_runs(failed, list(axes))
        results.append(Section("Diverged runs", [Collapsible(f"failed.csv ({len(failed)} rows)", [diverged])]))
    return Report(
        "Parameter sweep",
        f"pneubend sweep: {len(summary) + len(failed)} runs over "
        f"{' x '.join(str(len(v)) for v in axes.values())} point(s)",
        [
            Section("Grid", [grid]),
            *results,
            config_section(
                directory,
                "first_point_config.yaml",
                "The first point's config; the other points differ only in the swept settings.",
            ),
            provenance_section(manifest, [("worker processes", str(manifest.get("jobs", "not recorded")))]),
        ],
    )


def _every_run(summary, axes: list[str]) -> Table:
    header = [*axes, "reference", "method", *(METRIC_LABELS[f] for f in METRIC_FIELDS)]
    rows = []
    for row in summary[[*axes, "reference", "method", *METRIC_FIELDS]].itertuples(index=False):
        settings, (reference, method), metrics = row[: len(axes)], row[len(axes) : len(axes) + 2], row[len(axes) + 2 :]
        rows.append(
            [
                *(Cell(str(value), numeric=True) for value in settings),
                Cell(reference),
                Cell(Method(method).label),
                *(Cell(format_value(float(value)), numeric=True) for value in metrics),
            ]
        )
    return Table("Every run of the sweep", header, rows, css_class="runs")


def _diverged_runs(failed, axes: list[str]) -> Table:
    header = [*axes, "reference", "method", "tick", "time [s]", "first non-physical quantity"]
    rows = [
        [
            *(Cell(str(value), numeric=True) for value in row[: len(axes)]),
            Cell(row[len(axes)]),
            Cell(Method(row[len(axes) + 1]).label),
            Cell(format_value(float(row[len(axes) + 2])), numeric=True),
            Cell(format_value(float(row[len(axes) + 3])), numeric=True),
            Cell(str(row[len(axes) + 4])),
        ]
        for row in failed[[*axes, "reference", "method", "tick", "time_s", "quantity"]].itertuples(index=False)
    ]
    return Table("Runs that diverged: where, and the first quantity that left physics", header, rows, css_class="runs")
