"""How every figure looks: one IEEE column wide, 8 pt text, one colour per method, legends above the data.

Sized for one IEEE column (3.5 in) with 8 pt text, so the figures drop into a paper as
they are; pdf and svg keep them vector. Legends sit above the axes, outside, so they
never hide data.
"""

from collections.abc import Sequence
from pathlib import Path
from typing import NamedTuple

import matplotlib.pyplot as plt
import pandas as pd
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from pneubend_cli.config.controller import Method
from pneubend_cli.core.output_dirs import create_output

COLUMN_WIDTH_IN = 3.5
STYLE = {
    "font.size": 8,
    "axes.labelsize": 8,
    "axes.titlesize": 8,
    "figure.titlesize": 8,
    "legend.fontsize": 7,
    "xtick.labelsize": 7,
    "ytick.labelsize": 7,
    "lines.linewidth": 0.8,
    "axes.grid": True,
    "grid.linewidth": 0.3,
    "savefig.dpi": 300,
}
# One colour per method, the same in every figure.
METHOD_COLORS = {
    Method.PID.label: "tab:gray",
    Method.FF_STATIC.label: "tab:green",
    Method.FF_ADAPTIVE.label: "tab:orange",
    Method.FB_ADAPTIVE.label: "tab:purple",
    Method.TWO_DOF.label: "tab:blue",
}
REFERENCE_STYLE = {"color": "black", "linestyle": "--", "linewidth": 0.8}
# Branches of a hysteresis loop (identification runs, which have no method colour).
LOADING_COLOR, UNLOADING_COLOR = "tab:red", "tab:blue"
# A second run of the same method keeps its colour and changes its line.
REPEAT_LINESTYLES = ("-", "--", ":", "-.")
FORMATS = ("png", "pdf", "svg")


def user_text(text: object) -> str:
    """`text` that came from a user (a reference's or a directory's name, a swept value) as a figure shows it:
    every `$` escaped, so matplotlib draws it and never parses it as mathtext (which may fail on it)."""
    return str(text).replace("$", r"\$")


class Trace(NamedTuple):
    """One run's log as a figure draws it."""

    label: str  # legend entry
    method: str | None  # the method's label, which fixes the colour; None for an identification run
    log: pd.DataFrame


class AxisLabels(NamedTuple):
    """Axis labels with units, and the quantities' names for legends; a CSV identified in its own units
    names its own columns ("voltage [V]", "stroke [mm]") and keeps its time unit (`time_unit`: the
    figures draw the time, held in s, in that unit)."""

    pressure: str = "pressure [kPa]"
    angle: str = "bending angle [deg]"
    time: str = "time [s]"
    input_name: str = "pressure"
    output_name: str = "angle"
    time_unit: str = "s"


PAPER_LABELS = AxisLabels()


def line_styles(traces: Sequence[Trace]) -> list[dict]:
    """Colour and line style of each trace: its method's colour, a new line style for a repeated method."""
    styles, seen = [], {}
    for index, trace in enumerate(traces):
        key = trace.method or trace.label
        repeat = seen.get(key, 0)
        seen[key] = repeat + 1
        color = METHOD_COLORS.get(trace.method, f"C{index % 10}")
        styles.append({"color": color, "linestyle": REPEAT_LINESTYLES[repeat % len(REPEAT_LINESTYLES)]})
    return styles


def new_figure(rows: int, height_in: float, **subplot_kw) -> tuple[Figure, list[Axes]]:
    with plt.rc_context(STYLE):
        fig, axes = plt.subplots(
            rows, 1, figsize=(COLUMN_WIDTH_IN, height_in), layout="constrained", squeeze=False, **subplot_kw
        )
    return fig, list(axes[:, 0])


def legend_above(fig: Figure, axes: Sequence[Axes], title: str | None = None, max_columns: int = 3) -> None:
    """One legend for the figure, outside the axes at the top, with every labelled line of `axes`,
    headed by the title."""
    handles, labels = [], []
    for ax in axes:
        for handle, label in zip(*ax.get_legend_handles_labels()):
            if label not in labels:
                handles.append(handle)
                labels.append(label)
    with plt.rc_context(STYLE):
        if handles:
            # The title heads the legend: a suptitle would compete with it for the top of the figure.
            fig.legend(
                handles,
                labels,
                loc="outside upper center",
                ncols=min(max_columns, len(handles)),
                frameon=False,
                title=user_text(title) if title else title,
                title_fontsize=STYLE["font.size"],
            )
        elif title:
            fig.suptitle(user_text(title))


def laid_out(fig: Figure) -> Figure:
    """`fig` with its constrained layout computed now, once, and kept: each file saved from it (a PNG, then the
    report's SVG) draws it without laying it out again, which costs as much as drawing it, and every format
    places the axes and the legend alike. Laid out at the PNG's resolution, as saving the PNG would lay it out
    (and the PNG reuses the text measured for it)."""
    engine = fig.get_layout_engine()
    if engine is not None:
        with plt.rc_context(STYLE):
            fig.set_dpi(STYLE["savefig.dpi"])
            engine.execute(fig)
        fig.set_layout_engine("none")
    return fig


def save_figure(fig: Figure, path: Path, close: bool = True) -> Path:
    """Save (format from the suffix: png, pdf, svg) and release the figure unless `close` is False (it is saved
    again); never through a link at `path`."""
    try:
        with create_output(path) as handle, plt.rc_context(STYLE):
            fig.savefig(handle, format=path.suffix.lstrip(".").lower())
    finally:
        if close:
            plt.close(fig)
    return path
