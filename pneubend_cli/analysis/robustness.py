"""Statistics of a robustness study: medians with order-statistic CIs, paired ratios to baselines, win rates.

The input is the study's sample table: one row per (sample, reference, method), with
`status` (completed, or how it failed) and the metrics of the completed runs. Every
method ran on the same sampled plant, reference and noise seed within a sample, so a
method is compared with a baseline sample by sample (paired ratios). A run that did not
complete counts as +inf, never dropped: a median is undefined once half or more of its
values are infinite, and a failed run ranks last in the win rates. A median's CI is the
distribution-free order-statistic interval (SciPy's `quantile_test`), undefined below
MIN_CI_VALUES values. docs/robust-statistics.md gives every rule.
"""

import numpy as np
import pandas as pd
from scipy.stats import quantile_test

from pneubend_cli.analysis.tables import markdown_row

CONFIDENCE = 0.95
# Metrics summarised, as (column, label with unit).
METRICS = (("rmse_deg", "RMSE [deg]"), ("var_deg2", "Var [deg^2]"), ("max_abs_e_deg", "max |e| [deg]"))
# Paired ratios are taken of RMSE against these methods, when they ran.
BASELINES = ("pid", "two_dof")
RATIO_COLUMNS = ["reference", "method", "baseline", "metric", "pairs", "infinite", "median", "ci_low", "ci_high"]


# The fewest values whose range, [x_(1), x_(n)], covers the median with CONFIDENCE.
MIN_CI_VALUES = next(n for n in range(1, 100) if 1.0 - 2.0 ** (1 - n) >= CONFIDENCE)


def median_ci(values: np.ndarray) -> tuple[float, float, float]:
    """(median, CI low, CI high) of `values`, +inf for a failed run; NaN for what the data cannot give.

    The median is NaN when half or more of the values are infinite (or there are none);
    the CI is NaN below MIN_CI_VALUES values.
    """
    values = np.asarray(values, dtype=float)
    if values.size == 0 or 2 * np.count_nonzero(np.isinf(values)) >= values.size:
        return (np.nan, np.nan, np.nan)
    median = float(np.median(values))
    interval = quantile_test(values, q=median, p=0.5).confidence_interval(CONFIDENCE)
    return (median, float(interval.low), float(interval.high))


def with_failures(samples: pd.DataFrame, metric: str) -> pd.Series:
    """The metric of every run, +inf for a run that did not complete."""
    return samples[metric].where(samples["status"] == "completed", np.inf).astype(float)


def paired_ratios(samples: pd.DataFrame, metric: str, baseline: str) -> pd.DataFrame:
    """Per (reference, method, sample): metric / the baseline's metric on the same sample, failures included.

    Only the method failed: inf; only the baseline: 0; both: 1.
    """
    wide = _wide(samples, metric)
    if baseline not in wide:
        return pd.DataFrame(columns=["reference", "sample", "method", "ratio"])
    base = wide[baseline].to_numpy()[:, None]
    mine = wide.to_numpy()
    with np.errstate(invalid="ignore"):
        ratios = np.where(np.isinf(mine) & np.isinf(base), 1.0, mine / base)
    frame = pd.DataFrame(ratios, index=wide.index, columns=wide.columns)
    long = frame.stack(future_stack=True).rename("ratio").reset_index()
    return long.dropna(subset=["ratio"])


def win_rates(samples: pd.DataFrame) -> pd.DataFrame:
    """Per (reference, method): the share of samples won (lowest RMSE, a failure last; a tie split) and the ties.

    Columns `win_rate` and `tied` (samples whose lowest RMSE the method shared with others).
    """
    rmse = _wide(samples, "rmse_deg")
    lowest = rmse.min(axis=1)
    winners = rmse.eq(lowest, axis=0)
    sharing = winners.sum(axis=1)
    share = winners.div(sharing, axis=0)
    tied = winners & (sharing > 1).to_numpy()[:, None]
    by_reference = rmse.index.get_level_values("reference")
    result = pd.DataFrame(
        {
            "win_rate": share.groupby(by_reference, sort=False).mean().stack(),
            "tied": tied.groupby(by_reference, sort=False).sum().stack().astype(int),
        }
    )
    result.index.names = ["reference", "method"]
    return result


def summary_table(samples: pd.DataFrame) -> pd.DataFrame:
    """One row per (reference, method), in the order of `samples`: counts, medians with CIs, RMSE ratios, wins."""
    wins = win_rates(samples)
    ratios = {b: paired_ratios(samples, "rmse_deg", b) for b in BASELINES}
    values = {metric: with_failures(samples, metric) for metric, _ in METRICS}
    rows = []
    for (reference, method), runs in samples.groupby(["reference", "method"], sort=False):
        failed = int((runs["status"] != "completed").sum())
        row = {"reference": reference, "method": method, "samples": len(runs), "failed": failed}
        for metric, _ in METRICS:
            row.update(_ci_cells(metric, values[metric].loc[runs.index].to_numpy()))
        for baseline, frame in ratios.items():
            if method == baseline or frame.empty:
                continue
            mine = frame[(frame["reference"] == reference) & (frame["method"] == method)]["ratio"].to_numpy()
            row.update(_ci_cells(f"rmse_ratio_to_{baseline}", mine))
        row["win_rate"] = float(wins["win_rate"].get((reference, method), 0.0))
        row["tied"] = int(wins["tied"].get((reference, method), 0))
        rows.append(row)
    return pd.DataFrame(rows)


def ratio_table(samples: pd.DataFrame) -> pd.DataFrame:
    """Paired ratios of every metric to every baseline that ran: median and CI per (reference, method)."""
    rows = []
    for baseline in BASELINES:
        for metric, _ in METRICS:
            frame = paired_ratios(samples, metric, baseline)
            for (reference, method), group in frame.groupby(["reference", "method"], sort=False):
                if method == baseline:
                    continue
                ratios = group["ratio"].to_numpy()
                median, low, high = median_ci(ratios)
                rows.append(
                    {"reference": reference, "method": method, "baseline": baseline, "metric": metric,
                     "pairs": len(group), "infinite": int(np.isinf(ratios).sum()), "median": median,
                     "ci_low": low, "ci_high": high}
                )  # fmt: skip
    return pd.DataFrame(rows, columns=RATIO_COLUMNS)


NOTE = (
    f"Median [{CONFIDENCE:.0%} order-statistic CI of the median; none below {MIN_CI_VALUES} values]. A failed "
    "(diverged) run counts as +inf: a median is undefined once half or more of its values failed. Ratios are "
    "paired: per sample, the method's RMSE over the baseline's on the same plant, reference and noise (inf: only "
    "the method failed; 0: only the baseline; 1: both). wins: share of samples with the lowest RMSE, a failure "
    "last, a tie split between the methods that share it (tied: such samples)."
)


def markdown_summary(summary: pd.DataFrame, labels: dict[str, str]) -> str:
    """The summary as one Markdown table per reference: median [95 % CI] per cell, failures beside them."""
    parts = []
    ratio_columns = [b for b in BASELINES if f"rmse_ratio_to_{b}_median" in summary]
    for reference, rows in summary.groupby("reference", sort=False):
        header = ["method", "failed", *(label for _, label in METRICS)]
        header += [f"RMSE / {labels.get(b, b)}" for b in ratio_columns] + ["wins", "tied"]
        lines = [f"### {reference}", "", markdown_row(header), "|" + "---|" * len(header)]
        for row in rows.to_dict("records"):
            cells = [labels.get(row["method"], row["method"]), f"{row['failed']}/{row['samples']}"]
            cells += [ci_text(row, metric, _short) for metric, _ in METRICS]
            cells += [ci_text(row, f"rmse_ratio_to_{b}", _short) for b in ratio_columns]
            cells += [f"{row['win_rate']:.0%}", str(row["tied"])]
            lines.append(markdown_row(cells))
        parts.append("\n".join(lines))
    return "\n\n".join(parts) + "\n\n" + NOTE + "\n"


def undefined_medians(summary: pd.DataFrame) -> dict[str, str]:
    """'reference/method/statistic' -> why, for every median of the summary that is undefined."""
    reasons = {}
    for row in summary.to_dict("records"):
        for column in [c for c in row if c.endswith("_median") and np.isnan(row[c])]:
            name = column.removesuffix("_median")
            if np.isnan(row[f"{name}_n"]):
                continue  # not a statistic of this row (a baseline's ratio to itself)
            n, infinite = int(row[f"{name}_n"]), int(row[f"{name}_infinite"])
            why = f"{infinite} of {n} values failed; a median needs fewer than half" if n else "no values"
            reasons[f"{row['reference']}/{row['method']}/{name}"] = why
    return reasons


def ci_text(row: dict, name: str, number) -> str:
    """'median [low, high]' of statistic `name` of a summary row; 'undefined (k/n failed)' when it is."""
    median, low, high = row.get(f"{name}_median"), row.get(f"{name}_ci_low"), row.get(f"{name}_ci_high")
    n, infinite = row.get(f"{name}_n"), row.get(f"{name}_infinite")
    if median is None or np.isnan(median):
        if n is None or np.isnan(n) or n == 0:
            return "-"
        return f"undefined ({int(infinite)}/{int(n)} failed)"
    if low is None or np.isnan(low):
        return number(median)
    return f"{number(median)} [{number(low)}, {number(high)}]"


def _short(value: float) -> str:
    return f"{value:.3g}"


def _wide(samples: pd.DataFrame, metric: str) -> pd.DataFrame:
    """(reference, sample) x method of the metric, +inf for failures, methods in the study's order."""
    frame = samples.assign(**{metric: with_failures(samples, metric)})
    wide = frame.pivot_table(index=["reference", "sample"], columns="method", values=metric, aggfunc="first")
    wide = wide.reindex(columns=list(dict.fromkeys(samples["method"])))
    order = list(dict.fromkeys(samples["reference"]))
    return wide.reindex(sorted(wide.index, key=lambda key: (order.index(key[0]), key[1])))


def _ci_cells(name: str, values: np.ndarray) -> dict[str, float]:
    median, low, high = median_ci(values)
    return {
        f"{name}_median": median,
        f"{name}_ci_low": low,
        f"{name}_ci_high": high,
        f"{name}_n": int(values.size),
        f"{name}_infinite": int(np.isinf(values).sum()),
    }
