"""Figure kinds by name, the log columns each needs, and writing a set of them.

The one path by which `run`, `compare`, `identify` and `plot` draw: a kind's figure is
written as `<kind><suffix>.<format>` in the output directory.
"""

from collections.abc import Callable, Sequence
from pathlib import Path
from typing import NamedTuple

import pandas as pd
from matplotlib.figure import Figure

from pneubend_cli.plots.hysteresis import deadzones_figure, fit_figure, hysteresis_figure, loop_figure
from pneubend_cli.plots.style import PAPER_LABELS, AxisLabels, Trace, laid_out, save_figure
from pneubend_cli.plots.tracking import error_figure, gains_figure, pressure_figure, tracking_figure


class TraceKind(NamedTuple):
    figure: Callable[..., Figure]  # (traces, title, labels) -> Figure
    columns: tuple[str, ...]  # log columns it needs


# Keyed in the order of plots.names.TRACE_KIND_NAMES.
TRACE_KINDS = {
    "tracking": TraceKind(tracking_figure, ("t_s", "ref_deg", "angle_deg", "err_deg")),
    "error": TraceKind(error_figure, ("t_s", "err_deg")),
    "pressure": TraceKind(pressure_figure, ("t_s", "pressure_kpa")),
    "gains": TraceKind(gains_figure, ("t_s", "kp_fb", "kff", "ref_deg")),
    "loop": TraceKind(loop_figure, ("pressure_kpa", "angle_deg")),
}
HYSTERESIS_COLUMNS = ("t_s", "pressure_kpa", "angle_deg")
DEADZONE_TABLE_COLUMNS = ("direction", "angle_deg", "pressure_kpa", "width_kpa")
FIT_TABLE_COLUMNS = ("t_s", "pressure_kpa", "angle_deg", "model_deg", "segment")


class Identification(NamedTuple):
    """What an identification directory holds for its figures."""

    trace: Trace  # log.csv: pressure (and its reference), angle over time
    dead_zones: pd.DataFrame | None  # deadzones.csv (needed by kind "deadzones")
    fit: pd.DataFrame | None  # fit.csv: measured and model angle, segment 0 fitted, > 0 held out ("fit")
    labels: AxisLabels


def missing_columns(frame: pd.DataFrame, columns: Sequence[str]) -> list[str]:
    return [c for c in columns if c not in frame.columns]


def write_trace_figures(
    traces: Sequence[Trace],
    kinds: Sequence[str],
    out_dir: Path,
    suffix: str = "",
    fmt: str = "png",
    title: str | None = None,
    labels: AxisLabels = PAPER_LABELS,
) -> list[Path]:
    """One figure per kind, every trace overlaid. The logs must have each kind's columns."""
    return [save_figure(trace_figure(kind, traces, title, labels), out_dir / f"{kind}{suffix}.{fmt}") for kind in kinds]


def trace_figure(
    kind: str, traces: Sequence[Trace], title: str | None = None, labels: AxisLabels = PAPER_LABELS
) -> Figure:
    """One kind's figure of `traces`, laid out once (`style.laid_out`): every path that draws a kind draws it so."""
    return laid_out(TRACE_KINDS[kind].figure(traces, title, labels))


def write_identify_figures(
    identification: Identification, kinds: Sequence[str], out_dir: Path, suffix: str = "", fmt: str = "png"
) -> list[Path]:
    """The identification kinds (record, loop, pressure, dead zones, fit) of one identification."""
    return [save_figure(identify_figure(identification, kind), out_dir / f"{kind}{suffix}.{fmt}") for kind in kinds]


def identify_figure(identification: Identification, kind: str) -> Figure:
    """One identification kind: the record, a trace kind of it, the dead zones or the fit."""
    labels = identification.labels
    if kind == "hysteresis":
        return hysteresis_figure(identification.trace, None, labels)
    if kind == "deadzones":
        return deadzones_figure(identification.dead_zones, None, labels)
    if kind == "fit":
        return fit_figure(identification.fit, None, labels)
    return TRACE_KINDS[kind].figure([identification.trace], None, labels)
