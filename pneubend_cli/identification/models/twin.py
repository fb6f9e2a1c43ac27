"""The twin's own family (pressure-widening play bank, static map, mechanical lag), as a model.

Fitted by `identification.fit` (nonlinear least squares); the only family whose fit
becomes a `plant:` fragment (plant_fit.yaml) that `run --plant` puts into the twin. Its
formulation is documented in `plant.hysteresis` (a generalised Prandtl-Ishlinskii play
bank whose bands widen with pressure) and `plant.mechanics`.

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

import numpy as np

from pneubend_cli.config.identify import HysteresisFitConfig
from pneubend_cli.config.plant import HysteresisConfig, MechanicsConfig
from pneubend_cli.core.compiled import njit
from pneubend_cli.identification.fit import HysteresisFit, fit_hysteresis
from pneubend_cli.identification.model import max_lag_step_s, simulate_angle_deg
from pneubend_cli.identification.models.base import FitData, Fitted, HysteresisModel, starts
from pneubend_cli.identification.record import IdentificationRecord
from pneubend_cli.plant.hysteresis import hysteresis_params, update_play_bank
from pneubend_cli.plant.mechanics import MechanicsParams


class TwinModel(HysteresisModel):
    family = "twin"
    description = "the twin's family: pressure-widening play bank, static map, second-order lag (least squares)"
    has_inverse = True

    def __init__(
        self,
        hysteresis: HysteresisConfig,
        pressure_offset: float,
        natural_frequency_hz: float | None,
        damping_ratio: float | None,
        fit: HysteresisFit | None = None,
    ):
        self.hysteresis = hysteresis
        self.pressure_offset = float(pressure_offset)
        self.natural_frequency_hz, self.damping_ratio = natural_frequency_hz, damping_ratio
        self.fit_result = fit  # the full fit, for plant_fit.yaml and fit.json; None when loaded from a file

    @classmethod
    def fit(
        cls,
        data: FitData,
        config: HysteresisFitConfig | None = None,
        mechanics: MechanicsConfig | None = None,
        smoothing_samples: int = 1,
        on_evaluation: Callable[[], None] = lambda: None,
    ) -> Fitted:
        time_s = None if data.interval_s is None else np.concatenate([[0.0], np.cumsum(data.interval_s[:-1])])
        record = IdentificationRecord(
            time_s, data.input_values, data.output_values, None, (~data.fitted).astype(int), starts(data.run_starts)
        )
        result = fit_hysteresis(
            record, config or HysteresisFitConfig(), mechanics or MechanicsConfig(), on_evaluation, smoothing_samples
        )
        model = cls(
            result.hysteresis, result.pressure_offset_kpa, result.natural_frequency_hz, result.damping_ratio, result
        )
        return Fitted(model, result.warnings, result.evaluations)

    def parameters(self) -> dict:
        return {
            "hysteresis": self.hysteresis.model_dump(),
            "pressure_offset": self.pressure_offset,
            "natural_frequency_hz": self.natural_frequency_hz,
            "damping_ratio": self.damping_ratio,
        }

    @classmethod
    def from_parameters(cls, parameters: dict) -> "TwinModel":
        for name in ("natural_frequency_hz", "damping_ratio"):  # the lag's second-order mechanics, if fitted
            if parameters.get(name) is not None and not parameters[name] > 0:
                raise ValueError(f"{name} must be above 0 (got {parameters[name]!r})")
        return cls(
            HysteresisConfig.model_validate(parameters["hysteresis"]),
            parameters["pressure_offset"],
            parameters.get("natural_frequency_hz"),
            parameters.get("damping_ratio"),
        )

    def simulate(self, input_values, run_starts=None, interval_s=None) -> np.ndarray:
        pressure = np.ascontiguousarray(input_values, dtype=float) - self.pressure_offset
        lagged = interval_s is not None and self.natural_frequency_hz is not None
        frequency = self.natural_frequency_hz or 1.0
        mechanics = MechanicsParams(2.0 * math.pi * frequency, self.damping_ratio or 1.0, 0.0, 1.0)
        params = hysteresis_params(self.hysteresis.model_copy(update={"creep_fraction": 0.0}))
        intervals = np.zeros(pressure.size) if interval_s is None else np.ascontiguousarray(interval_s, dtype=float)
        return simulate_angle_deg(
            params, mechanics, pressure, intervals, starts(run_starts), max_lag_step_s(frequency), lagged
        )

    def inverse(self, output_values, run_starts=None) -> np.ndarray:
        """Measured pressure (kPa, the sensor's zero error included) giving each angle quasi-statically."""
        params = hysteresis_params(self.hysteresis.model_copy(update={"creep_fraction": 0.0}))
        wanted = np.ascontiguousarray(output_values, dtype=float)
        return self.pressure_offset + _invert_bank(params, wanted, starts(run_starts))


# Bisection steps per sample: the bracket shrinks to 2^-60 of its width, below double rounding.
BISECTION_STEPS = 60
# Angles are clipped this fraction below the static map's asymptote, gain S, which no pressure reaches.
ASYMPTOTE_MARGIN = 1e-6


@njit(cache=True)
def _invert_bank(params, wanted_deg, run_starts):
    """Pressure (kPa, gauge at the actuator) per sample that makes the bank and map give `wanted_deg`."""
    n_ops = params.weights.size
    states = np.zeros(n_ops)
    trial = np.empty(n_ops)
    pressure = np.zeros(wanted_deg.size)
    reach = (1.0 - ASYMPTOTE_MARGIN) * params.angle_gain_deg_per_kpa * params.saturation_pressure_kpa
    next_start = 0
    for k in range(wanted_deg.size):
        if next_start < run_starts.size and k == run_starts[next_start]:
            states[:] = 0.0
            next_start += 1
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
