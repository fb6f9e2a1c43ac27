"""Least-squares fit of the twin's hysteresis family to a record's fitted segment.

Fitted: the play operators' band fractions and weights, the bands' saturation pressure,
the static map's gain and saturation, the pressure sensor's zero error (it shifts the
whole loop and is otherwise taken for hysteresis), and, with `mechanical_lag: fit`, the
lag's natural frequency (its damping held at plant.mechanics: slow sweeps reveal only
the lag's delay, 2 zeta / omega_n).

The start is generic, derived from the data alone (bands spread over [0, 0.9], equal
weights, scales from the record's ranges), never from the config's twin, so fitting a
twin's own data is a real test. The model is simulated over the whole record, so the
held-out segments follow their history; their RMSE tests the fit.
"""

import math
from collections.abc import Callable
from typing import NamedTuple

import numpy as np
from scipy.optimize import least_squares

from pneubend_cli.config.identify import HysteresisFitConfig
from pneubend_cli.config.plant import HysteresisConfig, MechanicsConfig
from pneubend_cli.identification.diagnostics import bound_warnings, optimiser_warnings
from pneubend_cli.identification.model import max_lag_step_s, simulate_angle_deg
from pneubend_cli.identification.record import IdentificationRecord
from pneubend_cli.plant.hysteresis import HysteresisParams
from pneubend_cli.plant.mechanics import MechanicsParams

# Bounds of the fitted natural frequency; the lag's integration step follows the upper one.
NATURAL_FREQUENCY_BOUNDS_HZ = (0.1, 20.0)
MAX_BAND_FRACTION = 0.99
# Residual (in output units) per unit the raw weights' sum strays from 1: pins the scale
# the normalisation leaves free.
WEIGHT_SUM_PENALTY = 10.0
# Residuals are means over consecutive fitted samples, so that at most this many reach the
# optimiser: each iteration's SVD of the Jacobian costs in proportion. Averaging a few
# samples (8 ms at 500 Hz) loses nothing of a loop but noise.
MAX_RESIDUALS = 10_000


class HysteresisFit(NamedTuple):
    hysteresis: HysteresisConfig  # operators sorted by band
    pressure_offset_kpa: float  # sensor zero error: measured = true + offset
    mechanical_lag: str  # "fit", "config" or "none" (as used: none without a time column)
    natural_frequency_hz: float | None  # of the lag, fitted or from the config; None without one
    damping_ratio: float | None
    model_angle_deg: np.ndarray  # the fitted model over the whole record
    rmse_fitted_deg: float
    rmse_held_out_deg: float | None  # None when nothing was held out
    rmse_by_segment_deg: dict[int, float]
    evaluations: int
    message: str  # the optimiser's
    warnings: list[str]  # parameters at bounds, an early stop


def fit_hysteresis(
    record: IdentificationRecord,
    config: HysteresisFitConfig,
    mechanics: MechanicsConfig,
    on_evaluation: Callable[[], None] = lambda: None,
    smoothing_samples: int = 1,
) -> HysteresisFit:
    """Fit by least squares on segment 0 of `record`, its pressure smoothed over `smoothing_samples`
    (1: not at all). `on_evaluation` runs before every model evaluation (a progress bar; a Ctrl-C
    check, which must raise between compiled calls)."""
    problem = _Problem(record, config, mechanics, smoothing_samples)
    start, lower, upper = problem.start_and_bounds()

    def residuals(x: np.ndarray) -> np.ndarray:
        on_evaluation()
        # The model runs forward in time: the samples after the last fitted one do not matter here.
        error = problem.simulate(x, problem.fitted_until)[problem.fitted[: problem.fitted_until]] - problem.target
        return np.append(problem.block_means(error), WEIGHT_SUM_PENALTY * (x[problem.n : 2 * problem.n].sum() - 1.0))

    solution = least_squares(
        residuals, start, bounds=(lower, upper), x_scale="jac", max_nfev=100 * start.size, tr_solver="lsmr"
    )
    names = [f"band_fractions[{i}]" for i in range(problem.n)] + [f"weights[{i}]" for i in range(problem.n)]
    names += ["band_saturation_pressure", "angle_gain", "saturation_pressure", "pressure_offset", "natural_frequency"]
    at_bounds = bound_warnings("twin", names[: start.size], solution.x, lower, upper)
    # A weight at 0 drops an operator: a choice the fit may make, not a constraint that binds.
    at_bounds = [note for note in at_bounds if not ("weights[" in note and "lower bound" in note)]
    notes = optimiser_warnings("twin", solution) + at_bounds
    return problem.result(solution.x, solution.nfev, solution.message, notes)


class _Problem:
    """The parameter vector [bands, raw weights, ln p_sat, ln gain, ln S, offset, (ln f_n)] and its model."""

    def __init__(
        self, record: IdentificationRecord, config: HysteresisFitConfig, mechanics: MechanicsConfig, smoothing: int
    ):
        self.record = record
        self.n = config.operators
        self.pressure = record.smoothed_pressure_kpa(smoothing)
        self.fitted = ~record.held_out
        self.fitted_until = int(np.flatnonzero(self.fitted)[-1]) + 1
        self.target = record.angle_deg[: self.fitted_until][self.fitted[: self.fitted_until]]
        block = math.ceil(self.target.size / MAX_RESIDUALS)
        self.block_starts = np.arange(0, self.target.size, block)
        self.block_sizes = np.diff(np.append(self.block_starts, self.target.size))
        self.lag = config.mechanical_lag if record.time_s is not None else "none"
        self.run_starts = np.asarray(record.run_starts, dtype=np.int64)
        self.damping_ratio = mechanics.damping_ratio
        self.config_frequency_hz = mechanics.natural_frequency_hz
        self.interval_s = (
            np.append(np.diff(record.time_s), 0.0) if record.time_s is not None else np.zeros(self.pressure.size)
        )
        fastest = NATURAL_FREQUENCY_BOUNDS_HZ[1] if self.lag == "fit" else self.config_frequency_hz
        self.max_step_s = max_lag_step_s(fastest)

    def start_and_bounds(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        n = self.n
        pressure, angle = self.pressure[self.fitted], self.record.angle_deg[self.fitted]
        top = max(float(pressure.max()), 1e-9)
        gain = max(1.5 * float(np.ptp(angle)) / max(float(np.ptp(pressure)), 1e-9), 1e-9)
        start = [*((np.arange(n) + 0.5) / n * 0.9), *np.full(n, 1.0 / n), *np.log([top / 2, gain, 2 * top]), 0.0]
        lower = [*np.zeros(n), *np.zeros(n), *np.log([1e-3 * top, 1e-3 * gain, 1e-2 * top]), -0.05 * top]
        upper = [*np.full(n, MAX_BAND_FRACTION), *np.full(n, 10.0), *np.log([1e3 * top, 1e3 * gain, 1e3 * top])]
        upper.append(0.05 * top)
        if self.lag == "fit":
            start.append(math.log(2.0))
            lower.append(math.log(NATURAL_FREQUENCY_BOUNDS_HZ[0]))
            upper.append(math.log(NATURAL_FREQUENCY_BOUNDS_HZ[1]))
        return np.array(start), np.array(lower), np.array(upper)

    def hysteresis(self, x: np.ndarray) -> HysteresisConfig:
        n = self.n
        order = np.argsort(x[:n], kind="stable")
        weights = x[n : 2 * n] / max(x[n : 2 * n].sum(), 1e-12)
        saturation, gain, scale = np.exp(x[2 * n : 2 * n + 3])
        return HysteresisConfig(
            band_fractions=[float(b) for b in x[:n][order]],
            weights=[float(w) for w in weights[order]],
            band_saturation_pressure_kpa=float(saturation),
            angle_gain_deg_per_kpa=float(gain),
            saturation_pressure_kpa=float(scale),
        )

    def block_means(self, error: np.ndarray) -> np.ndarray:
        """Block means, scaled by sqrt(block size) so the cost stays a sum of squares over samples."""
        return np.add.reduceat(error, self.block_starts) / np.sqrt(self.block_sizes)

    def natural_frequency_hz(self, x: np.ndarray) -> float | None:
        if self.lag == "fit":
            return math.exp(x[-1])
        return self.config_frequency_hz if self.lag == "config" else None

    def simulate(self, x: np.ndarray, samples: int | None = None) -> np.ndarray:
        """The model's angle over the first `samples` samples (default: all)."""
        n = self.n
        until = slice(0, samples)
        weights = x[n : 2 * n]
        hysteresis = HysteresisParams(
            band_fractions=np.ascontiguousarray(x[:n]),
            band_saturation_pressure_kpa=math.exp(x[2 * n]),
            weights=np.ascontiguousarray(weights / weights.sum() if weights.sum() > 0 else np.full(n, 1.0 / n)),
            angle_gain_deg_per_kpa=math.exp(x[2 * n + 1]),
            saturation_pressure_kpa=math.exp(x[2 * n + 2]),
            creep_fraction=0.0,  # the fitted family is rate-independent: no creep
            creep_time_constant_s=1.0,
        )
        frequency = self.natural_frequency_hz(x) or self.config_frequency_hz
        mechanics = MechanicsParams(2.0 * math.pi * frequency, self.damping_ratio, 0.0, 1.0)  # and no friction
        input_kpa = self.pressure[until] - x[2 * n + 3]
        return simulate_angle_deg(
            hysteresis,
            mechanics,
            input_kpa,
            self.interval_s[until],
            self.run_starts,
            self.max_step_s,
            self.lag != "none",
        )

    def result(self, x: np.ndarray, evaluations: int, message: str, warnings: list[str]) -> HysteresisFit:
        model = self.simulate(x)
        error = model - self.record.angle_deg
        by_segment = {int(s): _rms(error[self.record.segment == s]) for s in np.unique(self.record.segment)}
        held_out = self.record.held_out
        return HysteresisFit(
            hysteresis=self.hysteresis(x),
            pressure_offset_kpa=float(x[2 * self.n + 3]),
            mechanical_lag=self.lag,
            natural_frequency_hz=self.natural_frequency_hz(x),
            damping_ratio=self.damping_ratio if self.lag != "none" else None,
            model_angle_deg=model,
            rmse_fitted_deg=_rms(error[self.fitted]),
            rmse_held_out_deg=_rms(error[held_out]) if held_out.any() else None,
            rmse_by_segment_deg=by_segment,
            evaluations=int(evaluations),
            message=str(message),
            warnings=warnings,
        )


def _rms(values: np.ndarray) -> float:
    return float(np.sqrt(np.mean(values**2)))
