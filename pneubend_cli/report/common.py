"""What every kind's report shares: reading the directory's files, the metric table, config and provenance.

Each reader turns a missing or malformed file into an InputError that names the file
and what was expected, so `pneubend report` fails with a clear message, never a
traceback and never a page with a hole in it.
"""

from collections.abc import Sequence
from datetime import datetime
from pathlib import Path

from pneubend_cli.analysis.metrics import ABS_AVE_DEFINITION, METRIC_LABELS, TrackingMetrics
from pneubend_cli.analysis.paper_tables import PAPER_LABEL, PAPER_TABLES
from pneubend_cli.analysis.tables import paired_rows
from pneubend_cli.config.controller import Method
from pneubend_cli.config.yaml_files import parse_yaml
from pneubend_cli.core.errors import InputError
from pneubend_cli.core.output_dirs import own_file
from pneubend_cli.core.text_files import read_text
from pneubend_cli.report.page import Cell, Collapsible, Facts, Paragraph, Preformatted, Section, Table

METRIC_FIELDS = TrackingMetrics._fields
METRICS_NOTE = (
    f"e = theta_d - theta_measured; {ABS_AVE_DEFINITION} (the mean reference angle as denominator); "
    "Var is the variance of e. Best of each source in bold: e_max and e_min closest to 0, the rest smallest. "
    f"Rows marked {PAPER_LABEL} are the paper's published Tables III/IV, measured on its rig."
)


# A table's `method` column, read as one of the methods (`read_table(..., choices=METHOD_COLUMN)`).
METHOD_COLUMN = {"method": tuple(m.value for m in Method)}


def metrics_of(row) -> TrackingMetrics:
    return TrackingMetrics(*(float(getattr(row, f)) for f in METRIC_FIELDS))


def metric_table(
    caption: str, rows: dict[Method, TrackingMetrics], reference: str, lead: Sequence[tuple[str, dict]] = ()
) -> Table:
    """One row per method and, beneath it, the paper's row for that reference (if published).

    `lead` adds columns between the source and the metrics: (header, {method: text}).
    """
    header = ["Method", "source", *(h for h, _ in lead), *(METRIC_LABELS[f] for f in METRIC_FIELDS)]
    body = [
        [
            Cell(method.label, muted=paper),
            Cell(PAPER_LABEL if paper else "twin (sim)", muted=paper),
            *(Cell("" if paper else values[method], muted=paper, numeric=not paper) for _, values in lead),
            *(Cell(text, bold=best, muted=paper, numeric=True) for text, best in cells),
        ]
        for method, paper, cells in paired_rows(rows, PAPER_TABLES.get(reference))
    ]
    return Table(caption, header, body)


def config_section(directory: Path, name: str, note: str) -> Section:
    path = own_file(directory, name, "resolved config")
    if not path.exists():
        raise InputError(f"{path}: not found (the resolved config the report shows)")
    text = read_text(path, "config")
    parse_yaml(text, str(path))  # shown as written, but only if it is a config's YAML (strict: see yaml_files)
    return Section(
        "Configuration",
        [Paragraph(note), Collapsible(f"{name} (resolved, every default filled in)", [Preformatted(text)])],
    )


def provenance_section(manifest: dict, extra: Sequence[tuple[str, str]] = ()) -> Section:
    """Package version, git revision, seed, machine, wall time and date, as the manifest recorded them."""
    revision = manifest.get("git_revision")
    if revision:
        revision += " (uncommitted changes)" if manifest.get("git_dirty") else ""
    items = [
        ("package", f"{manifest.get('package', 'pneubend')} {manifest.get('version', 'unknown')}"),
        ("git revision", revision or "none (not run from a git checkout)"),
        ("seed", _text(manifest.get("seed"))),
        *extra,
        ("platform", _text(manifest.get("platform"))),
        ("Python", _text(manifest.get("python"))),
        ("started", _date(manifest.get("started_at"))),
        ("wall time", _seconds(manifest.get("wall_time_s"))),
        ("status", _text(manifest.get("status"))),
    ]
    return Section("Provenance", [Facts(items)])


def _text(value) -> str:
    return "not recorded" if value is None else str(value)


def _seconds(value) -> str:
    return f"{value:.1f} s" if isinstance(value, (int, float)) else "not recorded"


def _date(value) -> str:
    try:
        return datetime.fromisoformat(value).strftime("%Y-%m-%d %H:%M:%S %Z").strip()
    except (TypeError, ValueError):
        return _text(value)
