"""The sweep's figure: RMSE against one swept setting, one line per method, one panel per reference."""

import matplotlib.pyplot as plt
import pandas as pd
from matplotlib.figure import Figure

from pneubend_cli.config.controller import Method
from pneubend_cli.plots.style import COLUMN_WIDTH_IN, METHOD_COLORS, STYLE, legend_above, user_text


def sweep_figure_name(setting: str) -> str:
    """The file a sweep saves the figure of `setting` as."""
    return f"rmse_vs_{setting.replace('.', '_')}.png"


def sweep_figure(summary: pd.DataFrame, setting: str) -> Figure:
    """With several swept settings, each point is the mean over the others (the marginal mean)."""
    references = list(dict.fromkeys(summary["reference"]))
    numeric = pd.api.types.is_numeric_dtype(summary[setting])
    with plt.rc_context(STYLE):
        fig, axes = plt.subplots(
            1, len(references), figsize=(COLUMN_WIDTH_IN * len(references), 2.6), squeeze=False, layout="constrained"
        )
        for ax, reference in zip(axes[0], references):
            rows = summary[summary["reference"] == reference]
            for index, (method, by_method) in enumerate(rows.groupby("method", sort=False)):
                label = Method(method).label
                mean = by_method.groupby(setting, sort=numeric)["rmse_deg"].mean()
                x = mean.index if numeric else [user_text(v) for v in mean.index]
                color = METHOD_COLORS.get(label, f"C{index % 10}")
                ax.plot(x, mean.to_numpy(), marker="o", markersize=3, color=color, label=label)
            ax.set_title(user_text(reference))
            ax.set_xlabel(user_text(setting))
            ax.set_ylabel("RMSE [deg]")
    legend_above(fig, list(axes[0]), max_columns=5)
    return fig
