"""Prandtl-Ishlinskii models: the classical one (a weighted sum of play operators, fitted by NNLS, inverted
analytically) and the generalised one (the classical operator between an input threshold and a saturating
envelope).

    y = offset + sum_{i=0}^{n-1} w_i F_{r_i}[u],   0 = r_0 < r_1 < ... < r_{n-1},  w_i >= 0

F_r is the play (backlash) operator of radius r, which keeps its output z inside
[u - r, u + r]: z(k) = min(u(k) + r, max(u(k) - r, z(k-1))) (Krasnosel'skii & Pokrovskii
1989; Krejci 1996), starting at z = u (at rest on its own input) at each index of
`run_starts`, as a backend starts a run vented and at rest (`play_matrix`). F_0 is the
identity, so w_0 is the slope of the initial loading curve. The radii come from the data
(`data_radii`: a fine grid's weights merged, so that a record made by one play of radius
r gives back r; docs/identify-csv-units.md) or are spread evenly (`even_radii`).
The output is linear in the weights: they are found by non-negative least squares,
a global optimum with no start value (Kuhnen & Janocha 2001, "Inverse feedforward
controller for complex hysteretic nonlinearities in smart-material systems", Control
and Intelligent Systems 29(3); Krejci & Kuhnen 2001, "Inverse control of systems with
hysteresis and creep", IEE Proc. Control Theory Appl. 148(3)). w_0 is kept above 1 % of
the record's mean slope, which keeps the model strictly increasing and so invertible.

The inverse of a PI operator with w_0 > 0 is again a PI operator (Krejci & Kuhnen 2001;
Al Janaideh & Krejci 2013, IEEE/ASME Trans. Mechatronics 18(5)), with

    r'_j = sum_{i<=j} w_i (r_j - r_i),   w'_0 = 1 / w_0,
    w'_j = -w_j / ((w_0 + ... + w_j)(w_0 + ... + w_{j-1})),

applied to y - offset: `inverse` is exact (up to rounding) for outputs the model reaches.

The generalised model (`GeneralisedPIModel`):

    s = max(u - threshold, 0)                       input dead band (actuation threshold)
    v = sum_i w_i F_{r_i}[s]                        classical PI operator on s, w_i >= 0,
                                                    radii spread over the range of s
    y = offset + saturation (1 - exp(-v / saturation))   saturating output envelope

This is the modified PI structure of Kuhnen (2003), "Modeling, identification and
compensation of complex hysteretic nonlinearities: a modified Prandtl-Ishlinskii
approach", European Journal of Control 9(4): a PI hysteresis operator cascaded with
memory-free shaping operators, there a superposition of dead-zone operators. Here the
shaping is one input dead band (shape-memory alloys and pneumatic muscles do not move
before an actuation threshold) and one saturating output envelope (their stroke levels
off), in the spirit of the envelope functions of the generalised play operator of
Al Janaideh, Rakheja & Su (2009), "A generalized Prandtl-Ishlinskii model for
characterizing the hysteresis and saturation nonlinearities of smart actuators", Smart
Materials and Structures 18(4), 045001, and (2011) IEEE/ASME Trans. Mechatronics 16(4).

Every stage is invertible: the envelope analytically (v = -S ln(1 - (y - offset)/S),
outputs at or beyond the envelope's asymptote clipped just below it), the PI operator
by its analytic inverse (`inverse_operator`), and the dead band by
u = threshold + s (the band's edge for s = 0: the least input that moves the actuator).

Fit: output-error least squares (scipy's trust-region reflective method, the Jacobian
analytic but for a forward difference in the threshold) over the threshold,
ln(saturation), the offset and the weights (bounded >= 0, w_0 > 0), started from the best
of a few thresholds across the lower input range, each with its NNLS weights.
"""

import math
from dataclasses import dataclass

import numpy as np

from pneubend_cli.config.identify import PlayRadiiConfig
from pneubend_cli.core.compiled import njit
from pneubend_cli.core.errors import InputError
from pneubend_cli.identification.models.base import (
    FitData,
    Fitted,
    HysteresisModel,
    bound_warnings,
    conditioning_warning,
    nonnegative_least_squares,
    optimiser_warnings,
    restarts,
)

# The fine grid that data placement fits first, and how many of its neighbours make one radius.
FINE_RADII = 120
MERGED_NEIGHBOURS = 3
# An even grid at a given spacing has at most this many radii.
MAX_EVEN_RADII = 60
# Weights below this fraction of the fine fit's total are rounding, not plays.
NEGLIGIBLE_WEIGHT_FRACTION = 1e-3
# The initial-loading slope w_0 is kept at least this fraction of the record's mean slope.
MIN_SLOPE_FRACTION = 0.01
# The generalised model's plays, evenly spread over the range of its dead-banded input.
GPI_PLAYS = 8
# Thresholds tried for the start, as fractions of the fitted input's range above its minimum.
START_THRESHOLDS = (0.0, 0.1, 0.2, 0.3, 0.4)
MAX_THRESHOLD_FRACTION = 0.6
# The offset (output at rest) is sought from this fraction of the output's range below its
# minimum (a record that never rests from its virgin state stays above it) to this much above.
OFFSET_BELOW, OFFSET_ABOVE = 0.5, 0.05
# Saturations tried for the start, as multiples of the fitted output's range.
START_SATURATIONS = (0.6, 1.0, 2.0, 10.0)
# Outputs asked of the inverse are kept this fraction of the saturation below the asymptote.
ASYMPTOTE_MARGIN = 1e-3
MAX_EVALUATIONS = 400


@dataclass(eq=False)
class PrandtlIshlinskiiModel(HysteresisModel):
    family = "pi"
    description = "classical Prandtl-Ishlinskii: weighted play operators (NNLS), analytic inverse"
    has_inverse = True
    radii: np.ndarray
    weights: np.ndarray
    offset: float

    def __post_init__(self) -> None:
        self.radii, self.weights = np.asarray(self.radii, dtype=float), np.asarray(self.weights, dtype=float)
        self.offset = float(self.offset)
        if self.radii.size != self.weights.size or self.radii.size == 0:
            raise ValueError("radii and weights must be non-empty and of one length")
        if self.radii[0] != 0 or np.any(np.diff(self.radii) <= 0) or np.any(self.weights < 0):
            raise ValueError("radii must start at 0 and increase; weights must be >= 0")

    @classmethod
    def fit(cls, data: FitData, radii_config: PlayRadiiConfig | None = None) -> Fitted:
        settings = radii_config or PlayRadiiConfig()
        u = data.input_values
        if settings.placement == "even":
            radii = even_radii(u[data.fitted], settings.count, settings.spacing_input_units)
        else:
            radii = data_radii(data, settings.count)
        columns = play_matrix(u, radii, restarts(data.run_starts, u.size))
        weights, offset, condition = fit_weights(columns, u, data.output_values, data.fitted)
        return Fitted(cls(radii, weights, offset), conditioning_warning(cls.family, condition), 1)

    def simulate(self, input_values, run_starts=None, interval_s=None) -> np.ndarray:
        u = np.ascontiguousarray(input_values, dtype=float)
        return self.offset + play_matrix(u, self.radii, restarts(run_starts, u.size)) @ self.weights

    def inverse(self, output_values, run_starts=None) -> np.ndarray:
        radii, weights = inverse_operator(self.radii, self.weights)
        y = np.ascontiguousarray(output_values, dtype=float) - self.offset
        return play_matrix(y, radii, restarts(run_starts, y.size)) @ weights


def data_radii(data: FitData, count: int) -> np.ndarray:
    """0 and at most `count` - 1 radii from the record: NNLS on a fine grid of FINE_RADII radii up to half the
    input's range (a wider play never moves), each group of at most MERGED_NEIGHBOURS neighbouring radii that took
    weight merged into one at their weight-averaged value (a play between two grid radii is fitted by the two), the
    heaviest kept."""
    u = data.input_values
    half_span = float(np.ptp(u[data.fitted])) / 2.0
    grid = np.linspace(0.0, half_span if half_span > 0 else 1.0, FINE_RADII + 1)
    weights, _offset, _condition = fit_weights(play_matrix(u, grid, restarts(data.run_starts, u.size)), u,
                                               data.output_values, data.fitted)  # fmt: skip
    weighty = weights[1:] > NEGLIGIBLE_WEIGHT_FRACTION * weights.sum()
    groups: list[list[int]] = []
    for i in np.flatnonzero(weighty) + 1:
        if groups and i == groups[-1][-1] + 1 and len(groups[-1]) < MERGED_NEIGHBOURS:
            groups[-1].append(i)
        else:
            groups.append([i])
    merged = [(float(np.sum(weights[g])), float(np.average(grid[g], weights=weights[g]))) for g in groups]
    heaviest = sorted(merged, reverse=True)[: count - 1]
    return np.array([0.0, *sorted(radius for _weight, radius in heaviest)])


def even_radii(input_values: np.ndarray, count: int, spacing: float | None = None) -> np.ndarray:
    """`count` radii 0, s, 2 s, ... with s = range / count; or, at a given spacing, every such radius below the
    range (at most MAX_EVEN_RADII)."""
    if spacing is None:
        return fitted_radii(input_values, count)
    radii = np.arange(0.0, max(float(np.ptp(input_values)), spacing), spacing)
    if radii.size > MAX_EVEN_RADII:
        raise InputError(
            f"identify.fit.pi_radii.spacing_input_units={spacing:g} makes {radii.size} radii over the input's range "
            f"{float(np.ptp(input_values)):g}; at most {MAX_EVEN_RADII} (a wider spacing)"
        )
    return radii


def fitted_radii(input_values: np.ndarray, plays: int) -> np.ndarray:
    span = float(np.ptp(input_values)) if input_values.size else 0.0
    return np.arange(plays) * (span if span > 0 else 1.0) / plays


def fit_weights(
    columns: np.ndarray, input_values: np.ndarray, output_values: np.ndarray, fitted: np.ndarray
) -> tuple[np.ndarray, float, float]:
    """NNLS weights (w_0 >= MIN_SLOPE_FRACTION of the mean slope) and a free offset; the condition number."""
    u, y = input_values[fitted], output_values[fitted]
    slope = float(np.ptp(y)) / max(float(np.ptp(u)), 1e-12)
    floor = MIN_SLOPE_FRACTION * slope
    target = y - floor * columns[fitted, 0]
    solution, condition = nonnegative_least_squares(np.hstack([columns[fitted], np.ones((u.size, 1))]), target, free=1)
    weights = solution[:-1].copy()
    weights[0] += floor
    return weights, float(solution[-1]), condition


def inverse_operator(radii: np.ndarray, weights: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Radii and weights of the inverse PI operator (see the module docstring)."""
    if weights[0] <= 0:
        raise ValueError("a Prandtl-Ishlinskii operator has an inverse only if w_0 > 0")
    cumulative = np.cumsum(weights)
    inverse_radii = np.array([np.sum(weights[: j + 1] * (radii[j] - radii[: j + 1])) for j in range(radii.size)])
    inverse_weights = np.empty_like(weights)
    inverse_weights[0] = 1.0 / weights[0]
    inverse_weights[1:] = -weights[1:] / (cumulative[1:] * cumulative[:-1])
    return inverse_radii, inverse_weights


@njit(cache=True)
def play_matrix(input_values, radii, restarts):
    """Output of each play operator (columns) at each sample (rows)."""
    samples, count = input_values.size, radii.size
    out = np.empty((samples, count))
    states = np.empty(count)
    for k in range(samples):
        u = input_values[k]
        if restarts[k]:
            states[:] = u
        for i in range(count):
            states[i] = min(u + radii[i], max(u - radii[i], states[i]))
            out[k, i] = states[i]
    return out


@dataclass(eq=False)
class GeneralisedPIModel(HysteresisModel):
    family = "gpi"
    description = "generalised Prandtl-Ishlinskii: input dead band, PI plays, saturating envelope; analytic inverse"
    has_inverse = True
    threshold: float
    radii: np.ndarray
    weights: np.ndarray
    saturation: float
    offset: float

    def __post_init__(self) -> None:
        self.radii, self.weights = np.asarray(self.radii, dtype=float), np.asarray(self.weights, dtype=float)
        self.threshold, self.saturation, self.offset = float(self.threshold), float(self.saturation), float(self.offset)
        if not self.saturation > 0:
            raise ValueError("saturation must be positive")
        if self.radii.size != self.weights.size or np.any(self.weights < 0):
            raise ValueError("radii and weights must be of one length, weights >= 0")

    @classmethod
    def fit(cls, data: FitData, plays: int = GPI_PLAYS) -> Fitted:
        from scipy.optimize import least_squares  # ~0.2 s to import: only when a fit runs

        u, y, fitted = data.input_values, data.output_values, data.fitted
        at_rest = restarts(data.run_starts, u.size)
        low, span = float(u[fitted].min()), max(float(np.ptp(u[fitted])), 1e-12)
        y_span = max(float(np.ptp(y[fitted])), 1e-12)

        def radii(threshold: float) -> np.ndarray:
            return fitted_radii(np.maximum(u[fitted] - threshold, 0.0), plays)

        def columns(threshold: float) -> np.ndarray:
            return play_matrix(np.maximum(u - threshold, 0.0), radii(threshold), at_rest)

        def start_for(fraction: float, saturation_multiple: float):
            """NNLS weights for the envelope's inverse of the output (offset at the output's minimum)."""
            threshold, saturation = low + fraction * span, saturation_multiple * y_span
            plays_at = columns(threshold)
            above = np.clip(y - float(y[fitted].min()), 0.0, (1.0 - ASYMPTOTE_MARGIN) * saturation)
            v = -saturation * np.log1p(-above / saturation)
            weights, offset, _ = fit_weights(plays_at, u, v, fitted)
            error = float(y[fitted].min()) + envelope(plays_at[fitted] @ weights + offset, saturation) - y[fitted]
            return float(np.mean(error**2)), threshold, saturation, weights, float(y[fitted].min())

        _, threshold, saturation, weights, offset = min(
            (start_for(f, m) for f in START_THRESHOLDS for m in START_SATURATIONS), key=lambda start: start[0]
        )
        x0 = np.concatenate([[threshold, math.log(saturation), offset], weights])
        min_slope = MIN_SLOPE_FRACTION * y_span / span  # keeps w_0 > 0: the model stays invertible
        # The output never falls below the offset (v >= 0): it is the output at rest, near the minimum.
        rest = float(y[fitted].min())
        rest_low, rest_high = rest - OFFSET_BELOW * y_span, rest + OFFSET_ABOVE * y_span
        lower = np.concatenate([[low - 0.1 * span, math.log(0.3 * y_span), rest_low, min_slope], np.zeros(plays - 1)])
        upper = np.concatenate(
            [[low + MAX_THRESHOLD_FRACTION * span, math.log(1e3 * y_span), rest_high], np.full(plays, np.inf)]
        )
        x0 = np.clip(x0, lower, upper)
        target = y[fitted]

        def residuals(x: np.ndarray) -> np.ndarray:
            v = columns(x[0])[fitted] @ x[3:]
            return x[2] + envelope(v, math.exp(x[1])) - target

        def jacobian(x: np.ndarray) -> np.ndarray:
            """Analytic in ln(saturation), offset and weights; a forward difference in the threshold. The whole
            Jacobian by forward differences took 7.9 s against 3.4 s for a 14,001-sample fit, to the same model."""
            plays_at = columns(x[0])[fitted]
            v, saturation = plays_at @ x[3:], math.exp(x[1])
            decay = np.exp(-v / saturation)
            step = 1e-6 * span
            shifted = x.copy()
            shifted[0] += step
            by_threshold = (residuals(shifted) - (x[2] + envelope(v, saturation) - target)) / step
            by_ln_saturation = saturation * (1.0 - decay) - v * decay
            return np.column_stack([by_threshold, by_ln_saturation, np.ones_like(v), decay[:, None] * plays_at])

        solution = least_squares(
            residuals, x0, jac=jacobian, bounds=(lower, upper), x_scale="jac", max_nfev=MAX_EVALUATIONS, method="trf"
        )
        x = solution.x
        model = cls(x[0], radii(x[0]), x[3:], math.exp(x[1]), x[2])
        notes = optimiser_warnings(cls.family, solution) + bound_warnings(
            cls.family, ["threshold", "ln(saturation)", "offset"], x[:3], lower[:3], upper[:3]
        )
        return Fitted(model, notes, int(solution.nfev))

    def simulate(self, input_values, run_starts=None, interval_s=None) -> np.ndarray:
        shaped = np.maximum(np.asarray(input_values, dtype=float) - self.threshold, 0.0)
        v = play_matrix(shaped, self.radii, restarts(run_starts, shaped.size)) @ self.weights
        return self.offset + envelope(v, self.saturation)

    def inverse(self, output_values, run_starts=None) -> np.ndarray:
        reach = (1.0 - ASYMPTOTE_MARGIN) * self.saturation
        above = np.clip(np.asarray(output_values, dtype=float) - self.offset, 0.0, reach)
        v = -self.saturation * np.log1p(-above / self.saturation)
        radii, weights = inverse_operator(self.radii, self.weights)
        shaped = play_matrix(np.ascontiguousarray(v), radii, restarts(run_starts, v.size)) @ weights
        return self.threshold + np.maximum(shaped, 0.0)


def envelope(v: np.ndarray, saturation: float) -> np.ndarray:
    return saturation * -np.expm1(-v / saturation)
