"""What `tune` reports: paper gains against tuned gains on the training and the held-out references, across
repeats, and figures.

A repeat's figure for a method and set is the mean over that set's references; a
diverged run makes it +inf (never dropped), so a method that diverges on a reference
ranks last in that repeat and has no interval. Across repeats: the mean and the t
interval (`repeats.t_interval`).
"""

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
from matplotlib.figure import Figure

from pneubend_cli.analysis.tables import markdown_row
from pneubend_cli.config.controller import Method
from pneubend_cli.evaluation import Outcome
from pneubend_cli.plots.style import COLUMN_WIDTH_IN, METHOD_COLORS, STYLE, legend_above
from pneubend_cli.tuning.objective import metric_values
from pneubend_cli.tuning.repeats import CONFIDENCE, ranking_agreement, t_interval


def comparison_rows(
    method: Method, repeat: int, gains: str, split: str, names: list[str], outcomes: list[Outcome]
) -> list[dict]:
    """One row per reference; a diverged run has empty metrics and says where it diverged."""
    rows = []
    for name, outcome in zip(names, outcomes):
        values = metric_values(outcome) if outcome.metrics else dict.fromkeys(("rmse", "var", "max_abs_e"), np.nan)
        rows.append(
            {
                "method": method.value,
                "repeat": repeat,
                "gains": gains,
                "set": split,
                "reference": name,
                "rmse_deg": values["rmse"],
                "var_deg2": values["var"],
                "max_abs_e_deg": values["max_abs_e"],
                "diverged": f"{outcome.diverged.quantity} at t = {outcome.diverged.time_s:.3f} s"
                if outcome.diverged
                else "",
            }
        )
    return rows


COLUMNS = {"rmse_deg": "RMSE", "var_deg2": "Var", "max_abs_e_deg": "max|e|"}
UNITS = (
    "RMSE and max|e| in deg, Var in deg^2; means over each set's references, then over the repeats, "
    f"with the {CONFIDENCE:.0%} t interval across repeats in brackets (the paper's gains: one evaluation)"
)
SET_NAMES = {"test": "the held-out references", "train": "the training references"}
TUNED_VS_PAPER_PNG = "tuned_vs_paper.png"


def repeat_means(rows: pd.DataFrame) -> pd.DataFrame:
    """Each (method, repeat, set, gains): the mean of every figure over the set's references, +inf if a run
    of the set diverged."""
    figures = rows[list(COLUMNS)].where(rows[list(COLUMNS)].notna(), np.inf)
    keyed = pd.concat([rows[["method", "repeat", "set", "gains"]], figures], axis=1)
    return keyed.groupby(["method", "repeat", "set", "gains"], sort=False)[list(COLUMNS)].mean()


def summary_table(rows: pd.DataFrame, studies: pd.DataFrame) -> pd.DataFrame:
    """One row per (method, set): per figure the paper's value, the tuned mean over repeats and its interval;
    in how many repeats the tuned RMSE is worse than the paper's; repeats, trials and wall seconds per study
    (means over repeats, from `studies`: one row per method and repeat)."""
    means = repeat_means(rows)
    table_rows, index = [], []
    for (method, split), group in means.groupby(level=["method", "set"], sort=False):
        paper = group.xs("paper", level="gains")
        tuned = group.xs("tuned", level="gains")
        row: dict[str, float] = {}
        for column, label in COLUMNS.items():
            values = tuned[column].to_numpy()
            low, high = t_interval(values)
            row |= {f"{label} paper": float(paper[column].iloc[0]), f"{label} tuned": float(values.mean()),
                    f"{label} tuned low": low, f"{label} tuned high": high}  # fmt: skip
        worse = tuned["rmse_deg"].to_numpy() > paper["rmse_deg"].to_numpy()
        mine = studies[studies["method"] == method]
        row |= {"tuned worse": int(worse.sum()), "repeats": len(tuned), "trials": float(mine["trials"].mean()),
                "wall s": float(mine["wall_s"].mean())}  # fmt: skip
        table_rows.append(row)
        index.append((Method(method).label, split))
    return pd.DataFrame(table_rows, index=pd.MultiIndex.from_tuples(index, names=["method", "set"]))


def ranking(table: pd.DataFrame, split: str = "test") -> list[str]:
    """Methods by mean RMSE on `split` (the held-out references by default) with their tuned gains, best first."""
    chosen = table.xs(split, level="set")
    return list(chosen.sort_values(f"{COLUMNS['rmse_deg']} tuned", kind="stable").index)


def agreement(rows: pd.DataFrame, ranked: list[str], split: str = "test") -> tuple[int, list[int]]:
    """How often `ranked` held across repeats (`repeats.ranking_agreement`) on the tuned RMSE of `split`."""
    means = repeat_means(rows).xs((split, "tuned"), level=("set", "gains"))["rmse_deg"]
    means.index = pd.MultiIndex.from_tuples([(Method(m).label, r) for m, r in means.index], names=["method", "repeat"])
    return ranking_agreement(means, ranked)


def worse_than_config(table: pd.DataFrame, split: str = "test") -> dict[str, str]:
    """Per method whose tuned RMSE on `split` is worse than the config's in some repeat: a sentence saying so."""
    chosen = table.xs(split, level="set")
    found = {}
    for label, row in chosen.iterrows():
        if row["tuned worse"]:
            found[label] = (
                f"{label}: the tuned gains are worse than the config's on {SET_NAMES[split]} in "
                f"{int(row['tuned worse'])}/{int(row['repeats'])} repeats (mean RMSE {row['RMSE tuned']:.3g} "
                f"against {row['RMSE paper']:.3g} deg)"
            )
    return found


def ranking_line(ranked: list[str], held: tuple[int, list[int]], repeats: int, split: str = "test") -> str:
    """The ranking, which gains it ranks, and how often it held."""
    line = f"ranking on {SET_NAMES[split]} (tuned gains, mean RMSE over {repeats} repeat(s)): " + " < ".join(ranked)
    if repeats < 2:
        return line + " (one repeat: how often it holds is unknown; --repeats N)"
    whole, pairs = held
    steps = ", ".join(f"{a} < {b} in {n}/{repeats}" for a, b, n in zip(ranked, ranked[1:], pairs))
    return line + f"; held in {whole}/{repeats} repeats" + (f" ({steps})" if steps else "")


def budget_line(table: pd.DataFrame, budget_trials: int | None, budget_s: float | None) -> str:
    """Equal budget stated both ways: what was equal, and the other figure per method."""
    per_method = table.groupby(level="method", sort=False)[["trials", "wall s"]].first()
    if budget_s is None:
        other = ", ".join(f"{label} {row['wall s']:.3g} s" for label, row in per_method.iterrows())
        return f"budget: equal trials ({budget_trials} per method and repeat); wall time per study: {other}"
    other = ", ".join(f"{label} {row['trials']:.4g}" for label, row in per_method.iterrows())
    return f"budget: equal wall time ({budget_s:g} s per method and repeat); trials made per study: {other}"


def formatted_table(table: pd.DataFrame) -> pd.DataFrame:
    """The summary as text: per figure paper, and tuned with its interval; then the counts."""
    out = pd.DataFrame(index=table.index)
    for label in COLUMNS.values():
        out[f"{label} paper"] = table[f"{label} paper"].map(_number)
        out[f"{label} tuned"] = [
            _number(m) + ("" if np.isnan(lo) else f" [{_number(lo)}, {_number(hi)}]")
            for m, lo, hi in table[[f"{label} tuned", f"{label} tuned low", f"{label} tuned high"]].to_numpy()
        ]
    out["tuned worse"] = [f"{int(w)}/{int(n)}" for w, n in table[["tuned worse", "repeats"]].to_numpy()]
    out["trials"] = table["trials"].map(lambda v: f"{v:.4g}")
    out["wall s"] = table["wall s"].map(lambda v: f"{v:.3g}")
    return out


def _number(value: float) -> str:
    return "diverged" if np.isinf(value) else f"{value:.3g}"


def markdown_table(table: pd.DataFrame, lines_after: list[str]) -> str:
    shown = formatted_table(table)
    lines = [markdown_row(["method", "set", *shown.columns]), "|" + "---|" * (len(shown.columns) + 2)]
    lines += [markdown_row([label, split, *row]) for (label, split), row in shown.iterrows()]
    lines += ["", UNITS + ".", "", *(line for text in lines_after for line in (text, ""))]
    return "\n".join(lines).rstrip("\n") + "\n"


def history_figure(trials: pd.DataFrame, label: str) -> Figure:
    """Every completed trial's objective and each repeat's best so far, from a study's trials table
    (`trials_<method>.csv`: Optuna's `trials_dataframe` with a `repeat` column); pruned trials are counted in
    the legend."""
    if "repeat" not in trials:
        trials = trials.assign(repeat=0)
    complete = trials[trials["state"] == "COMPLETE"].sort_values(["repeat", "number"])
    pruned = int((trials["state"] == "PRUNED").sum())
    with plt.rc_context(STYLE):
        fig, ax = plt.subplots(figsize=(COLUMN_WIDTH_IN, 2.4), layout="constrained")
        ax.scatter(complete["number"], complete["value"], s=6, color="C0", label=f"complete ({len(complete)})")
        for k, (_, one) in enumerate(complete.groupby("repeat")):
            ax.step(one["number"], np.minimum.accumulate(one["value"].to_numpy()), where="post", color="C3",
                    alpha=0.8, linewidth=0.8, label="best so far (each repeat)" if k == 0 else None)  # fmt: skip
        ax.plot([], [], " ", label=f"pruned: {pruned}")
        ax.set_yscale("log")
        ax.set_xlabel("trial (trial 0: the config's gains)")
        ax.set_ylabel("objective")
        ax.set_title(f"{label}: optimisation history")
        ax.legend(fontsize="small")
    return fig


def importance_figure(importances: dict[str, float], label: str) -> Figure:
    names = list(importances)[::-1]
    with plt.rc_context(STYLE):
        fig, ax = plt.subplots(figsize=(COLUMN_WIDTH_IN * 1.6, 0.25 * len(names) + 1.0), layout="constrained")
        ax.barh([n.removeprefix("controller.") for n in names], [importances[n] for n in names], color="C0")
        ax.set_xlabel("importance (PED-ANOVA)")
        ax.set_title(f"{label}: parameter importances")
    return fig


def tuned_vs_paper_figure(table: pd.DataFrame, split: str = "test") -> Figure:
    """Mean RMSE on `split` (the held-out references by default), paper gains against tuned with the interval
    across repeats, per method, from the summary table."""
    chosen = table.xs(split, level="set")
    labels = list(chosen.index)
    x = np.arange(len(labels))
    colors = [METHOD_COLORS.get(label, "C0") for label in labels]
    tuned = chosen["RMSE tuned"].to_numpy()
    low, high = chosen["RMSE tuned low"].to_numpy(), chosen["RMSE tuned high"].to_numpy()
    errors = np.nan_to_num(np.vstack([tuned - low, high - tuned]), nan=0.0)
    with plt.rc_context(STYLE):
        fig, ax = plt.subplots(figsize=(COLUMN_WIDTH_IN * 1.3, 2.4), layout="constrained")
        ax.bar(x - 0.2, chosen["RMSE paper"].to_numpy(), width=0.4, color=colors, hatch="//", edgecolor="black",
               linewidth=0.4, label="paper gains")  # fmt: skip
        ax.bar(x + 0.2, np.where(np.isfinite(tuned), tuned, np.nan), width=0.4, color=colors, edgecolor="black",
               linewidth=0.4, yerr=errors, capsize=2, label=f"tuned gains ({CONFIDENCE:.0%} interval)")  # fmt: skip
        ax.set_xticks(x, labels)
        ax.set_ylabel(f"RMSE on {'held-out' if split == 'test' else 'training'} refs [deg]")
        legend_above(fig, [ax], max_columns=2)
    return fig
