"""The report of a compare directory: the metric tables beside the paper's, the figures per reference.

Reads summary.csv (the metrics), each run's log (the figures; none for runs kept with --no-log), config.yaml and
manifest.json.
"""

from pathlib import Path

from pneubend_cli.config.controller import Method
from pneubend_cli.core.csv_columns import read_table
from pneubend_cli.core.limits import FIGURE_MAX_POINTS
from pneubend_cli.plots.kinds import trace_figure
from pneubend_cli.plots.saved import tracking_traces
from pneubend_cli.plots.tracking import compare_figure_name, figure_title
from pneubend_cli.report.common import (
    METHOD_COLUMN,
    METRIC_FIELDS,
    METRICS_NOTE,
    config_section,
    metric_table,
    metrics_of,
    provenance_section,
)
from pneubend_cli.report.page import Figure, Paragraph, Report, Section, svg_figure

FIGURES = {
    "tracking": "Reference and measured angle over time, the tracking error below (the paper's Figs. 5 and 7).",
    "pressure": "Internal pressure and its reference over time (Fig. 6).",
    "gains": "K_P(t)/K_P(0) (solid) and K_ff(t)/K_ff(0) (dashed) of the gains that adapt, 2DoF's alone when it ran; "
    "the reference on the second axis (Fig. 8).",
}


def compare_report(directory: Path, manifest: dict, drawn: dict[str, str]) -> Report:
    """The page of a compare directory; the figures are those the compare `drawn`, else drawn here as the compare
    draws them: from each log's envelope, titled and laid out alike."""
    summary_path = directory / "summary.csv"
    summary = read_table(summary_path, numbers=METRIC_FIELDS, texts=("reference",), choices=METHOD_COLUMN)
    tables = []
    for reference, rows in summary.groupby("reference", sort=False):
        metrics = {Method(row.method): metrics_of(row) for row in rows.itertuples()}
        tables.append(metric_table(f"Reference {reference}", metrics, reference))
    no_logs = [Section("Figures", [Paragraph("The runs kept no log (--no-log): no figures.")])]
    figure_sections = (
        no_logs
        if manifest.get("logs_kept") is False
        else [
            Section(
                f"Figures: reference {reference}",
                [Figure(caption, svg) for caption, svg in zip(FIGURES.values(), svgs)],
            )
            for reference, svgs in _figures(directory, list(dict.fromkeys(summary["reference"])), drawn).items()
        ]
    )
    methods = list(dict.fromkeys(summary["method"]))
    references = list(dict.fromkeys(summary["reference"]))
    subtitle = (
        f"pneubend compare: {len(methods)} method(s) on {len(references)} reference(s), "
        f"backend {manifest.get('backend', 'not recorded')}"
    )
    return Report(
        "Tracking comparison",
        subtitle,
        [
            Section("Tracking metrics", [Paragraph(METRICS_NOTE), *tables]),
            *figure_sections,
            config_section(
                directory,
                "config.yaml",
                "The comparison's config; each run used it with its own method and reference "
                "(its run directory keeps the exact one).",
            ),
            provenance_section(
                manifest,
                [
                    ("backend", str(manifest.get("backend", "not recorded"))),
                    ("methods", ", ".join(Method(m).label for m in methods)),
                    ("references", ", ".join(references)),
                ],
            ),
        ],
    )


def _figures(directory: Path, references: list[str], drawn: dict[str, str]) -> dict[str, list[str]]:
    """Each reference's figures (SVG, in the order of FIGURES): those `drawn`, else drawn from the saved logs."""
    names = {reference: [compare_figure_name(kind, reference) for kind in FIGURES] for reference in references}
    if all(name in drawn for kept in names.values() for name in kept):
        return {reference: [drawn[name] for name in kept] for reference, kept in names.items()}
    return {
        reference: [svg_figure(trace_figure(kind, traces, figure_title(reference, traces))) for kind in FIGURES]
        for reference, traces in tracking_traces(directory, list(FIGURES), FIGURE_MAX_POINTS).items()
    }
