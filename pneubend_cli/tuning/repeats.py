"""Independent repeats of a tuning study: their seeds, and what holds across them.

Repeat k of every method uses sampler seed `repeat_seeds(seed, n)[k]` (repeat 0 the
seed itself, the others drawn from `SeedSequence(seed, spawn_key=(1, k))`), so the
repeats are reproducible from `--seed` and independent of how many are asked. The
noise seeds of the training and the held-out references are the same in every repeat:
the repeats differ only in what the optimiser tried, so the spread across them is the
spread a researcher would see by tuning again.

The interval of a held-out figure across repeats is Student's t interval of the mean
(`scipy.stats.t`), not a bootstrap: with 3-10 repeats a percentile bootstrap of the mean
cannot reach beyond the values seen and is too narrow by about sqrt((n-1)/n) and more,
while the t interval is exact for normal values and close for a mean of a few
well-behaved ones. Every figure is non-negative, so an interval is cut at 0.
"""

import numpy as np
import pandas as pd
from scipy import stats

CONFIDENCE = 0.95


def repeat_seeds(seed: int, repeats: int) -> list[int]:
    """The sampler seed of each repeat: `seed` first, then seeds derived from it."""
    derived = [int(np.random.SeedSequence(seed, spawn_key=(1, k)).generate_state(1)[0]) for k in range(1, repeats)]
    return [seed, *derived]


def t_interval(values: np.ndarray) -> tuple[float, float]:
    """The CONFIDENCE t interval of the mean of `values` (non-negative figures: its lower end at 0 at least);
    NaN for fewer than two values or a non-finite one."""
    values = np.asarray(values, dtype=float)
    if len(values) < 2 or not np.all(np.isfinite(values)):
        return np.nan, np.nan
    mean, sem = float(values.mean()), float(stats.sem(values))
    if sem == 0.0:
        return mean, mean
    low, high = stats.t.interval(CONFIDENCE, len(values) - 1, loc=mean, scale=sem)
    return max(0.0, float(low)), float(high)


def ranking_agreement(per_repeat: pd.Series, ranking: list[str]) -> tuple[int, list[int]]:
    """How often `ranking` (labels, best first) held across repeats, from each repeat's figure per method
    (`per_repeat`, indexed by (label, repeat)): the repeats in which the whole order held, and for each
    neighbouring pair the repeats in which the first was below the second."""
    table = per_repeat.unstack("method")[ranking] if ranking else per_repeat.unstack("method")
    values = table.to_numpy(dtype=float)
    if values.shape[1] < 2:
        return len(values), []
    pairs = values[:, :-1] < values[:, 1:]
    return int(pairs.all(axis=1).sum()), [int(n) for n in pairs.sum(axis=0)]
