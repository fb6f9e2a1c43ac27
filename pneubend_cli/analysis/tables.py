"""Render a method x metric table (one reference) as Markdown, LaTeX (booktabs) or a rich console table.

The best value of each metric is in bold. When the paper published a table for the
reference, its values are shown beside, labelled "paper (hardware)".
"""

from rich.markup import escape
from rich.table import Table

from pneubend_cli.analysis.metrics import METRIC_LABELS, TrackingMetrics, best_values
from pneubend_cli.analysis.paper_tables import PAPER_LABEL
from pneubend_cli.config.controller import Method

MetricRows = dict[Method, TrackingMetrics]
FIELDS = TrackingMetrics._fields


UNDEFINED = "undefined"


def format_value(value: float | None) -> str:
    """Three significant figures with trailing zeros kept, as the paper prints them (3.00, 0.846);
    an undefined figure (None) as the word, never `nan`."""
    return UNDEFINED if value is None else f"{value:#.3g}".rstrip(".")


def published(rows: MetricRows, paper: MetricRows | None) -> MetricRows:
    """The paper's rows for the methods in `rows`; empty when it published none of them (the inverse-model
    methods are this project's, not the paper's), so no table gets a paper block without rows."""
    return {m: paper[m] for m in rows if m in paper} if paper else {}


def metric_cells(rows: MetricRows) -> list[tuple[Method, list[tuple[str, bool]]]]:
    """(method, [(text, is_best) per metric]) for each row."""
    best = best_values(list(rows.values()))
    return [
        (
            method,
            [
                (format_value(getattr(m, f)), getattr(m, f) is not None and getattr(m, f) == getattr(best, f))
                for f in FIELDS
            ],
        )
        for method, m in rows.items()
    ]


def paired_rows(rows: MetricRows, paper: MetricRows | None) -> list[tuple[Method, bool, list[tuple[str, bool]]]]:
    """(method, from the paper, [(text, is_best) per metric]) for each method of `rows`, each followed by the
    paper's row for it where the paper published one; the best of each source marked."""
    shown = published(rows, paper)
    paper_cells = dict(metric_cells(shown)) if shown else {}
    out = []
    for method, cells in metric_cells(rows):
        out.append((method, False, cells))
        if method in paper_cells:
            out.append((method, True, paper_cells[method]))
    return out


def markdown_row(cells: list[str]) -> str:
    """One row of a Markdown table, each pipe inside a cell escaped (``max |e|`` would split its cell)."""
    return "| " + " | ".join(cell.replace("|", "\\|") for cell in cells) + " |"


def markdown_table(reference: str, rows: MetricRows, paper: MetricRows | None) -> str:
    header = markdown_row(["Method", *(METRIC_LABELS[f] for f in FIELDS)])
    rule = "|---|" + "---:|" * len(FIELDS)
    blocks = [(f"twin (sim), reference `{reference}`", rows)]
    if published(rows, paper):
        blocks.append((PAPER_LABEL, published(rows, paper)))
    out = []
    for title, block in blocks:
        out += [f"**{title}**", "", header, rule]
        for method, cells in metric_cells(block):
            out.append(markdown_row([method.label, *(f"**{t}**" if b else t for t, b in cells)]))
        out.append("")
    return "\n".join(out)


_LATEX_HEADER = (
    r"$e_\text{max}$ [deg] & $e_\text{min}$ [deg] & $|e|_\text{ave}$ [\%] & RMSE [deg] & Var [$\text{deg}^2$]"
)


def latex_table(reference: str, rows: MetricRows, paper: MetricRows | None) -> str:
    """A booktabs table like the paper's Tables III/IV; needs amsmath and booktabs."""
    lines = [
        r"\begin{table}[htb]",
        r"\centering",
        rf"\caption{{Performance metrics of tracking the {_latex_escape(reference)} reference.}}",
        r"\begin{tabular}{lrrrrr}",
        r"\toprule",
        r"Method & " + _LATEX_HEADER + r" \\",
        r"\midrule",
    ]
    blocks = [rows]
    if published(rows, paper):
        blocks.append(published(rows, paper))
    for index, block in enumerate(blocks):
        if index:
            lines += [r"\midrule", rf"\multicolumn{{6}}{{l}}{{\emph{{{PAPER_LABEL}}}}} \\"]
        for method, cells in metric_cells(block):
            texts = [rf"\textbf{{{t}}}" if b else t for t, b in cells]
            lines.append(_latex_escape(method.label) + " & " + " & ".join(texts) + r" \\")
    lines += [r"\bottomrule", r"\end{tabular}", r"\end{table}", ""]
    return "\n".join(lines)


def console_table(reference: str, rows: MetricRows, paper: MetricRows | None) -> Table:
    """One row per method from the twin and, beneath it in dim, the paper's row; best of each source in bold."""
    table = Table(title=f"reference {reference}", title_justify="left")
    table.add_column("Method", no_wrap=True)
    table.add_column("source", no_wrap=True)
    for f in FIELDS:
        table.add_column(escape(METRIC_LABELS[f].replace(" [", "\n[")), justify="right")  # unit beneath
    for method, from_paper, cells in paired_rows(rows, paper):
        texts = [f"[bold]{t}[/bold]" if b else t for t, b in cells]
        if from_paper:
            table.add_row("", PAPER_LABEL, *texts, style="dim")
        else:
            table.add_row(method.label, "sim", *texts)
    return table


def _latex_escape(text: str) -> str:
    return text.replace("_", r"\_").replace("%", r"\%")
