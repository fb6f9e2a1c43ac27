"""Classical Prandtl-Ishlinskii model: a weighted sum of play operators, fitted by NNLS, inverted analytically.

    y = offset + sum_{i=0}^{n-1} w_i F_{r_i}[u],   0 = r_0 < r_1 < ... < r_{n-1},  w_i >= 0

F_r is the play operator of radius r (`operators.play_matrix`); F_0 is the identity, so
w_0 is the slope of the initial loading curve. The radii come from the data
(`identify.fit.pi_radii`, placement `data`): NNLS on a fine grid of FINE_RADII radii from
0 to half the fitted input's range (a wider play never moves), then each group of at
most MERGED_NEIGHBOURS neighbouring grid radii that took weight becomes one radius at
their weight-averaged value (a play between two grid radii is fitted by the two), and
the heaviest `count` - 1 of those, with 0, are fitted again. A record made by one play
of radius r so gives back r, not weights on the nearest points of a fixed grid. Or they
are spread evenly (placement `even`: r_i = i span / count, or a given spacing).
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
"""

import numpy as np

from pneubend_cli.config.identify import PlayRadiiConfig
from pneubend_cli.core.errors import InputError
from pneubend_cli.identification.diagnostics import conditioning_warning
from pneubend_cli.identification.models.base import (
    FitData,
    Fitted,
    HysteresisModel,
    nonnegative_least_squares,
    starts,
)
from pneubend_cli.identification.models.operators import play_matrix

DEFAULT_PLAYS = 10
# The fine grid that data placement fits first, and how many of its neighbours make one radius.
FINE_RADII = 120
MERGED_NEIGHBOURS = 3
# An even grid at a given spacing has at most this many radii.
MAX_EVEN_RADII = 60
# Weights below this fraction of the fine fit's total are rounding, not plays.
NEGLIGIBLE_WEIGHT_FRACTION = 1e-3
# The initial-loading slope w_0 is kept at least this fraction of the record's mean slope.
MIN_SLOPE_FRACTION = 0.01


class PrandtlIshlinskiiModel(HysteresisModel):
    family = "pi"
    description = "classical Prandtl-Ishlinskii: weighted play operators (NNLS), analytic inverse"
    has_inverse = True

    def __init__(self, radii: np.ndarray, weights: np.ndarray, offset: float):
        self.radii = np.asarray(radii, dtype=float)
        self.weights = np.asarray(weights, dtype=float)
        self.offset = float(offset)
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
        columns = play_matrix(u, radii, starts(data.run_starts))
        weights, offset, condition = fit_weights(columns, u, data.output_values, data.fitted)
        return Fitted(cls(radii, weights, offset), conditioning_warning(cls.family, condition), 1)

    def parameters(self) -> dict:
        return {"radii": self.radii.tolist(), "weights": self.weights.tolist(), "offset": self.offset}

    @classmethod
    def from_parameters(cls, parameters: dict) -> "PrandtlIshlinskiiModel":
        return cls(parameters["radii"], parameters["weights"], parameters["offset"])

    def simulate(self, input_values, run_starts=None, interval_s=None) -> np.ndarray:
        u = np.ascontiguousarray(input_values, dtype=float)
        return self.offset + play_matrix(u, self.radii, starts(run_starts)) @ self.weights

    def inverse(self, output_values, run_starts=None) -> np.ndarray:
        radii, weights = inverse_operator(self.radii, self.weights)
        y = np.ascontiguousarray(output_values, dtype=float) - self.offset
        return play_matrix(y, radii, starts(run_starts)) @ weights


def data_radii(data: FitData, count: int) -> np.ndarray:
    """Radii from the record (module docstring): 0 and at most `count` - 1 merged groups of a fine grid's."""
    u = data.input_values
    half_span = float(np.ptp(u[data.fitted])) / 2.0
    grid = np.linspace(0.0, half_span if half_span > 0 else 1.0, FINE_RADII + 1)
    weights, _offset, _condition = fit_weights(play_matrix(u, grid, starts(data.run_starts)), u,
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
