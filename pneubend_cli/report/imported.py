"""The report of an `imported` directory (`pneubend import-log`): each log's metrics, its figures, its source."""

from pathlib import Path

from pneubend_cli.analysis.metrics import METRIC_LABELS, TrackingMetrics, best_values
from pneubend_cli.analysis.tables import format_value
from pneubend_cli.core.csv_columns import read_table
from pneubend_cli.plots.kinds import TRACE_KINDS
from pneubend_cli.plots.style import Trace
from pneubend_cli.report.common import METRIC_FIELDS, provenance_section
from pneubend_cli.report.page import Cell, Facts, Figure, Paragraph, Report, Section, Table, svg_figure

FIGURES = {
    "tracking": "Reference and measured angle over time, the tracking error below.",
    "pressure": "Measured pressure over time.",
}
NOTE = (
    "Logs recorded by another loop, scored with pneubend's definitions: e = theta_d - theta_measured; "
    "|e|_ave = mean(|e|) / mean(|theta_d|) * 100 %; Var is the variance of e. Best in bold."
)


def imported_report(directory: Path, manifest: dict, drawn: dict[str, str]) -> Report:
    summary_path = directory / "summary.csv"
    summary = read_table(summary_path, numbers=(*METRIC_FIELDS, "sample_rate_hz", "rows"), texts=("label", "source"))
    metrics = [TrackingMetrics(*(None if row[f] != row[f] else float(row[f]) for f in METRIC_FIELDS))
               for _, row in summary.iterrows()]  # fmt: skip
    best = best_values(metrics)
    body = []
    for (_, row), m in zip(summary.iterrows(), metrics):
        cells = [Cell(format_value(getattr(m, f)), bold=getattr(m, f) == getattr(best, f), numeric=True)
                 for f in METRIC_FIELDS]  # fmt: skip
        body.append([Cell(row["label"]), Cell(f"{row['sample_rate_hz']:.6g}", numeric=True), *cells])
    table = Table("Tracking metrics", ["Log", "rate [Hz]", *(METRIC_LABELS[f] for f in METRIC_FIELDS)], body)
    traces = [_trace(directory, label) for label in summary["label"]]
    figures = [Figure(caption, svg_figure(TRACE_KINDS[kind].figure(traces))) for kind, caption in FIGURES.items()]
    sources = [_source_facts(s) for s in manifest.get("sources", [])]
    return Report(
        "Imported logs",
        f"pneubend import-log: {len(summary)} log(s)",
        [
            Section("Tracking metrics", [Paragraph(NOTE), table]),
            Section("Figures", figures),
            Section("Sources", sources or [Paragraph("No sources recorded.")]),
            provenance_section(manifest),
        ],
    )


def _trace(directory: Path, label: str) -> Trace:
    log_path = directory / label / "log.csv"
    log = read_table(log_path, numbers=("t_s", "ref_deg", "angle_deg", "err_deg", "pressure_kpa"))
    return Trace(label, None, log)


def _source_facts(source: dict) -> Facts:
    columns = ", ".join(f"{r}={c['column']} [{c['unit']}, {c['unit_from']}]" for r, c in source["columns"].items())
    return Facts(
        [
            ("file", str(source["source"])),
            ("sha256", str(source.get("source_sha256"))),
            ("columns", columns),
            ("samples", f"{source['rows']} at {source['sample_rate_hz']:.6g} Hz ({source['duration_s']:.6g} s)"),
        ]
    )
