"""The twin's own family (pressure-widening play bank, static map, mechanical lag): its model and its fit.

The model runs the same compiled functions as the sim's plant (`plant.hysteresis`,
`plant.mechanics`) on a recorded pressure: the play bank, the static output map and,
optionally, the second-order mechanical lag. So a fitted parameter set means exactly
what it means in the twin, and it is the only family whose fit becomes a `plant:`
fragment (plant_fit.yaml) that `run --plant` puts into the twin.

Fit (`fit_hysteresis`, docs/identification.md "Twin fit"): least squares on the fitted
samples, from a start derived from the data alone, never from the config's twin, so that
fitting a twin's own data is a real test. The lag's damping is held at plant.mechanics:
slow sweeps reveal only the lag's delay, 2 zeta / omega_n.

Inverse (`inverse`): of the rate-independent part, the mechanical lag left out (a
feedforward cannot undo a lag without differentiating the reference twice). The static
map inverts in closed form, z = -S ln(1 - theta/(gain S)); the play bank, whose output
at a sample is a continuous non-decreasing function of that sample's pressure (every
operator's state is clipped into a band whose edges p -+ band_i p/(1 + p/p_sat) rise
with p for band fractions <= 1), is inverted sample by sample by bisection on the
pressure, the operators' states carried along as in the forward model. This is the
inverse-hysteresis compensator of Kuhnen & Janocha (2001) for a generalised play bank
(Al Janaideh, Rakheja & Su 2011, IEEE/ASME Trans. Mechatronics 16(4)), solved
numerically since the pressure-widening bands have no closed-form inverse operator.
"""

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from pneubend_cli.config.identify import HysteresisFitConfig
from pneubend_cli.config.plant import HysteresisConfig, MechanicsConfig
from pneubend_cli.core.compiled import njit
from pneubend_cli.identification.models.base import (
    FitData,
    Fitted,
    HysteresisModel,
    bound_warnings,
    optimiser_warnings,
    restarts,
    rms,
)
from pneubend_cli.plant.hysteresis import HysteresisParams, hysteresis_params, output_map_deg, update_play_bank
from pneubend_cli.plant.mechanics import MechanicsParams, advance_mechanics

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


# Semi-implicit Euler steps of the lag are kept below this fraction of 1/omega_n.
MAX_STEP_OMEGA = 0.25
# After this many times the lag's slowest decay time (1/(zeta omega_n) underdamped, at most
# 2 zeta/omega_n overdamped) it has settled (e^-30) on the held static angle: a longer
# pause costs no more steps.
SETTLED_DECAY_TIMES = 30.0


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


@dataclass(eq=False)
class TwinModel(HysteresisModel):
    family = "twin"
    description = "the twin's family: pressure-widening play bank, static map, second-order lag (least squares)"
    has_inverse = True
    hysteresis: HysteresisConfig
    pressure_offset: float
    natural_frequency_hz: float | None = None
    damping_ratio: float | None = None
    # The full fit, for plant_fit.yaml and fit.json; None when loaded from a file.
    fit_result: HysteresisFit | None = field(default=None, init=False)

    def __post_init__(self) -> None:
        self.hysteresis = HysteresisConfig.model_validate(self.hysteresis)
        self.pressure_offset = float(self.pressure_offset)
        for name in ("natural_frequency_hz", "damping_ratio"):  # the lag's second-order mechanics, if fitted
            if getattr(self, name) is not None and not getattr(self, name) > 0:
                raise ValueError(f"{name} must be above 0 (got {getattr(self, name)!r})")

    @classmethod
    def fit(
        cls,
        data: FitData,
        config: HysteresisFitConfig | None = None,
        mechanics: MechanicsConfig | None = None,
        on_evaluation: Callable[[], None] = lambda: None,
    ) -> Fitted:
        result = fit_hysteresis(data, config or HysteresisFitConfig(), mechanics or MechanicsConfig(), on_evaluation)
        model = cls(result.hysteresis, result.pressure_offset_kpa, result.natural_frequency_hz, result.damping_ratio)
        model.fit_result = result
        return Fitted(model, result.warnings, result.evaluations)

    def simulate(self, input_values, run_starts=None, interval_s=None) -> np.ndarray:
        pressure = np.ascontiguousarray(input_values, dtype=float) - self.pressure_offset
        lagged = interval_s is not None and self.natural_frequency_hz is not None
        frequency = self.natural_frequency_hz or 1.0
        mechanics = MechanicsParams(2.0 * math.pi * frequency, self.damping_ratio or 1.0, 0.0, 1.0)
        params = hysteresis_params(self.hysteresis.model_copy(update={"creep_fraction": 0.0}))
        intervals = np.zeros(pressure.size) if interval_s is None else np.ascontiguousarray(interval_s, dtype=float)
        at_rest = restarts(run_starts, pressure.size)
        return simulate_angle_deg(params, mechanics, pressure, intervals, at_rest, max_lag_step_s(frequency), lagged)

    def inverse(self, output_values, run_starts=None) -> np.ndarray:
        """Measured pressure (kPa, the sensor's zero error included) giving each angle quasi-statically."""
        params = hysteresis_params(self.hysteresis.model_copy(update={"creep_fraction": 0.0}))
        wanted = np.ascontiguousarray(output_values, dtype=float)
        return self.pressure_offset + _invert_bank(params, wanted, restarts(run_starts, wanted.size))


def fit_hysteresis(
    data: FitData,
    config: HysteresisFitConfig,
    mechanics: MechanicsConfig,
    on_evaluation: Callable[[], None] = lambda: None,
) -> HysteresisFit:
    """Fit by least squares on the fitted samples of `data` (module docstring). `on_evaluation` runs before
    every model evaluation (a progress bar; a Ctrl-C check, which must raise between compiled calls)."""
    from scipy.optimize import least_squares  # ~0.2 s to import: only when a fit runs

    problem = _Problem(data, config, mechanics)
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

    def __init__(self, data: FitData, config: HysteresisFitConfig, mechanics: MechanicsConfig):
        self.n = config.operators
        self.pressure = np.asarray(data.input_values, dtype=float)
        self.angle = np.asarray(data.output_values, dtype=float)
        self.fitted = data.fitted
        self.fitted_until = int(np.flatnonzero(self.fitted)[-1]) + 1
        self.target = self.angle[: self.fitted_until][self.fitted[: self.fitted_until]]
        block = math.ceil(self.target.size / MAX_RESIDUALS)
        self.block_starts = np.arange(0, self.target.size, block)
        self.block_sizes = np.diff(np.append(self.block_starts, self.target.size))
        self.lag = config.mechanical_lag if data.interval_s is not None else "none"
        self.restarts = restarts(data.run_starts, self.pressure.size)
        self.damping_ratio = mechanics.damping_ratio
        self.config_frequency_hz = mechanics.natural_frequency_hz
        self.interval_s = np.zeros(self.pressure.size) if data.interval_s is None else data.interval_s
        fastest = NATURAL_FREQUENCY_BOUNDS_HZ[1] if self.lag == "fit" else self.config_frequency_hz
        self.max_step_s = max_lag_step_s(fastest)

    def start_and_bounds(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        n = self.n
        pressure, angle = self.pressure[self.fitted], self.angle[self.fitted]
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
            self.restarts,
            self.max_step_s,
            self.lag != "none",
        )

    def result(self, x: np.ndarray, evaluations: int, message: str, warnings: list[str]) -> HysteresisFit:
        model = self.simulate(x)
        error = model - self.angle
        held_out = ~self.fitted
        by_segment = {int(segment): rms(error[held_out == segment]) for segment in np.unique(held_out)}
        return HysteresisFit(
            hysteresis=self.hysteresis(x),
            pressure_offset_kpa=float(x[2 * self.n + 3]),
            mechanical_lag=self.lag,
            natural_frequency_hz=self.natural_frequency_hz(x),
            damping_ratio=self.damping_ratio if self.lag != "none" else None,
            model_angle_deg=model,
            rmse_fitted_deg=rms(error[self.fitted]),
            rmse_held_out_deg=rms(error[held_out]) if held_out.any() else None,
            rmse_by_segment_deg=by_segment,
            evaluations=int(evaluations),
            message=str(message),
            warnings=warnings,
        )


def max_lag_step_s(natural_frequency_hz: float) -> float:
    """The longest integration step of the lag that keeps it accurate at this natural frequency."""
    return MAX_STEP_OMEGA / (2.0 * math.pi * natural_frequency_hz)


@njit(cache=True)
def simulate_angle_deg(hysteresis, mechanics, pressure_kpa, interval_s, restarts, max_step_s, lagged):
    """Angle at each sample for this pressure record.

    Each run (from each sample where `restarts` holds, the first always) starts in equilibrium at its
    first pressure, every operator centred on it and the lag at rest: at rest at 0 kPa
    after a backend's reset, which vents the actuator. Between samples k and k+1
    (`interval_s[k]` apart) the static angle of sample k drives the lag, in steps of at
    most `max_step_s`; a pause longer than the lag's settling time is integrated only
    over that time (the rest changes nothing), so the cost follows the samples, not the
    time span. Without the lag (`lagged` false) the angle is the static angle itself.
    """
    states = np.zeros(hysteresis.band_fractions.size)
    out = np.empty(pressure_kpa.size)
    angle = rate = 0.0
    omega = mechanics.natural_frequency_rad_s
    zeta = max(mechanics.damping_ratio, 1e-3)
    settle_s = SETTLED_DECAY_TIMES * max(1.0 / zeta, 2.0 * zeta) / omega
    for k in range(pressure_kpa.size):
        if restarts[k]:
            states[:] = max(pressure_kpa[k], 0.0)
            angle = output_map_deg(hysteresis, update_play_bank(hysteresis, states, pressure_kpa[k]))
            rate = 0.0
        static = output_map_deg(hysteresis, update_play_bank(hysteresis, states, pressure_kpa[k]))
        if not lagged:
            out[k] = static
            continue
        out[k] = angle
        span = min(interval_s[k], settle_s)
        steps = max(2, int(math.ceil(span / max_step_s)))
        h = span / steps
        for _ in range(steps):
            angle, rate = advance_mechanics(mechanics, angle, rate, static, pressure_kpa[k], h)
    return out


# Bisection steps per sample: the bracket shrinks to 2^-60 of its width, below double rounding.
BISECTION_STEPS = 60
# Angles are clipped this fraction below the static map's asymptote, gain S, which no pressure reaches.
ASYMPTOTE_MARGIN = 1e-6


@njit(cache=True)
def _invert_bank(params, wanted_deg, restarts):
    """Pressure (kPa, gauge at the actuator) per sample that makes the bank and map give `wanted_deg`."""
    n_ops = params.weights.size
    states = np.zeros(n_ops)
    trial = np.empty(n_ops)
    pressure = np.zeros(wanted_deg.size)
    reach = (1.0 - ASYMPTOTE_MARGIN) * params.angle_gain_deg_per_kpa * params.saturation_pressure_kpa
    for k in range(wanted_deg.size):
        if restarts[k]:
            states[:] = 0.0
        angle = min(max(wanted_deg[k], 0.0), reach)
        scale = params.saturation_pressure_kpa
        bank_target = -scale * math.log1p(-angle / (params.angle_gain_deg_per_kpa * scale))
        low, high = 0.0, max(1.0, 2.0 * bank_target)
        while _bank_after(params, states, trial, high) < bank_target:
            high *= 2.0
        if _bank_after(params, states, trial, low) >= bank_target:
            high = low  # at or past the target already at 0 kPa (the bank holds it): the least pressure
        for _ in range(BISECTION_STEPS):
            if high - low <= 0.0:
                break
            middle = 0.5 * (low + high)
            if _bank_after(params, states, trial, middle) < bank_target:
                low = middle
            else:
                high = middle
        pressure[k] = high
        update_play_bank(params, states, high)
    return pressure


@njit(cache=True)
def _bank_after(params, states, trial, pressure_kpa):
    trial[:] = states
    return update_play_bank(params, trial, pressure_kpa)
