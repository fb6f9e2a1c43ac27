"""Tracking metrics of the paper's Tables III and IV, on e = theta_d - theta_measured.

|e|_ave is normalised by the mean reference angle: mean|e| / mean|theta_d| * 100 %.
The paper does not print its denominator; its ratios of |e|_ave to RMSE (e.g. PID,
30 s: 7.15 % against 2.59 deg) imply one near the mean reference angle (~30 deg).
Var is the population variance of e (ddof = 0).
"""

from typing import NamedTuple

import numpy as np

ABS_AVE_DEFINITION = "|e|_ave = mean(|e|) / mean(|theta_d|) * 100 %"


class TrackingMetrics(NamedTuple):
    e_max_deg: float
    e_min_deg: float
    e_abs_ave_pct: float
    rmse_deg: float
    var_deg2: float


METRIC_LABELS = {
    "e_max_deg": "e_max [deg]",
    "e_min_deg": "e_min [deg]",
    "e_abs_ave_pct": "|e|_ave [%]",
    "rmse_deg": "RMSE [deg]",
    "var_deg2": "Var [deg^2]",
}


def tracking_metrics(reference_deg: np.ndarray, angle_deg: np.ndarray) -> TrackingMetrics:
    error = np.asarray(reference_deg, dtype=float) - np.asarray(angle_deg, dtype=float)
    if error.size == 0:
        raise ValueError("no samples to compute metrics on")
    return TrackingMetrics(
        e_max_deg=float(error.max()),
        e_min_deg=float(error.min()),
        e_abs_ave_pct=float(np.mean(np.abs(error)) / np.mean(np.abs(reference_deg)) * 100.0),
        rmse_deg=float(np.sqrt(np.mean(error**2))),
        var_deg2=float(np.var(error)),
    )


def best_values(rows: list[TrackingMetrics]) -> TrackingMetrics:
    """The best of each metric over methods: e_max and e_min closest to 0, the rest smallest."""
    return TrackingMetrics(
        e_max_deg=min(rows, key=lambda r: abs(r.e_max_deg)).e_max_deg,
        e_min_deg=min(rows, key=lambda r: abs(r.e_min_deg)).e_min_deg,
        e_abs_ave_pct=min(r.e_abs_ave_pct for r in rows),
        rmse_deg=min(r.rmse_deg for r in rows),
        var_deg2=min(r.var_deg2 for r in rows),
    )
