"""What every kind's report shares: reading the directory's files, the metric table, config and provenance.

Each reader turns a missing or malformed file into an InputError that names the file
and what was expected, so `pneubend report` fails with a clear message, never a
traceback and never a page with a hole in it.
"""

import io
from collections.abc import Collection, Mapping, Sequence
from datetime import datetime
from pathlib import Path

import numpy as np
import pandas as pd

from pneubend_cli.analysis.metrics import ABS_AVE_DEFINITION, METRIC_LABELS, TrackingMetrics
from pneubend_cli.analysis.paper_tables import PAPER_LABEL, PAPER_TABLES
from pneubend_cli.analysis.tables import metric_cells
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


def read_table(
    path: Path,
    columns: Sequence[str] = (),
    *,
    numbers: Sequence[str] = (),
    texts: Sequence[str] = (),
    choices: Mapping[str, Collection[str]] | None = None,
    other_numbers: bool = False,
    allow_empty: bool = False,
) -> pd.DataFrame:
    """A CSV a command wrote, with at least one row and the named columns, each checked to be what the
    report reads it as.

    `columns` may hold anything; `numbers` (and, with `other_numbers`, every column not named) are numbers,
    an empty cell for an undefined one; `texts` stay text (a reference named 1 stays "1"), never empty;
    `choices` are text from their set. A cell that is not what its column needs is an InputError at its line.
    `allow_empty` takes a header without rows (a list of what diverged, when nothing did).
    """
    choices = dict(choices or {})
    own_file(path.parent, path.name, "table")
    if not path.exists():
        raise InputError(f"{path}: not found")
    text = read_text(path, "table")
    as_text = [*texts, *choices]
    try:
        table = pd.read_csv(io.StringIO(text), dtype=dict.fromkeys(as_text, str), keep_default_na=False, na_values=[""])
    except (ValueError, pd.errors.ParserError, pd.errors.EmptyDataError) as exc:
        raise InputError(f"{path}: cannot read the table ({exc})") from None
    missing = [c for c in (*columns, *numbers, *as_text) if c not in table.columns]
    if missing:
        raise InputError(f"{path}: missing column(s) {', '.join(missing)}")
    if table.empty:
        if not allow_empty:
            raise InputError(f"{path}: no rows")
        return table
    named = {*columns, *as_text}
    for column in [c for c in table.columns if c in numbers or (other_numbers and c not in named)]:
        if not pd.api.types.is_numeric_dtype(table[column]) or pd.api.types.is_bool_dtype(table[column]):
            not_numbers = table[column].notna()  # every cell of a True/False column
            if not pd.api.types.is_bool_dtype(table[column]):
                not_numbers &= pd.to_numeric(table[column], errors="coerce").isna()
            row = int(np.flatnonzero(not_numbers.to_numpy())[0])
            raise InputError(f"{path}:{row + 2}: {column}={table[column].iloc[row]!r} is not a number")
    for column in as_text:
        empty = np.flatnonzero(table[column].isna().to_numpy())
        if empty.size:
            raise InputError(f"{path}:{int(empty[0]) + 2}: no {column} (an empty cell)")
    for column, allowed in choices.items():
        wrong = np.flatnonzero(~table[column].isin(list(allowed)))
        if wrong.size:
            row = int(wrong[0])
            raise InputError(
                f"{path}:{row + 2}: {column}={table[column].iloc[row]!r}; expected one of {', '.join(allowed)}"
            )
    return table


def method_of(value: str, path: Path) -> Method:
    try:
        return Method(value)
    except ValueError:
        raise InputError(f"{path}: unknown method {value!r}; expected one of {', '.join(Method)}") from None


def metrics_of(row) -> TrackingMetrics:
    return TrackingMetrics(*(float(getattr(row, f)) for f in METRIC_FIELDS))


def metric_table(
    caption: str, rows: dict[Method, TrackingMetrics], reference: str, lead: Sequence[tuple[str, dict]] = ()
) -> Table:
    """One row per method and, beneath it, the paper's row for that reference (if published).

    `lead` adds columns between the source and the metrics: (header, {method: text}).
    """
    paper = {m: metrics for m, metrics in PAPER_TABLES.get(reference, {}).items() if m in rows}
    paper_cells = dict(metric_cells(paper)) if paper else {}
    header = ["Method", "source", *(h for h, _ in lead), *(METRIC_LABELS[f] for f in METRIC_FIELDS)]
    body = []
    for (label, cells), method in zip(metric_cells(rows), rows):
        body.append(
            [
                Cell(label),
                Cell("twin (sim)"),
                *(Cell(values[method], numeric=True) for _, values in lead),
                *(Cell(text, bold=best, numeric=True) for text, best in cells),
            ]
        )
        if label in paper_cells:
            body.append(
                [
                    Cell(label, muted=True),
                    Cell(PAPER_LABEL, muted=True),
                    *(Cell("", muted=True) for _ in lead),
                    *(Cell(text, bold=best, muted=True, numeric=True) for text, best in paper_cells[label]),
                ]
            )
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
