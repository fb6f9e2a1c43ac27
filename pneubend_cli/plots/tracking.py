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
    """Internal pressure P (solid) and its reference P_d (dotted) over time (paper Fig. 6).

    Several runs: one legend entry per run (its colour) and one per line style.
    """
    single = len(traces) == 1
    with plt.rc_context(STYLE):
        fig, (ax,) = new_figure(1, 2.4)
        for trace, style in zip(traces, line_styles(traces)):
            prefix = f"{trace.label} " if single else ""
            if "pressure_ref_kpa" in trace.log:
                ax.plot(
                    trace.log["t_s"],
                    trace.log["pressure_ref_kpa"],
                    label=f"{prefix}$P_d$" if single else None,
                    **{**style, "linestyle": ":"},
                )
            ax.plot(
                trace.log["t_s"], trace.log["pressure_kpa"], label=f"{prefix}$P$" if single else trace.label, **style
            )
        if not single:
            ax.plot([], [], color="black", label="$P$ (measured)")
            ax.plot([], [], color="black", linestyle=":", label="$P_d$ (reference)")
        ax.set_xlabel(labels.time)
        ax.set_ylabel(labels.pressure)
        legend_above(fig, [ax], title, max_columns=2 if single else 3)
    return fig


def gains_figure(traces: Sequence[Trace], title: str | None = None, labels: AxisLabels = PAPER_LABELS) -> Figure:
    """Amplification ratios K_P(t)/K_P(0) (solid) and K_ff(t)/K_ff(0) (dashed), reference on a second
    axis (paper Fig. 8).

    Each run's ratios that adapt are drawn. Runs that adapt both gains (2DoF) are drawn
    alone, as in the paper: a run adapting one gain follows the same rule and would only
    hide under it. When nothing adapts, every run's flat ratios are drawn.
    """
    shown = _adapting_runs(traces)
    with plt.rc_context(STYLE):
        fig, (ax,) = new_figure(1, 2.6)
        for trace, style, gains in shown:
            prefix = f"{trace.label} " if len(shown) > 1 else ""
            for name, ratio, moving in gains:
                if moving or not any(m for _, _, g in shown for _, _, m in g):
                    ax.plot(
                        trace.log["t_s"],
                        ratio,
                        label=f"{prefix}{name} {_RATIO_LABELS[name]}",
                        **{**style, "linestyle": "-" if name == "FB" else "--"},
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


def _adapting_runs(traces: Sequence[Trace]) -> list[tuple[Trace, dict, list]]:
    runs = [(trace, style, _gain_ratios(trace)) for trace, style in zip(traces, line_styles(traces))]
    adapting = [run for run in runs if any(moving for _, _, moving in run[2])]
    both = [run for run in adapting if all(moving for _, _, moving in run[2])]
    return both or adapting or runs


def _gain_ratios(trace: Trace) -> list[tuple[str, object, bool]]:
    gains = []
    for name, column in (("FB", "kp_fb"), ("FF", "kff")):
        ratio = trace.log[column] / trace.log[column].iloc[0]
        gains.append((name, ratio, bool((ratio - 1.0).abs().max() > 1e-9)))
    return gains
