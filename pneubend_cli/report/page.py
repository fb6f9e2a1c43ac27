"""The report's building blocks (tables, figures, text, collapsible parts) and their rendering as one HTML page.

A directory kind describes its report as data (`Report` of `Section`s of blocks); this
module alone writes HTML. Every text that reaches the page goes through `html.escape`
here, so a value read from a file (a reference named `a<b`, say) is shown as written
and cannot change the page. Figures are matplotlib SVG inlined into the page; their
element ids are prefixed per figure so that several figures never share one. The
style sheet is in the page (no fetched CSS, scripts or fonts) and has print rules.
"""

import html
import io
import re
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from matplotlib.figure import Figure as MplFigure

# Text stays text in the SVG (smaller, searchable, crisp); ids are deterministic, so one directory
# always gives the same page. A 500 Hz log has 15,000-60,000 points per line: vertices closer than
# 0.5 pt to the drawn line are merged (about a screen pixel at the page's figure width), which keeps a
# comparison's page under a megabyte instead of several.
SVG_STYLE = {"svg.fonttype": "none", "svg.hashsalt": "pneubend-report", "path.simplify_threshold": 0.5}


@dataclass(frozen=True)
class Cell:
    """A table cell: `bold` marks the best value of a column, `muted` a row of another source."""

    text: str
    bold: bool = False
    muted: bool = False
    numeric: bool = False


@dataclass(frozen=True)
class Table:
    caption: str
    header: Sequence[str]  # each with its unit, e.g. "RMSE [deg]"
    rows: Sequence[Sequence[Cell]]
    css_class: str = "metrics"


@dataclass(frozen=True)
class Figure:
    caption: str
    svg: str  # an <svg> element, from `svg_figure`
    wide: bool = False  # the page's full width (a figure of several panels side by side)


@dataclass(frozen=True)
class Paragraph:
    text: str


@dataclass(frozen=True)
class Facts:
    """Label: value pairs (provenance, the grid of a sweep)."""

    items: Sequence[tuple[str, str]]


@dataclass(frozen=True)
class Preformatted:
    text: str


@dataclass(frozen=True)
class Collapsible:
    """Closed on screen (a long config, every run of a sweep), open when printed."""

    summary: str
    blocks: Sequence["Block"]


Block = Table | Figure | Paragraph | Facts | Preformatted | Collapsible


@dataclass(frozen=True)
class Section:
    title: str
    blocks: Sequence[Block]


@dataclass(frozen=True)
class Report:
    title: str
    subtitle: str
    sections: Sequence[Section] = field(default_factory=list)


def svg_figure(fig: "MplFigure") -> str:
    """The figure as an <svg> element (no XML prolog) and release it. Dated nothing: the page is reproducible."""
    import matplotlib.pyplot as plt  # a page of tables alone loads no plotting library

    from pneubend_cli.plots.style import STYLE  # matplotlib's too

    buffer = io.StringIO()
    with plt.rc_context({**STYLE, **SVG_STYLE}):
        fig.savefig(buffer, format="svg", metadata={"Date": None})
    plt.close(fig)
    text = buffer.getvalue()
    return text[text.index("<svg") :]


def keep_figure(fig: "MplFigure", path: Path, drawn: dict[str, str]) -> Path:
    """Save the figure at `path` and keep it in `drawn`, by file name, as the report's SVG; release it.

    A command draws each figure once: the file it saves and the figure its report shows. The SVG is drawn first,
    from the fresh figure, so it is the one `pneubend report` draws again from the saved files (a figure laid out
    for the file's resolution first can end a rounding apart).
    """
    from pneubend_cli.plots.style import save_figure  # matplotlib: only a page with figures loads it

    drawn[path.name] = svg_figure(fig)
    return save_figure(fig, path)


def drawn_svg(drawn: dict[str, str], name: str, draw: "Callable[[], MplFigure]") -> str:
    """The SVG of the figure a command saved as `name`: the one it kept in `drawn`, else `draw()`n now."""
    return drawn[name] if name in drawn else svg_figure(draw())


def render(report: Report) -> str:
    """The whole page as one string."""
    figures = _FigureIds()
    body = [f"<header><h1>{_e(report.title)}</h1><p class='subtitle'>{_e(report.subtitle)}</p></header>"]
    for section in report.sections:
        # A section of figures starts a page when printed, its heading never left alone at a page's foot.
        figured = " class='figures-section'" if any(isinstance(b, Figure) for b in section.blocks) else ""
        body.append(f"<section{figured}><h2>{_e(section.title)}</h2>")
        body += [_blocks(section.blocks, figures)]
        body.append("</section>")
    return _PAGE.format(title=_e(report.title), style=_STYLE, script=_SCRIPT, body="\n".join(body))


def _blocks(blocks: Sequence[Block], figures: "_FigureIds") -> str:
    """Consecutive figures share a row that wraps at the page's width."""
    out, row = [], []
    for block in [*blocks, None]:
        if isinstance(block, Figure):
            row.append(_block(block, figures))
            continue
        if row:
            out.append(f"<div class='figures'>{''.join(row)}</div>")
            row = []
        if block is not None:
            out.append(_block(block, figures))
    return "\n".join(out)


def _block(block: Block, figures: "_FigureIds") -> str:
    if isinstance(block, Table):
        return _table(block)
    if isinstance(block, Figure):
        wide = " wide" if block.wide else ""
        return (
            f"<figure class='plot{wide}'>{figures.prefixed(block.svg)}"
            f"<figcaption>{_e(block.caption)}</figcaption></figure>"
        )
    if isinstance(block, Paragraph):
        return f"<p>{_e(block.text)}</p>"
    if isinstance(block, Facts):
        items = "".join(f"<dt>{_e(label)}</dt><dd>{_e(value)}</dd>" for label, value in block.items)
        return f"<dl class='facts'>{items}</dl>"
    if isinstance(block, Preformatted):
        return f"<pre>{_e(block.text)}</pre>"
    if isinstance(block, Collapsible):
        inner = _blocks(block.blocks, figures)
        return f"<details><summary>{_e(block.summary)}</summary>{inner}</details>"
    raise TypeError(f"not a report block: {block!r}")


def _table(table: Table) -> str:
    numeric = [cell.numeric for cell in table.rows[0]] if table.rows else [False] * len(table.header)
    # A long setting path may break after its dots rather than widen the table past the page.
    headers = [_e(h).replace(".", ".<wbr>") for h in table.header]
    head = "".join(
        f"<th scope='col' class='num'>{h}</th>" if num else f"<th scope='col'>{h}</th>"
        for h, num in zip(headers, numeric)
    )
    rows = []
    for row in table.rows:
        muted = " class='muted'" if row and all(c.muted for c in row) else ""
        cells = []
        for cell in row:
            text = f"<strong>{_e(cell.text)}</strong>" if cell.bold else _e(cell.text)
            cells.append(f"<td class='num'>{text}</td>" if cell.numeric else f"<td>{text}</td>")
        rows.append(f"<tr{muted}>{''.join(cells)}</tr>")
    return (
        f"<div class='table-wrap'><table class='{_e(table.css_class)}'><caption>{_e(table.caption)}</caption>"
        f"<thead><tr>{head}</tr></thead><tbody>{''.join(rows)}</tbody></table></div>"
    )


class _FigureIds:
    """Gives each inlined SVG its own id prefix: matplotlib names clip paths and styles alike in every figure."""

    _ID = re.compile(r'\bid="([^"]+)"')
    _REF = re.compile(r'(url\(#|href="#)')

    def __init__(self) -> None:
        self.count = 0

    def prefixed(self, svg: str) -> str:
        self.count += 1
        prefix = f"fig{self.count}-"
        svg = self._ID.sub(lambda m: f'id="{prefix}{m.group(1)}"', svg)
        return self._REF.sub(lambda m: m.group(1) + prefix, svg)


def _e(text: object) -> str:
    return html.escape(str(text), quote=True)


_PAGE = """<!DOCTYPE html>
<html lang="en">
<head>
<meta charset="utf-8">
<meta name="viewport" content="width=device-width, initial-scale=1">
<title>{title}</title>
<style>{style}</style>
</head>
<body>
<main>
{body}
</main>
<script>{script}</script>
</body>
</html>
"""

_STYLE = """
:root { color-scheme: light; }
body { margin: 0; background: #fff; color: #1a1a1a;
  font: 15px/1.45 system-ui, -apple-system, "Segoe UI", "DejaVu Sans", sans-serif; }
main { max-width: 1180px; margin: 0 auto; padding: 1.2rem 1.5rem 3rem; }
header { border-bottom: 2px solid #1a1a1a; margin-bottom: 1rem; }
h1 { font-size: 1.6rem; margin: 0.4rem 0 0.2rem; }
h2 { font-size: 1.2rem; margin: 1.6rem 0 0.6rem; border-bottom: 1px solid #ccc; padding-bottom: 0.2rem; }
.subtitle { color: #555; margin: 0 0 0.6rem; }
.table-wrap { overflow-x: auto; margin: 0.6rem 0 1.2rem; }
table { border-collapse: collapse; font-variant-numeric: tabular-nums; }
caption { text-align: left; font-weight: 600; padding-bottom: 0.3rem; }
th, td { padding: 0.2rem 0.7rem; border-bottom: 1px solid #e3e3e3; white-space: nowrap; }
th { text-align: left; border-bottom: 1.5px solid #1a1a1a; font-weight: 600; white-space: normal;
  max-width: 12em; vertical-align: bottom; }
td { text-align: left; }
th.num, td.num { text-align: right; }
tr.muted td { color: #6b6b6b; font-size: 0.92em; }
tr.muted td:first-child { visibility: hidden; }
.figures { display: flex; flex-wrap: wrap; gap: 1rem 2rem; }
figure.plot { margin: 0.4rem 0 1rem; flex: 1 1 460px; max-width: 580px; }
figure.plot.wide { max-width: none; flex-basis: 100%; }
figure.plot svg { width: 100%; height: auto; display: block; }
figcaption { color: #444; font-size: 0.9em; margin-top: 0.3rem; }
dl.facts { display: grid; grid-template-columns: max-content 1fr; gap: 0.15rem 1.2rem; }
dl.facts dt { font-weight: 600; }
dl.facts dd { margin: 0; overflow-wrap: anywhere; }
details { margin: 0.6rem 0; }
summary { cursor: pointer; font-weight: 600; }
pre { background: #f6f6f6; padding: 0.7rem; overflow-x: auto; font-size: 0.85em; line-height: 1.3; }
@media print {
  @page { size: A4; margin: 14mm; }
  body { font-size: 10pt; }
  main { max-width: none; padding: 0; }
  h2 { break-after: avoid; }
  .table-wrap { overflow: visible; }
  table.metrics, figure.plot { break-inside: avoid; }
  figure.plot { max-width: 48%; flex-basis: 45%; }
  figure.plot.wide { max-width: 100%; }
  summary { list-style: none; }
  section.figures-section { break-before: page; }
  pre { white-space: pre-wrap; background: none; border: 1px solid #ccc; columns: 2; column-gap: 2em;
    font-size: 7.5pt; }
}
"""

# Printing opens every collapsed part, so the paper copy holds the whole report; nothing is fetched.
_SCRIPT = """
window.addEventListener("beforeprint", () => {
  for (const d of document.querySelectorAll("details")) d.open = true;
});
"""
