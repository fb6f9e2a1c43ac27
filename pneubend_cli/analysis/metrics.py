"""Tracking metrics of the paper's Tables III and IV, on e = theta_d - theta_measured.

|e|_ave is normalised by the mean reference angle: mean|e| / mean|theta_d| * 100 %.
The paper does not print its denominator; its ratios of |e|_ave to RMSE (e.g. PID,
30 s: 7.15 % against 2.59 deg) imply one near the mean reference angle (~30 deg).
Var is the population variance of e (ddof = 0).

The metrics are accumulated chunk by chunk (`RunningMetrics`), so a run of any length
needs no log in memory: each chunk's count, mean, sum of squared deviations (M2), min,
max, sum|e| and sum|theta_d| come from NumPy, and chunks are merged by Chan, Golub and
LeVeque's pairwise update (no cancellation of large squares). A chunked run and the
whole array give the same figures to about 1e-15 relative, not bit for bit (the sums
group the values differently): the contract is 1e-12 relative (design reference §7).
A figure that is undefined (|e|_ave of a reference that is 0 throughout) is None,
with the reason in `undefined`.

A settling window (`metrics.skip_s` of the config, as `skip_ticks`) leaves the first
ticks of a run out of every metric, on every path that computes them.
"""

import math
from typing import NamedTuple

import numpy as np

from pneubend_cli.config.experiment import ExperimentConfig
from pneubend_cli.core.errors import InputError

ABS_AVE_DEFINITION = "|e|_ave = mean(|e|) / mean(|theta_d|) * 100 %"
# The actuator rests straight (0 deg) at atmosphere: a reference that starts farther than this from rest
# opens with a start-up transient the metrics would count (2 deg: 40 times the bend sensor's 0.05 deg rms).
START_AWAY_FROM_REST_DEG = 2.0


class TrackingMetrics(NamedTuple):
    e_max_deg: float
    e_min_deg: float
    e_abs_ave_pct: float | None
    rmse_deg: float
    var_deg2: float

    def undefined(self) -> dict[str, str]:
        """The figures that are None, each with why."""
        return {"e_abs_ave_pct": "mean |theta_d| is 0"} if self.e_abs_ave_pct is None else {}


METRIC_LABELS = {
    "e_max_deg": "e_max [deg]",
    "e_min_deg": "e_min [deg]",
    "e_abs_ave_pct": "|e|_ave [%]",
    "rmse_deg": "RMSE [deg]",
    "var_deg2": "Var [deg^2]",
}


class RunningMetrics:
    """The metrics of a run fed to `add` chunk by chunk; `result()` equals `tracking_metrics` of the whole
    to 1e-12 relative.

    The first `skip_ticks` ticks fed are left out (a settling window).
    """

    def __init__(self, skip_ticks: int = 0) -> None:
        self._to_skip = skip_ticks
        self.samples = 0
        self._mean = 0.0
        self._m2 = 0.0  # sum of squared deviations from the mean
        self._abs_error_sum = 0.0
        self._abs_reference_sum = 0.0
        self._max, self._min = -math.inf, math.inf

    def add(self, reference_deg: np.ndarray, angle_deg: np.ndarray) -> None:
        reference = np.asarray(reference_deg, dtype=float)
        angle = np.asarray(angle_deg, dtype=float)
        if reference.shape != angle.shape or reference.ndim != 1:
            raise ValueError(f"reference and angle must be 1-D of one length, not {reference.shape} and {angle.shape}")
        if self._to_skip:
            skipped = min(self._to_skip, reference.size)
            reference, angle = reference[skipped:], angle[skipped:]
            self._to_skip -= skipped
        n = reference.size
        if n == 0:
            return
        error = reference - angle
        mean = float(np.mean(error))
        m2 = float(np.sum(np.square(error - mean)))
        total = self.samples + n
        delta = mean - self._mean
        self._mean += delta * n / total
        self._m2 += m2 + delta * delta * self.samples * n / total
        self.samples = total
        self._abs_error_sum += float(np.sum(np.abs(error)))
        self._abs_reference_sum += float(np.sum(np.abs(reference)))
        self._max = max(self._max, float(np.max(error)))
        self._min = min(self._min, float(np.min(error)))

    def result(self) -> TrackingMetrics:
        if self.samples == 0:
            raise ValueError("no samples to compute metrics on")
        variance = self._m2 / self.samples
        abs_reference = self._abs_reference_sum
        return TrackingMetrics(
            e_max_deg=self._max,
            e_min_deg=self._min,
            e_abs_ave_pct=self._abs_error_sum / abs_reference * 100.0 if abs_reference > 0 else None,
            rmse_deg=math.sqrt(self._mean**2 + variance),
            var_deg2=variance,
        )


def tracking_metrics(reference_deg: np.ndarray, angle_deg: np.ndarray, skip_ticks: int = 0) -> TrackingMetrics:
    metrics = RunningMetrics(skip_ticks)
    metrics.add(reference_deg, angle_deg)
    return metrics.result()


def skip_ticks(skip_s: float, dt_s: float) -> int:
    """Ticks in a settling window of `skip_s` seconds at period `dt_s` (rounded to the nearest tick)."""
    return int(round(skip_s / dt_s))


def settling_ticks(config: ExperimentConfig) -> int:
    """The settling window a config's runs leave out of every metric (`metrics.skip_s`), in ticks: the one
    place each path that computes metrics (a run, the evaluation kernel, a trial on the rig) takes it from."""
    return skip_ticks(config.metrics.skip_s, config.controller.dt_s)


def start_warning(reference_name: str, reference_deg: np.ndarray, skip_s: float) -> str | None:
    """A warning for a reference that starts more than START_AWAY_FROM_REST_DEG from rest with no settling
    window, or None."""
    first = float(reference_deg[0]) if len(reference_deg) else 0.0
    if skip_s > 0 or abs(first) <= START_AWAY_FROM_REST_DEG:
        return None
    return (
        f"reference {reference_name} starts at {first:.3g} deg, more than {START_AWAY_FROM_REST_DEG:g} deg from "
        "rest (0 deg): the start-up transient enters every metric; set metrics.skip_s to leave it out"
    )


def check_skip(skip_ticks: int, reference_ticks: int, reference_name: str, skip_s: float) -> None:
    """A settling window must leave at least one tick of the reference to measure."""
    if skip_ticks >= reference_ticks:
        raise InputError(
            f"metrics.skip_s={skip_s:g} leaves no tick of reference {reference_name} ({reference_ticks} ticks) "
            "to compute the metrics on"
        )


def best_values(rows: list[TrackingMetrics]) -> TrackingMetrics:
    """The best of each metric over methods: e_max and e_min closest to 0, the rest smallest (None if undefined
    for every method)."""

    def smallest(field: str) -> float | None:
        defined = [getattr(r, field) for r in rows if getattr(r, field) is not None]
        return min(defined) if defined else None

    return TrackingMetrics(
        e_max_deg=min(rows, key=lambda r: abs(r.e_max_deg)).e_max_deg,
        e_min_deg=min(rows, key=lambda r: abs(r.e_min_deg)).e_min_deg,
        e_abs_ave_pct=smallest("e_abs_ave_pct"),
        rmse_deg=smallest("rmse_deg"),
        var_deg2=smallest("var_deg2"),
    )
