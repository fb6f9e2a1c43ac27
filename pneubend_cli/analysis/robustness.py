"""Statistics of a robustness study: medians with bootstrap CIs, paired ratios to baselines, win rates.

The input is the study's sample table: one row per (sample, reference, method), with
`status` (completed or diverged) and the metrics of the completed runs. Every method
ran on the same sampled plant, reference and noise seed within a sample (a paired
design), so a method is compared with a baseline sample by sample: the ratio of the
two runs' metric on each sample, then the median of those ratios. Pairing removes the
spread that the plants themselves cause, which is most of it.

Confidence intervals are percentile bootstrap intervals of the median (BOOTSTRAP_RESAMPLES
resamples with replacement, CONFIDENCE level), each from its own generator seeded by
the study's seed and the statistic's name, so a CI is the same on every rerun and does
not change when another method is added. A diverged run has no metrics: it is counted
per method, left out of that method's medians and of the ratios of its samples, and
loses its sample in the win rate.
"""

import zlib

import numpy as np
import pandas as pd

BOOTSTRAP_RESAMPLES = 2000
CONFIDENCE = 0.95
# Metrics summarised, as (column, label with unit).
METRICS = (("rmse_deg", "RMSE [deg]"), ("var_deg2", "Var [deg^2]"), ("max_abs_e_deg", "max |e| [deg]"))
# Paired ratios are taken of RMSE against these methods, when they ran.
BASELINES = ("pid", "two_dof")
RATIO_COLUMNS = ["reference", "method", "baseline", "metric", "pairs", "median", "ci_low", "ci_high"]


def median_ci(values: np.ndarray, seed: int, key: str) -> tuple[float, float, float]:
    """(median, CI low, CI high) of `values`; NaN for what the data cannot give (no values; one value: no CI)."""
    values = np.asarray(values, dtype=float)
    if values.size == 0:
        return (np.nan, np.nan, np.nan)
    median = float(np.median(values))
    if values.size < 2:
        return (median, np.nan, np.nan)
    rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(zlib.crc32(key.encode()),)))
    resampled = np.median(values[rng.integers(0, values.size, size=(BOOTSTRAP_RESAMPLES, values.size))], axis=1)
    tail = (1.0 - CONFIDENCE) / 2.0
    low, high = np.quantile(resampled, [tail, 1.0 - tail])
    return (median, float(low), float(high))


def paired_ratios(samples: pd.DataFrame, metric: str, baseline: str) -> pd.DataFrame:
    """Per (reference, method, sample): metric / the baseline's metric on the same sample; both must have completed."""
    wide = samples.pivot_table(index=["reference", "sample"], columns="method", values=metric, aggfunc="first")
    wide = wide.reindex(columns=list(dict.fromkeys(samples["method"])))  # the study's order of methods
    if baseline not in wide:
        return pd.DataFrame(columns=["reference", "sample", "method", "ratio"])
    ratios = wide.div(wide[baseline], axis=0)
    long = ratios.stack(future_stack=True).rename("ratio").reset_index()
    return long.dropna(subset=["ratio"])


def win_rates(samples: pd.DataFrame) -> pd.Series:
    """Per (reference, method): share of the samples where the method had the lowest RMSE (diverged: never)."""
    rmse = samples.pivot_table(index=["reference", "sample"], columns="method", values="rmse_deg", aggfunc="first")
    rmse = rmse.reindex(columns=list(dict.fromkeys(samples["method"])))
    decided = rmse.notna().any(axis=1)
    winners = rmse[decided].idxmin(axis=1)
    counts = winners.groupby(level="reference").value_counts()
    totals = rmse.groupby(level="reference").size()
    shares = {
        (reference, method): counts.get((reference, method), 0) / totals[reference]
        for reference in totals.index
        for method in rmse.columns
    }
    return pd.Series(shares, name="win_rate")


def summary_table(samples: pd.DataFrame, seed: int) -> pd.DataFrame:
    """One row per (reference, method), in the order of `samples`: counts, medians with CIs, RMSE ratios, win rate."""
    wins = win_rates(samples)
    ratios = {b: paired_ratios(samples, "rmse_deg", b) for b in BASELINES}
    rows = []
    for (reference, method), runs in samples.groupby(["reference", "method"], sort=False):
        done = runs[runs["status"] == "completed"]
        row = {"reference": reference, "method": method, "samples": len(runs), "failed": len(runs) - len(done)}
        for metric, _ in METRICS:
            row.update(_ci_cells(metric, done[metric].to_numpy(), seed, f"{reference}/{method}/{metric}"))
        for baseline, frame in ratios.items():
            if method == baseline or frame.empty:
                continue
            mine = frame[(frame["reference"] == reference) & (frame["method"] == method)]["ratio"].to_numpy()
            row.update(_ci_cells(f"rmse_ratio_to_{baseline}", mine, seed, f"{reference}/{method}/ratio/{baseline}"))
        row["win_rate"] = wins.get((reference, method), 0.0)
        rows.append(row)
    return pd.DataFrame(rows)


def ratio_table(samples: pd.DataFrame, seed: int) -> pd.DataFrame:
    """Paired ratios of every metric to every baseline that ran: median and CI per (reference, method)."""
    rows = []
    for baseline in BASELINES:
        for metric, _ in METRICS:
            frame = paired_ratios(samples, metric, baseline)
            for (reference, method), group in frame.groupby(["reference", "method"], sort=False):
                if method == baseline:
                    continue
                key = f"{reference}/{method}/{metric}/{baseline}"
                median, low, high = median_ci(group["ratio"].to_numpy(), seed, key)
                rows.append(
                    {"reference": reference, "method": method, "baseline": baseline, "metric": metric,
                     "pairs": len(group), "median": median, "ci_low": low, "ci_high": high}
                )  # fmt: skip
    return pd.DataFrame(rows, columns=RATIO_COLUMNS)


def markdown_summary(summary: pd.DataFrame, labels: dict[str, str]) -> str:
    """The summary as one Markdown table per reference: median [95 % CI] per cell."""
    parts = []
    ratio_columns = [b for b in BASELINES if f"rmse_ratio_to_{b}_median" in summary]
    for reference, rows in summary.groupby("reference", sort=False):
        header = ["method", "failed", *(label for _, label in METRICS)]
        header += [f"RMSE / {labels.get(b, b)}" for b in ratio_columns] + ["wins"]
        lines = [f"### {reference}", "", _markdown_row(header), "|" + "---|" * len(header)]
        for row in rows.itertuples(index=False):
            cells = [labels.get(row.method, row.method), f"{row.failed}/{row.samples}"]
            cells += [_ci_text(row._asdict(), metric) for metric, _ in METRICS]
            cells += [_ci_text(row._asdict(), f"rmse_ratio_to_{b}") for b in ratio_columns]
            cells.append(f"{row.win_rate:.0%}")
            lines.append(_markdown_row(cells))
        parts.append("\n".join(lines))
    note = (
        f"Median [{CONFIDENCE:.0%} bootstrap CI of the median]. Ratios are paired: per sample, the method's RMSE "
        "over the baseline's on the same plant, reference and noise. wins: share of samples with the lowest RMSE."
    )
    return "\n\n".join(parts) + "\n\n" + note + "\n"


def _markdown_row(cells: list[str]) -> str:
    """One row of a Markdown table, each pipe inside a cell escaped (``max |e|`` would split its cell)."""
    return "| " + " | ".join(cell.replace("|", "\\|") for cell in cells) + " |"


def _ci_cells(name: str, values: np.ndarray, seed: int, key: str) -> dict[str, float]:
    median, low, high = median_ci(values, seed, key)
    return {f"{name}_median": median, f"{name}_ci_low": low, f"{name}_ci_high": high}


def _ci_text(row: dict, name: str) -> str:
    median, low, high = row[f"{name}_median"], row[f"{name}_ci_low"], row[f"{name}_ci_high"]
    if np.isnan(median):
        return "-"
    if np.isnan(low):
        return f"{median:.3g}"
    return f"{median:.3g} [{low:.3g}, {high:.3g}]"
