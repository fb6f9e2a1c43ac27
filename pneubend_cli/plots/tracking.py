"""Figures of tracking runs (paper Figs. 5-8), several runs overlaid, one colour per method.

Each takes `Trace`s (a label, the method, the saved log) and returns a Figure; nothing
here calls show() or reads a live object.
"""

from collections.abc import Sequence

import matplotlib.pyplot as plt
from matplotlib.figure import Figure

from pneubend_cli.plots.style import (
    PAPER_LABELS,
    REFERENCE_STYLE,
    STYLE,
    AxisLabels,
    Trace,
    legend_above,
    line_styles,
    new_figure,
)


def tracking_figure(traces: Sequence[Trace], title: str | None = None, labels: AxisLabels = PAPER_LABELS) -> Figure:
    """Reference and measured angle over time (paper Figs. 5, 7), the tracking error below."""
    with plt.rc_context(STYLE):
        fig, (top, bottom) = new_figure(2, 3.4, sharex=True, height_ratios=(2, 1))
        first = traces[0].log
        top.plot(first["t_s"], first["ref_deg"], label="reference", **REFERENCE_STYLE)
        for trace, style in zip(traces, line_styles(traces)):
            top.plot(trace.log["t_s"], trace.log["angle_deg"], label=trace.label, **style)
            bottom.plot(trace.log["t_s"], trace.log["err_deg"], **style)
        top.set_ylabel(labels.angle)
        bottom.set_ylabel("error [deg]")
        bottom.set_xlabel(labels.time)
        legend_above(fig, [top], title)
    return fig


def error_figure(traces: Sequence[Trace], title: str | None = None, labels: AxisLabels = PAPER_LABELS) -> Figure:
    """Tracking error e = theta_d - theta over time, one line per run."""
    with plt.rc_context(STYLE):
        fig, (ax,) = new_figure(1, 2.2)
        for trace, style in zip(traces, line_styles(traces)):
            ax.plot(trace.log["t_s"], trace.log["err_deg"], label=trace.label, **style)
        ax.axhline(0.0, color="black", linewidth=0.5)
        ax.set_xlabel(labels.time)
        ax.set_ylabel("error $\\theta_d - \\theta$ [deg]")
        legend_above(fig, [ax], title)
    return fig


def pressure_figure(traces: Sequence[Trace], title: str | None = None, labels: AxisLabels = PAPER_LABELS) -> Figure:
    """Internal pressure and its reference over time (paper Fig. 6); the reference dotted."""
    with plt.rc_context(STYLE):
        fig, (ax,) = new_figure(1, 2.4)
        for trace, style in zip(traces, line_styles(traces)):
            if "pressure_ref_kpa" in trace.log:
                ax.plot(
                    trace.log["t_s"],
                    trace.log["pressure_ref_kpa"],
                    label=f"{trace.label} $P_d$",
                    **{**style, "linestyle": ":"},
                )
            ax.plot(trace.log["t_s"], trace.log["pressure_kpa"], label=f"{trace.label} $P$", **style)
        ax.set_xlabel(labels.time)
        ax.set_ylabel(labels.pressure)
        legend_above(fig, [ax], title, max_columns=2)
    return fig


def gains_figure(traces: Sequence[Trace], title: str | None = None, labels: AxisLabels = PAPER_LABELS) -> Figure:
    """Amplification ratios K_P(t)/K_P(0) (solid) and K_ff(t)/K_ff(0) (dashed), reference on a second
    axis (paper Fig. 8). Only ratios that move are drawn, unless none does."""
    ratios = [(trace, style, _gain_ratios(trace)) for trace, style in zip(traces, line_styles(traces))]
    adapting = any(moving for _, _, gains in ratios for _, _, moving in gains)
    with plt.rc_context(STYLE):
        fig, (ax,) = new_figure(1, 2.6)
        for trace, style, gains in ratios:
            prefix = f"{trace.label} " if len(traces) > 1 else ""
            for name, ratio, moving in gains:
                if moving or not adapting:
                    linestyle = "-" if name == "FB" else "--"
                    ax.plot(
                        trace.log["t_s"],
                        ratio,
                        label=f"{prefix}{name} {_RATIO_LABELS[name]}",
                        **{**style, "linestyle": linestyle},
                    )
        ax.set_xlabel(labels.time)
        ax.set_ylabel("amplification $G(t)/G(0)$")
        reference_axis = ax.twinx()
        first = traces[0].log
        reference_axis.plot(first["t_s"], first["ref_deg"], label="reference", **{**REFERENCE_STYLE, "linewidth": 0.6})
        reference_axis.set_ylabel("reference angle [deg]")
        reference_axis.grid(False)
        legend_above(fig, [ax, reference_axis], title, max_columns=2)
    return fig


_RATIO_LABELS = {"FB": "$K_P/K_P(0)$", "FF": "$K_{ff}/K_{ff}(0)$"}


def _gain_ratios(trace: Trace) -> list[tuple[str, object, bool]]:
    gains = []
    for name, column in (("FB", "kp_fb"), ("FF", "kff")):
        ratio = trace.log[column] / trace.log[column].iloc[0]
        gains.append((name, ratio, bool((ratio - 1.0).abs().max() > 1e-9)))
    return gains
