"""The report of a tune directory: paper gains against tuned ones on the training and held-out references,
with intervals across repeats, the held-out results beside the paper's hardware values, and each method's
optimisation.

Reads comparison.csv (every method, repeat, gains, set and reference), studies.csv (every
study's trials and wall time), trials_<method>.csv and importance_<method>.csv (the
studies as tune saved them), config.yaml and manifest.json (its budget, warnings and ranking lines).
"""

from functools import partial
from pathlib import Path

import numpy as np
import pandas as pd

from pneubend_cli.analysis.paper_tables import PAPER_LABEL, PAPER_TABLES
from pneubend_cli.analysis.tables import format_value
from pneubend_cli.config.controller import Method
from pneubend_cli.core.csv_columns import read_table
from pneubend_cli.report.common import METHOD_COLUMN, config_section, provenance_section
from pneubend_cli.report.page import Cell, Collapsible, Facts, Figure, Paragraph, Report, Section, Table, drawn_svg

METRICS = {"rmse_deg": "RMSE [deg]", "var_deg2": "Var [deg^2]", "max_abs_e_deg": "max |e| [deg]"}
# Optuna's trial states, as its trials table names them (not imported: a report needs no optimiser).
TRIAL_STATES = ("COMPLETE", "PRUNED", "FAIL", "RUNNING", "WAITING")


def tune_report(directory: Path, manifest: dict, drawn: dict[str, str]) -> Report:
    from pneubend_cli.tuning import report as figures  # optuna and matplotlib: this kind's page alone

    path = directory / "comparison.csv"
    rows = read_table(path, numbers=[*METRICS, "repeat"], texts=("reference",),
                      choices={**METHOD_COLUMN, "gains": ("paper", "tuned"), "set": ("train", "test")})  # fmt: skip
    studies = read_table(directory / "studies.csv", numbers=("repeat", "trials", "wall_s", "sampler_seed"),
                         texts=("method",))  # fmt: skip
    methods = [Method(m) for m in dict.fromkeys(rows["method"])]
    ranked_on = manifest.get("ranked_on", "test")  # "train" on the rig without --test
    table = figures.summary_table(rows, studies)
    optimisation = []
    for method in methods:
        trials = read_table(directory / f"trials_{method.value}.csv", numbers=("number", "value"),
                            choices={"state": TRIAL_STATES})  # fmt: skip
        history = drawn_svg(drawn, f"history_{method.value}.png", partial(figures.history_figure, trials, method.label))
        blocks = [Figure(f"{method.label}: every trial's objective and each repeat's best so far; trial 0 is the "
                         "config's gains.", history)]  # fmt: skip
        importance_path = directory / f"importance_{method.value}.csv"
        if importance_path.is_file():
            importance = read_table(importance_path, numbers=("importance",), texts=("parameter",))
            importances = dict(zip(importance["parameter"], importance["importance"]))
            blocks.append(Figure(f"{method.label}: parameter importances.",
                                 drawn_svg(drawn, f"importance_{method.value}.png",
                                           partial(figures.importance_figure, importances, method.label))))  # fmt: skip
        optimisation.append(Section(f"Optimisation: {method.label}", blocks))
    budget = manifest.get("budget") or {}
    facts = Facts(
        [
            ("methods", ", ".join(m.label for m in methods)),
            ("budget per method and repeat", f"{budget.get('trials')} trials" if budget.get("trials") else
             f"{budget.get('seconds')} s"),
            ("repeats (independent studies per method)", str(manifest.get("repeats", 1))),
            ("objective", str(manifest.get("objective", "not recorded"))),
            ("sampler", str(manifest.get("sampler", "not recorded"))),
            ("training references", ", ".join(manifest.get("train") or [])),
            ("held-out references", ", ".join(manifest.get("test") or [])),
        ]
    )  # fmt: skip
    lines = manifest.get("summary_lines") or []
    return Report(
        "Tuning",
        f"pneubend tune: {len(methods)} methods, the same budget each",
        [
            Section("Study", [facts, *(Paragraph(line) for line in lines)]),
            Section(
                "Paper gains against tuned gains",
                [
                    Paragraph(
                        figures.UNITS + ". Best tuned mean of each set in bold; 'tuned worse' counts the "
                        "repeats in which the tuned RMSE is above the config's."
                    ),
                    _means_table(table, figures.formatted_table(table)),
                    Figure(
                        f"Mean RMSE on {figures.SET_NAMES[ranked_on]}: paper gains (hatched) and tuned, with the "
                        "interval across repeats.",
                        drawn_svg(
                            drawn, figures.TUNED_VS_PAPER_PNG, partial(figures.tuned_vs_paper_figure, table, ranked_on)
                        ),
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
                    ("noise seed (training)", str(manifest.get("noise_seed", "not recorded"))),
                    ("noise seed (held out)", str(manifest.get("test_noise_seed", "not recorded"))),
                    (
                        "sampler seeds",
                        ", ".join(
                            map(str, manifest.get("sampler_seeds") or [manifest.get("sampler_seed", "not recorded")])
                        ),
                    ),
                ],
            ),  # fmt: skip
        ],
    )


def _means_table(table: pd.DataFrame, shown: pd.DataFrame) -> Table:
    """The summary `table` as the report's table, from its text form `shown` (`formatted_table`)."""
    body = []
    for split in dict.fromkeys(table.index.get_level_values("set")):
        part = table.xs(split, level="set", drop_level=False)
        best = {c: part[c].min() for c in table.columns if c.endswith(" tuned")}
        for key, row in shown.loc[part.index].iterrows():
            cells = [Cell(key[1]), Cell(key[0])]
            for column, text in row.items():
                bold = column in best and table.loc[key, column] == best[column]
                cells.append(Cell(text, bold=bold, numeric=True))
            body.append(cells)
    return Table("Paper gains against tuned gains, mean over each set", ["set", "Method", *shown.columns], body)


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
                if gains == "paper":
                    run = run[run["repeat"] == run["repeat"].min()]  # one evaluation, listed once per repeat
                if run.empty:
                    continue
                values = [float(run[m].fillna(np.inf).mean()) for m in METRICS]  # a diverged repeat: inf
                source = f"twin, {gains} gains" + (f" (mean of {len(run)} repeats)" if len(run) > 1 else "")
                body.append([Cell(method.label), Cell(source),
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
    header = ["Method", "repeat", "gains", "set", "reference", *METRICS.values(), "diverged"]
    body = []
    for row in rows.itertuples(index=False):
        values = [getattr(row, m) for m in METRICS]
        diverged = getattr(row, "diverged", "")
        body.append(
            [Cell(Method(row.method).label), Cell(str(int(row.repeat))), Cell(row.gains), Cell(row.set),
             Cell(str(row.reference)),
             *(Cell("-" if np.isnan(v) else format_value(float(v)), numeric=True) for v in values),
             Cell("" if not isinstance(diverged, str) else diverged)]
        )  # fmt: skip
    return Table("Every evaluation of tune", header, body, css_class="runs")
