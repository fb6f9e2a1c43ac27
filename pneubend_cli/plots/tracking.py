"""Figures of tracking runs (paper Figs. 5-8), several runs overlaid, one colour per method.

Each takes `Trace`s (a label, the method, the saved log) and returns a Figure; nothing
here calls show() or reads a live object.
"""

from collections.abc import Sequence

import matplotlib.pyplot as plt
from matplotlib.figure import Figure

from pneubend_cli.config.controller import Method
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


def compare_figure_name(kind: str, reference: str) -> str:
    """The file a compare saves its `kind` figure of `reference` as."""
    return f"{kind}_{reference}.png"


def figure_title(reference: str, traces: Sequence[Trace]) -> str:
    """The title of a run's figures: ``"2DoF, short_30s"`` for one method's run, the reference alone when
    several methods share the figure (their legend names them). `run`, `compare`, `plot` and the API's
    ``plot`` title their figures so."""
    methods = list(dict.fromkeys(trace.method for trace in traces))
    return f"{methods[0]}, {reference}" if len(methods) == 1 and methods[0] else reference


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

    Several runs: one panel per run, on shared axes, each P and P_d in the run's colour; overlaid,
    the pairs of five methods would hide one another and the solid/dotted key would name no run.
    """
    with plt.rc_context(STYLE):
        fig, axes = new_figure(len(traces), 2.4 if len(traces) == 1 else 1.1 * len(traces) + 0.6, sharex=True,
                               sharey=True)  # fmt: skip
        for ax, trace, style in zip(axes, traces, line_styles(traces)):
            if "pressure_ref_kpa" in trace.log:
                ax.plot(trace.log["t_s"], trace.log["pressure_ref_kpa"], **{**style, "linestyle": ":"})
            ax.plot(trace.log["t_s"], trace.log["pressure_kpa"], **{**style, "linestyle": "-"})
            ax.set_ylabel(labels.pressure if len(traces) == 1 else f"{trace.label}\n{_unit(labels.pressure)}")
        axes[-1].set_xlabel(labels.time)
        axes[0].plot([], [], color="black", label="$P$ (measured)")
        if any("pressure_ref_kpa" in trace.log for trace in traces):
            axes[0].plot([], [], color="black", linestyle=":", label="$P_d$ (reference)")
        legend_above(fig, [axes[0]], title, max_columns=2)
    return fig


def gains_figure(traces: Sequence[Trace], title: str | None = None, labels: AxisLabels = PAPER_LABELS) -> Figure:
    """Amplification ratios K_P(t)/K_P(0) (solid) and K_ff(t)/K_ff(0) (dashed), reference on a second
    axis (paper Fig. 8).

    Each run's ratios that adapt are drawn. Runs that adapt both gains (2DoF) are drawn
    alone, as in the paper: a run adapting one gain follows the same rule and would only
    hide under it. When nothing adapts, every run's flat ratios are drawn. A gain the
    method does not have (K_ff without the feedforward D: PID, the inverse-model methods)
    is never drawn.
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
_METHODS_BY_LABEL = {method.label: method for method in Method}


def _unit(label: str) -> str:
    """The bracketed unit of an axis label ("[kPa]"), or the label in parentheses."""
    return label[label.index("[") :] if "[" in label else f"({label})"


def _adapting_runs(traces: Sequence[Trace]) -> list[tuple[Trace, dict, list]]:
    runs = [(trace, style, _gain_ratios(trace)) for trace, style in zip(traces, line_styles(traces))]
    adapting = [run for run in runs if any(moving for _, _, moving in run[2])]
    both = [run for run in adapting if len(run[2]) == 2 and all(moving for _, _, moving in run[2])]
    return both or adapting or runs


def _gain_ratios(trace: Trace) -> list[tuple[str, object, bool]]:
    """Each gain the trace's method has: its name, K(t)/K(0), and whether it moved."""
    method = _METHODS_BY_LABEL.get(trace.method or "")
    gains = []
    for name, column in (("FB", "kp_fb"), ("FF", "kff")):
        if name == "FF" and method is not None and not method.feedforward_on:
            continue
        ratio = trace.log[column] / trace.log[column].iloc[0]
        gains.append((name, ratio, bool((ratio - 1.0).abs().max() > 1e-9)))
    return gains
