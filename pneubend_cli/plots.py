"""Figures from saved data (log DataFrames), never from live objects; nothing here calls show().

Sized for one IEEE column (3.5 in) with 8 pt text, so they drop into a paper as they are;
vector formats (pdf, svg) are available through `save_figure`.
"""

from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # files only; never a window
import matplotlib.pyplot as plt  # noqa: E402
import pandas as pd  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from pneubend_cli.config.controller import Method  # noqa: E402

COLUMN_WIDTH_IN = 3.5
STYLE = {
    "font.size": 8,
    "axes.labelsize": 8,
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

LabelledLog = tuple[str, pd.DataFrame]


def color_for(label: str, index: int) -> str:
    return METHOD_COLORS.get(label, f"C{index % 10}")


def tracking_figure(runs: Sequence[LabelledLog], title: str | None = None) -> Figure:
    """Reference and measured angle over time (paper Figs. 5, 7), tracking error below."""
    with plt.rc_context(STYLE):
        fig, (top, bottom) = plt.subplots(
            2, 1, sharex=True, figsize=(COLUMN_WIDTH_IN, 3.2), height_ratios=(2, 1), layout="constrained"
        )
        first = runs[0][1]
        top.plot(first["t_s"], first["ref_deg"], label="reference", **REFERENCE_STYLE)
        for i, (label, log) in enumerate(runs):
            top.plot(log["t_s"], log["angle_deg"], color=color_for(label, i), label=label)
            bottom.plot(log["t_s"], log["err_deg"], color=color_for(label, i), label=label)
        top.set_ylabel("bending angle [deg]")
        bottom.set_ylabel("error [deg]")
        bottom.set_xlabel("time [s]")
        top.legend(loc="upper right", ncol=min(3, len(runs) + 1))
        if title:
            top.set_title(title)
    return fig


def pressure_figure(runs: Sequence[LabelledLog], title: str | None = None) -> Figure:
    """Internal pressure and its reference over time (paper Fig. 6)."""
    with plt.rc_context(STYLE):
        fig, ax = plt.subplots(figsize=(COLUMN_WIDTH_IN, 2.4), layout="constrained")
        for i, (label, log) in enumerate(runs):
            color = color_for(label, i)
            ax.plot(log["t_s"], log["pressure_ref_kpa"], color=color, linestyle=":", label=f"{label} $P_d$")
            ax.plot(log["t_s"], log["pressure_kpa"], color=color, label=f"{label} $P$")
        ax.set_xlabel("time [s]")
        ax.set_ylabel("pressure [kPa]")
        ax.legend(loc="upper right", ncol=2)
        if title:
            ax.set_title(title)
    return fig


def gains_figure(runs: Sequence[LabelledLog], title: str | None = None) -> Figure:
    """Amplification ratios K_P(t)/K_P(0) and K_ff(t)/K_ff(0) with the reference on a second axis (Fig. 8)."""
    with plt.rc_context(STYLE):
        fig, ax = plt.subplots(figsize=(COLUMN_WIDTH_IN, 2.4), layout="constrained")
        for i, (label, log) in enumerate(runs):
            color = color_for(label, i)
            prefix = f"{label} " if len(runs) > 1 else ""
            ax.plot(log["t_s"], log["kp_fb"] / log["kp_fb"].iloc[0], color=color, label=f"{prefix}FB $K_P/K_P(0)$")
            ax.plot(
                log["t_s"],
                log["kff"] / log["kff"].iloc[0],
                color=color,
                linestyle="--",
                label=f"{prefix}FF $K_{{ff}}/K_{{ff}}(0)$",
            )
        ax.set_xlabel("time [s]")
        ax.set_ylabel("amplification $G(t)/G(0)$")
        reference_axis = ax.twinx()
        reference_axis.plot(runs[0][1]["t_s"], runs[0][1]["ref_deg"], label="reference", **REFERENCE_STYLE)
        reference_axis.set_ylabel("reference [deg]")
        reference_axis.grid(False)
        lines = ax.get_lines() + reference_axis.get_lines()
        ax.legend(lines, [line.get_label() for line in lines], loc="upper right")
        if title:
            ax.set_title(title)
    return fig


def save_figure(fig: Figure, path: Path) -> Path:
    """Save (format from the suffix: png, pdf, svg) and release the figure."""
    fig.savefig(path)
    plt.close(fig)
    return path


def sweep_figure(summary: pd.DataFrame, setting: str) -> Figure:
    """RMSE against one swept setting, one line per method, one panel per reference.

    With several swept settings, each point is the mean over the others (the marginal mean).
    """
    references = list(dict.fromkeys(summary["trajectory"]))
    with plt.rc_context(STYLE):
        fig, axes = plt.subplots(
            1, len(references), figsize=(COLUMN_WIDTH_IN * len(references), 2.4), squeeze=False, layout="constrained"
        )
        numeric = pd.api.types.is_numeric_dtype(summary[setting])
        for ax, reference in zip(axes[0], references):
            rows = summary[summary["trajectory"] == reference]
            for i, (method, by_method) in enumerate(rows.groupby("method", sort=False)):
                label = Method(method).label
                mean = by_method.groupby(setting, sort=numeric)["rmse_deg"].mean()
                x = mean.index if numeric else [str(v) for v in mean.index]
                ax.plot(x, mean.to_numpy(), marker="o", markersize=3, color=color_for(label, i), label=label)
            ax.set_title(reference)
            ax.set_xlabel(setting)
            ax.set_ylabel("RMSE [deg]")
        axes[0][0].legend(loc="best")
    return fig
