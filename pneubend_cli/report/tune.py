"""The report of a tune directory: paper gains against tuned ones on the training and held-out references,
the held-out results beside the paper's hardware values, and each method's optimisation.

Reads comparison.csv (every method, gains, set and reference), trials_<method>.csv and
importance_<method>.csv (the study as tune saved it), config.yaml and manifest.json.
"""

from pathlib import Path

import numpy as np
import pandas as pd

from pneubend_cli.analysis.paper_tables import PAPER_LABEL, PAPER_TABLES
from pneubend_cli.analysis.tables import format_value
from pneubend_cli.config.controller import Method
from pneubend_cli.report.common import config_section, method_of, provenance_section, read_table
from pneubend_cli.report.page import Cell, Collapsible, Facts, Figure, Paragraph, Report, Section, Table, svg_figure

METRICS = {"rmse_deg": "RMSE [deg]", "var_deg2": "Var [deg^2]", "max_abs_e_deg": "max |e| [deg]"}
# Optuna's trial states, as its trials table names them (not imported: a report needs no optimiser).
TRIAL_STATES = ("COMPLETE", "PRUNED", "FAIL", "RUNNING", "WAITING")


def tune_report(directory: Path, manifest: dict) -> Report:
    from pneubend_cli.tuning import report as figures

    path = directory / "comparison.csv"
    rows = read_table(path, numbers=list(METRICS), texts=("method", "reference"),
                      choices={"gains": ("paper", "tuned"), "set": ("train", "test")})  # fmt: skip
    methods = [method_of(m, path) for m in dict.fromkeys(rows["method"])]
    ranking = manifest.get("ranking") or []
    ranked_on = manifest.get("ranked_on", "test")  # "train" on the rig without --test
    optimisation = []
    for method in methods:
        trials = read_table(directory / f"trials_{method.value}.csv", numbers=("number", "value"),
                            choices={"state": TRIAL_STATES})  # fmt: skip
        blocks = [Figure(f"{method.label}: every trial's objective and the best so far.",
                         svg_figure(figures.history_figure(trials, method.label)))]  # fmt: skip
        importance_path = directory / f"importance_{method.value}.csv"
        if importance_path.is_file():
            importance = read_table(importance_path, numbers=("importance",), texts=("parameter",))
            importances = dict(zip(importance["parameter"], importance["importance"]))
            blocks.append(Figure(f"{method.label}: parameter importances.",
                                 svg_figure(figures.importance_figure(importances, method.label))))  # fmt: skip
        optimisation.append(Section(f"Optimisation: {method.label}", blocks))
    budget = manifest.get("budget") or {}
    facts = Facts(
        [
            ("methods", ", ".join(m.label for m in methods)),
            ("budget per method", f"{budget.get('trials')} trials" if budget.get("trials") else
             f"{budget.get('seconds')} s"),
            ("sampler", str(manifest.get("sampler", "not recorded"))),
            ("training references", ", ".join(manifest.get("train") or [])),
            ("held-out references", ", ".join(manifest.get("test") or [])),
            (f"ranking on {figures.SET_NAMES[ranked_on]} (tuned, mean RMSE)",
             " < ".join(ranking) or "not recorded"),
        ]
    )  # fmt: skip
    return Report(
        "Tuning",
        f"pneubend tune: {len(methods)} methods, the same budget each",
        [
            Section("Study", [facts]),
            Section(
                "Paper gains against tuned gains",
                [
                    Paragraph("Means over each set's references. Best tuned value of each set in bold."),
                    _means_table(rows, methods),
                    Figure(
                        f"Mean RMSE on {figures.SET_NAMES[ranked_on]}: paper gains (hatched) and tuned.",
                        svg_figure(figures.tuned_vs_paper_figure(rows, ranked_on)),
                    ),
                ],
            ),  # fmt: skip
            Section("Held-out references beside the paper", _paper_tables(rows, methods)),
            *optimisation,
            Section("Every evaluation", [Collapsible(f"comparison.csv ({len(rows)} rows)", [_every_row(rows)])]),
            config_section(directory, "config.yaml", "The config tuned: the paper's gains are its values."),
            provenance_section(
                manifest,
                [
                    ("study", str(manifest.get("study", "not recorded"))),
                    ("noise seed", str(manifest.get("noise_seed", "not recorded"))),
                    ("sampler seed", str(manifest.get("sampler_seed", "not recorded"))),
                ],
            ),  # fmt: skip
        ],
    )


def _means_table(rows: pd.DataFrame, methods: list[Method]) -> Table:
    means = rows.groupby(["set", "method", "gains"], sort=False)[list(METRICS)].mean()
    header = ["set", "Method", *(f"{label} {gains}" for label in METRICS.values() for gains in ("paper", "tuned"))]
    body = []
    for split in dict.fromkeys(rows["set"]):
        tuned_best = {m: means.xs((split, "tuned"), level=("set", "gains"))[m].min() for m in METRICS}
        for method in methods:
            cells = [Cell(split), Cell(method.label)]
            for metric in METRICS:
                for gains in ("paper", "tuned"):
                    value = float(means.loc[(split, method.value, gains), metric])
                    best = gains == "tuned" and value == tuned_best[metric]
                    cells.append(Cell(format_value(value), bold=best, numeric=True))
            body.append(cells)
    return Table("Paper gains against tuned gains, mean over each set", header, body)


def _paper_tables(rows: pd.DataFrame, methods: list[Method]) -> list:
    """Per held-out reference the paper published: twin with paper gains, twin tuned, paper (hardware)."""
    tables = []
    test = rows[rows["set"] == "test"]
    for reference in dict.fromkeys(test["reference"]):
        paper = PAPER_TABLES.get(reference)
        if not paper:
            continue
        body = []
        for method in methods:
            for gains in ("paper", "tuned"):
                run = test[
                    (test["reference"] == reference) & (test["method"] == method.value) & (test["gains"] == gains)
                ]
                if run.empty:
                    continue
                values = [float(run[m].iloc[0]) for m in METRICS]
                body.append([Cell(method.label), Cell(f"twin, {gains} gains"),
                             *(Cell(format_value(v), numeric=True) for v in values)])  # fmt: skip
            if method in paper:
                published = paper[method]
                values = [
                    published.rmse_deg,
                    published.var_deg2,
                    max(abs(published.e_max_deg), abs(published.e_min_deg)),
                ]
                body.append([Cell(method.label, muted=True), Cell(PAPER_LABEL, muted=True),
                             *(Cell(format_value(v), muted=True, numeric=True) for v in values)])  # fmt: skip
        tables.append(Table(f"Reference {reference}", ["Method", "source", *METRICS.values()], body))
    if not tables:
        return [Paragraph("None of the held-out references is one the paper published values for.")]
    return [Paragraph(f"max |e| of {PAPER_LABEL} is the larger of its |e_max| and |e_min|."), *tables]


def _every_row(rows: pd.DataFrame) -> Table:
    header = ["Method", "gains", "set", "reference", *METRICS.values(), "diverged"]
    body = []
    for row in rows.itertuples(index=False):
        values = [getattr(row, m) for m in METRICS]
        diverged = getattr(row, "diverged", "")
        body.append(
            [Cell(Method(row.method).label), Cell(row.gains), Cell(row.set), Cell(str(row.reference)),
             *(Cell("-" if np.isnan(v) else format_value(float(v)), numeric=True) for v in values),
             Cell("" if not isinstance(diverged, str) else diverged)]
        )  # fmt: skip
    return Table("Every evaluation of tune", header, body, css_class="runs")
