"""The report of a robust directory: per method the medians with their CIs, the paired ratios to the
baselines and the win rates, beside the paper's single-rig values, and the distributions over the plants.

Reads summary.csv, ratios.csv and samples.csv (as `robust` wrote them), nominal_config.yaml and
manifest.json (the variation and the seed).
"""

from functools import partial
from pathlib import Path

import numpy as np
import pandas as pd

from pneubend_cli.analysis.paper_tables import PAPER_LABEL, PAPER_TABLES
from pneubend_cli.analysis.robustness import BASELINES, METRICS, NOTE, ci_text, markdown_summary
from pneubend_cli.analysis.tables import format_value
from pneubend_cli.config.controller import Method
from pneubend_cli.core.csv_columns import read_table
from pneubend_cli.report.common import METHOD_COLUMN, config_section, provenance_section
from pneubend_cli.report.page import (
    Cell,
    Collapsible,
    Facts,
    Figure,
    Paragraph,
    Preformatted,
    Report,
    Section,
    Table,
    drawn_svg,
)


def robust_report(directory: Path, manifest: dict, drawn: dict[str, str]) -> Report:
    # scipy.stats and matplotlib: loaded for this kind's page alone
    from pneubend_cli.plots.robust import RATIOS_PNG, SPREAD_PNG, ratio_figure, spread_figure

    summary = read_table(directory / "summary.csv", numbers=("samples", "failed", "win_rate", "tied"),
                         texts=("reference",), choices=METHOD_COLUMN, other_numbers=True)  # fmt: skip
    samples = read_table(directory / "samples.csv", ["diverged_quantity"],
                         numbers=("sample", *(metric for metric, _ in METRICS)), texts=("reference",),
                         choices={**METHOD_COLUMN, "status": ("completed", "diverged")},
                         other_numbers=True)  # fmt: skip
    labels = {name: Method(name).label for name in dict.fromkeys(summary["method"])}
    tables = [_summary_table(reference, rows, labels) for reference, rows in summary.groupby("reference", sort=False)]
    figures = []
    wide = samples["reference"].nunique() > 1  # a column of panels per reference
    if (samples["status"] == "completed").any():
        spread = drawn_svg(drawn, SPREAD_PNG, partial(spread_figure, samples, labels))
        figures.append(Figure("RMSE, Var and max |e| over the sampled plants, one violin per method.", spread,
                              wide=wide))  # fmt: skip
        if any(b in set(samples["method"]) for b in BASELINES):
            figures.append(Figure("Per-plant RMSE ratio of each method to each baseline; 1 is no change.",
                                  drawn_svg(drawn, RATIOS_PNG, partial(ratio_figure, samples, labels)),
                                  wide=wide))  # fmt: skip
    variations = manifest.get("variations") or {}
    facts = Facts(
        [
            ("plants sampled", str(manifest.get("samples", "not recorded"))),
            ("runs", str(manifest.get("runs", "not recorded"))),
            *((f"varied: {path}", str(text)) for path, text in variations.items()),
            ("redrawn (invalid) plants", str(manifest.get("redrawn_samples", "not recorded"))),
            ("ran on", str(manifest.get("runner", "not recorded"))),
        ]
    )
    return Report(
        "Robustness",
        f"pneubend robust: {manifest.get('samples', '?')} sampled plants, every method on each",
        [
            Section("Variation", [facts]),
            Section(
                "Per method",
                [Paragraph(NOTE + " Best median of each column in bold."), *tables, *_paper_tables(summary, labels)],
            ),
            Section("Distributions", figures or [Paragraph("No run completed: nothing to draw.")]),
            Section("As Markdown", [Collapsible("summary.md", [Preformatted(markdown_summary(summary, labels))])]),
            config_section(directory, "nominal_config.yaml", "The nominal config the plants were sampled around."),
            provenance_section(manifest),
        ],
    )


def _summary_table(reference: str, rows: pd.DataFrame, labels: dict[str, str]) -> Table:
    ratio_names = [b for b in BASELINES if f"rmse_ratio_to_{b}_median" in rows]
    ratio_labels = [f"RMSE / {labels.get(b, b)}" for b in ratio_names]
    header = ["Method", "failed", *(label for _, label in METRICS), *ratio_labels, "wins", "tied"]
    best = {metric: _best(rows[f"{metric}_median"].to_numpy()) for metric, _ in METRICS}
    body = []
    for row in rows.to_dict("records"):
        cells = [
            Cell(labels.get(row["method"], row["method"])),
            Cell(f"{row['failed']}/{row['samples']}", numeric=True),
        ]
        for metric, _ in METRICS:
            cells.append(
                Cell(ci_text(row, metric, format_value), bold=row[f"{metric}_median"] == best[metric], numeric=True)
            )
        cells += [Cell(ci_text(row, f"rmse_ratio_to_{b}", format_value), numeric=True) for b in ratio_names]
        cells += [Cell(f"{row['win_rate']:.0%}", numeric=True), Cell(str(int(row["tied"])), numeric=True)]
        body.append(cells)
    return Table(f"Reference {reference}", header, body)


def _paper_tables(summary: pd.DataFrame, labels: dict[str, str]) -> list:
    """The paper's one-rig RMSE and Var beside the medians over the plants, for the references it published."""
    tables = []
    for reference, rows in summary.groupby("reference", sort=False):
        paper = PAPER_TABLES.get(reference)
        if not paper:
            continue
        body = []
        for row in rows.to_dict("records"):
            published = next((m for method, m in paper.items() if method.value == row["method"]), None)
            cells = [Cell(labels.get(row["method"], row["method"])),
                     Cell(ci_text(row, "rmse_deg", format_value).split(" [")[0], numeric=True),
                     Cell(ci_text(row, "var_deg2", format_value).split(" [")[0], numeric=True)]  # fmt: skip
            if published is None:
                cells += [Cell("-", muted=True), Cell("-", muted=True)]
            else:
                cells += [Cell(format_value(published.rmse_deg), muted=True, numeric=True),
                          Cell(format_value(published.var_deg2), muted=True, numeric=True)]  # fmt: skip
            body.append(cells)
        header = ["Method", "RMSE [deg] median", "Var [deg^2] median", f"RMSE [deg] {PAPER_LABEL}",
                  f"Var [deg^2] {PAPER_LABEL}"]  # fmt: skip
        tables.append(Table(f"Reference {reference}: the twin's plants beside the paper's rig", header, body))
    return tables


def _best(medians: np.ndarray) -> float:
    """The lowest defined median, NaN when none is defined (then nothing is bold)."""
    defined = medians[~np.isnan(medians)]
    return float(defined.min()) if defined.size else np.nan
