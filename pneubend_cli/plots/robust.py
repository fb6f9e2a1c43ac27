"""Figures of a robustness study: each metric's spread per method, and the paired RMSE ratios to the baselines."""

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
from matplotlib.figure import Figure

from pneubend_cli.analysis.robustness import BASELINES, METRICS, paired_ratios
from pneubend_cli.plots.style import COLUMN_WIDTH_IN, METHOD_COLORS, STYLE, user_text

PANEL_HEIGHT_IN = 1.6
SPREAD_PNG, RATIOS_PNG = "metrics_by_method.png", "rmse_ratios.png"  # the files robust saves them as


def spread_figure(samples: pd.DataFrame, labels: dict[str, str]) -> Figure:
    """Violins of RMSE, Var and max |e| over the completed runs, one per method, each labelled with its failed
    runs (which have no metrics to draw); a column per reference."""
    done = samples[samples["status"] == "completed"]
    references = list(dict.fromkeys(samples["reference"]))
    methods = list(dict.fromkeys(samples["method"]))
    with plt.rc_context(STYLE):
        fig, axes = plt.subplots(
            len(METRICS), len(references), squeeze=False, layout="constrained",
            figsize=(COLUMN_WIDTH_IN * len(references), PANEL_HEIGHT_IN * len(METRICS)),
        )  # fmt: skip
        for column, reference in enumerate(references):
            runs = done[done["reference"] == reference]
            mine = samples[samples["reference"] == reference]
            failed = {m: int((mine.loc[mine["method"] == m, "status"] != "completed").sum()) for m in methods}
            names = [labels.get(m, m) for m in methods]
            ticks = [f"{name}\n{failed[m]} failed" if failed[m] else name for name, m in zip(names, methods)]
            for row, (metric, label) in enumerate(METRICS):
                data = [runs.loc[runs["method"] == m, metric].to_numpy() for m in methods]
                _violins(axes[row][column], data, names, ticks)
                axes[row][column].set_ylabel(label)
            axes[0][column].set_title(f"{user_text(reference)}: {samples['sample'].nunique()} plants")
    return fig


def ratio_figure(samples: pd.DataFrame, labels: dict[str, str]) -> Figure:
    """Violins of the per-sample RMSE ratio of each method to each baseline, with the line of no change at 1."""
    baselines = [b for b in BASELINES if b in set(samples["method"])]
    references = list(dict.fromkeys(samples["reference"]))
    with plt.rc_context(STYLE):
        fig, axes = plt.subplots(
            len(baselines), len(references), squeeze=False, layout="constrained",
            figsize=(COLUMN_WIDTH_IN * len(references), PANEL_HEIGHT_IN * len(baselines)),
        )  # fmt: skip
        for row, baseline in enumerate(baselines):
            ratios = paired_ratios(samples, "rmse_deg", baseline)
            for column, reference in enumerate(references):
                ax = axes[row][column]
                mine = ratios[(ratios["reference"] == reference) & (ratios["method"] != baseline)]
                methods = list(dict.fromkeys(mine["method"]))
                data = [mine.loc[mine["method"] == m, "ratio"].to_numpy() for m in methods]
                _violins(ax, data, [labels.get(m, m) for m in methods])
                ax.axhline(1.0, color="black", linewidth=0.6, linestyle="--")
                ax.set_ylabel(f"RMSE / {labels.get(baseline, baseline)}")
                if row == 0:
                    ax.set_title(user_text(reference))
    return fig


def _violins(ax, data: list[np.ndarray], names: list[str], ticks: list[str] | None = None) -> None:
    """A violin per method (a bare median mark where fewer than two values), in the method's colour; `ticks`
    label them (default: the names)."""
    positions = [i for i, d in enumerate(data) if d.size >= 2]
    if positions:
        parts = ax.violinplot([data[i] for i in positions], positions=positions, showmedians=True, widths=0.8)
        for body, i in zip(parts["bodies"], positions):
            body.set_facecolor(METHOD_COLORS.get(names[i], "tab:cyan"))
            body.set_alpha(0.6)
    for i, d in enumerate(data):
        if d.size == 1:
            ax.plot([i], d, marker="_", color="black")
    ax.set_xticks(range(len(names)), ticks or names, rotation=30, ha="right")
