"""Figures of hysteresis: the loop (paper Fig. 3b), the identification record (Fig. 3), dead zones, the fit.

A loop's branches follow the measured pressure: loading while it rises, unloading while
it falls, turning where it has come back a couple of percent of its range.
"""

from collections.abc import Sequence

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from pneubend_cli.config.identify import DEFAULT_MIN_SWING_FRACTION
from pneubend_cli.identification.deadzones import DOWN_TO_UP, UP_TO_DOWN, branch_signs
from pneubend_cli.identification.record import TIME_UNITS_S, input_reversals
from pneubend_cli.plots.style import (
    LOADING_COLOR,
    PAPER_LABELS,
    REFERENCE_STYLE,
    STYLE,
    UNLOADING_COLOR,
    AxisLabels,
    Trace,
    legend_above,
    line_styles,
    new_figure,
)

HELD_OUT_COLOR, FITTED_COLOR, MEASURED_COLOR = "tab:orange", "tab:blue", "0.6"
DEADZONE_HEADROOM = 1.12
TIME_TICKS = 5


def loop_figure(traces: Sequence[Trace], title: str | None = None, labels: AxisLabels = PAPER_LABELS) -> Figure:
    """Angle against pressure (paper Fig. 3b), for identification and tracking runs alike.

    An identification run's branches are coloured (loading red, unloading blue); a
    tracking run keeps its method's colour, loading solid and unloading dotted.
    """
    with plt.rc_context(STYLE):
        fig, (ax,) = new_figure(1, 3.0)
        for trace, style in zip(traces, line_styles(traces)):
            if trace.method is None:
                _draw_branches(ax, trace.log, f"{trace.label} " if len(traces) > 1 else "")
            else:
                _draw_branches(ax, trace.log, "", color=style["color"])
                ax.plot([], [], label=trace.label, color=style["color"])
        if any(trace.method is not None for trace in traces):
            ax.plot([], [], color="black", label="loading")
            ax.plot([], [], color="black", linestyle=":", label="unloading")
        ax.set_xlabel(labels.pressure)
        ax.set_ylabel(labels.angle)
        legend_above(fig, [ax], title)
    return fig


def model_loop_figure(
    traces: Sequence[Trace], model, title: str | None = None, labels: AxisLabels = PAPER_LABELS
) -> Figure:
    """The loop of each trace with a hysteresis model (from hysteresis_model.json) driven by the
    trace's own measured input drawn over it, its RMSE on these data in the legend."""
    with plt.rc_context(STYLE):
        fig, (ax,) = new_figure(1, 3.0)
        for trace in traces:
            prefix = f"{trace.label} " if len(traces) > 1 else ""
            _draw_branches(ax, trace.log, prefix)
            predicted = model_prediction(model, trace.log)
            rmse = float(np.sqrt(np.mean((predicted - trace.log["angle_deg"].to_numpy()) ** 2)))
            ax.plot(trace.log["pressure_kpa"], predicted, color="black", linestyle="--", linewidth=0.9,
                    label=f"{prefix}{model.family} model (RMSE {_with_unit(rmse, labels.angle)})")  # fmt: skip
        ax.set_xlabel(labels.pressure)
        ax.set_ylabel(labels.angle)
        legend_above(fig, [ax], title)
    return fig


def model_prediction(model, log: pd.DataFrame) -> np.ndarray:
    """The model on a log's measured input. A backend restarts at rest where the held-out
    segments begin (`segment` > 0 after 0); a time column gives the twin family its lag."""
    pressure = log["pressure_kpa"].to_numpy(dtype=float)
    starts = [0]
    if "segment" in log.columns:
        segment = log["segment"].to_numpy()
        starts += [int(k) for k in np.flatnonzero((segment[1:] > 0) & (segment[:-1] == 0)) + 1]
    interval = np.append(np.diff(log["t_s"].to_numpy(dtype=float)), 0.0) if "t_s" in log.columns else None
    return model.simulate(pressure, np.asarray(starts, dtype=np.int64), interval)


def hysteresis_figure(trace: Trace, title: str | None = None, labels: AxisLabels = PAPER_LABELS) -> Figure:
    """The identification record as the paper's Fig. 3: (a) pressure reference, pressure and angle
    over time; (b) angle against pressure with the loading and unloading branches marked."""
    log = trace.log
    time = _time(log, labels)
    with plt.rc_context(STYLE):
        fig, (top, bottom) = new_figure(2, 4.6, height_ratios=(1, 1.4))
        if "pressure_ref_kpa" in log:
            top.plot(time, log["pressure_ref_kpa"], label=f"{labels.input_name} reference", **REFERENCE_STYLE)
        top.plot(time, log["pressure_kpa"], color="tab:green", label=labels.input_name)
        angle_axis = top.twinx()
        angle_axis.plot(time, log["angle_deg"], color="tab:purple", label=labels.output_name)
        angle_axis.grid(False)
        top.set_xlabel(labels.time)
        top.locator_params(axis="x", nbins=TIME_TICKS)  # room for the long numbers of a time in ms or us
        top.set_ylabel(labels.pressure)
        angle_axis.set_ylabel(labels.angle)
        top.set_title("(a)", loc="left")
        _draw_branches(bottom, log, "")
        bottom.set_xlabel(labels.pressure)
        bottom.set_ylabel(labels.angle)
        bottom.set_title("(b)", loc="left")
        legend_above(fig, [top, angle_axis, bottom], title, max_columns=3)
    return fig


def deadzones_figure(table: pd.DataFrame, title: str | None = None, labels: AxisLabels = PAPER_LABELS) -> Figure:
    """Dead-zone width against the angle at the reversal, for both directions (one row of
    deadzones.csv per marker; reversals whose angle never moved back are left out)."""
    if labels.input_name == "pressure":
        texts = ("after pressurising \u2192 depressurising", "after depressurising \u2192 pressurising")
    else:
        texts = (f"{labels.input_name} rising \u2192 falling", f"{labels.input_name} falling \u2192 rising")
    with plt.rc_context(STYLE):
        fig, (ax,) = new_figure(1, 2.6)
        for direction, marker, color, text in (
            (UP_TO_DOWN, "v", LOADING_COLOR, f"up_to_down: {texts[0]}"),
            (DOWN_TO_UP, "^", UNLOADING_COLOR, f"down_to_up: {texts[1]}"),
        ):
            rows = table[(table["direction"] == direction) & table["width_kpa"].notna()]
            ax.plot(
                rows["angle_deg"],
                rows["width_kpa"],
                marker=marker,
                markersize=4,
                markerfacecolor="none",
                color=color,
                linestyle="none",
                label=text,
            )
        ax.set_xlabel(f"{labels.output_name} at the reversal {_unit(labels.angle)}".rstrip())
        ax.set_ylabel(f"dead-zone width {_unit(labels.pressure)}".rstrip())
        widths = table["width_kpa"].dropna().to_numpy(dtype=float)
        # From 0, with room above the widest so no marker is cut by the frame (equal widths make no range).
        ax.set_ylim(0.0, DEADZONE_HEADROOM * float(widths.max()) if widths.size and widths.max() > 0 else 1.0)
        ax.margins(x=0.06)
        legend_above(fig, [ax], title, max_columns=1)
    return fig


def fit_figure(table: pd.DataFrame, title: str | None = None, labels: AxisLabels = PAPER_LABELS) -> Figure:
    """The fitted model against the measurement: (a) the loops, (b) the residual over time, the fitted
    samples blue and the held-out ones orange, each with its RMSE."""
    held_out = table["segment"].to_numpy() > 0
    residual = (table["model_deg"] - table["angle_deg"]).to_numpy()
    with plt.rc_context(STYLE):
        fig, (top, bottom) = new_figure(2, 4.2, height_ratios=(1.4, 1))
        top.plot(table["pressure_kpa"], table["angle_deg"], color=MEASURED_COLOR, linewidth=1.6, label="measured")
        for part, color, name in ((~held_out, FITTED_COLOR, "fitted"), (held_out, HELD_OUT_COLOR, "held out")):
            if not part.any():
                continue
            rmse = float(np.sqrt(np.mean(residual[part] ** 2)))
            text = f"model, {name} (RMSE {_with_unit(rmse, labels.angle)})"
            top.plot(_masked(table["pressure_kpa"], part), _masked(table["model_deg"], part), color=color, label=text)
            bottom.plot(_time(table, labels), _masked(residual, part), color=color)
        top.set_xlabel(labels.pressure)
        top.set_ylabel(labels.angle)
        top.set_title("(a)", loc="left")
        bottom.axhline(0.0, color="black", linewidth=0.5)
        bottom.set_xlabel(labels.time)
        bottom.locator_params(axis="x", nbins=TIME_TICKS)
        bottom.set_ylabel(f"model - measured {_unit(labels.angle)}".rstrip())
        bottom.set_title("(b)", loc="left")
        legend_above(fig, [top], title, max_columns=1)
    return fig


def _draw_branches(ax: Axes, log: pd.DataFrame, prefix: str, color: str | None = None) -> None:
    """Angle against pressure, split into loading and unloading branches (gaps where the other runs)."""
    pressure, angle = log["pressure_kpa"].to_numpy(), log["angle_deg"].to_numpy()
    signs = branch_signs(pressure.size, input_reversals(pressure, DEFAULT_MIN_SWING_FRACTION))
    for sign, branch_color, linestyle, name in (
        (1, LOADING_COLOR, "-", "loading"),
        (-1, UNLOADING_COLOR, ":", "unloading"),
    ):
        on = signs == sign
        if color is None:
            ax.plot(_masked(pressure, on), _masked(angle, on), color=branch_color, label=f"{prefix}{name}")
        else:
            ax.plot(_masked(pressure, on), _masked(angle, on), color=color, linestyle=linestyle)


def _masked(values, keep: np.ndarray) -> np.ndarray:
    values = np.asarray(values, dtype=float).copy()
    values[~keep] = np.nan
    return values


def _unit(label: str) -> str:
    """'[deg]' of 'bending angle [deg]'; '' of a label without a unit."""
    return label[label.index("[") :] if "[" in label else ""


def _with_unit(value: float, label: str) -> str:
    """'0.109 deg' for a value in the unit of `label`; the bare number where it has none."""
    unit = label[label.index("[") + 1 : label.index("]")] if "[" in label else ""
    return f"{value:.3g} {unit}".rstrip()


def _time(log: pd.DataFrame, labels: AxisLabels) -> pd.Series:
    """The time column (s) in the unit the labels give it (a CSV's own: ms, us)."""
    return log["t_s"] / TIME_UNITS_S.get(labels.time_unit, 1.0)
