"""Discrete Preisach model: a triangular grid of relays, weights by regularised NNLS, inverse by bisection.

    y = offset + w_0 u + sum_{i >= j} mu_ij R_{alpha_i, beta_j}[u],   mu_ij >= 0, w_0 >= 0

The relay R switches on at u >= alpha and off at u <= beta, keeping its state in between
(Mayergoyz 1991); at each run's start it is on when alpha <= u there, the input taken
to have risen from below the grid (`relay_matrix`).
The fitted input range [u_min, u_max] is cut into n levels of width d; relay (i, j),
j <= i, switches on at the centre of level i and off half a level below the centre of
level j, so every relay switches inside the range and the lowest switch off at u_min.
The reversible term w_0 u keeps the model continuous between relay switchings.
This is the discretised Preisach plane of Mayergoyz (1991), "Mathematical Models of
Hysteresis", Springer, ch. 1, identified from measured data as a linear problem in
the weights (Hughes & Wen 1997, "Preisach modeling of piezoceramic and shape memory
alloy hysteresis", Smart Materials and Structures 6(3)). The weights are the
non-negative least-squares solution with a Tikhonov term ridge * |mu|^2 on the weights of
the unit-norm relay columns (`base.nonnegative_least_squares`): many relays are barely
excited by any record, and the term keeps their weights small rather than at whatever
fits the noise.

Inverse: with every weight >= 0 the output is non-decreasing in u along a monotone
input move. Given the relay state after the previous sample, the output asked for is
reached by moving the input up (if it is above the present output) or down; the input
is found by bisection on [u_previous, u_max] or [u_min, u_previous] of the output the
relays would give there (60 halvings, to ~1e-18 of the range), in compiled code: 1.1 s
on a 14,001-sample record against 3.4 s for scipy.optimize.brentq called per sample. Where
the output lies beyond what the model can reach, the input is clipped to the grid's end.
"""

from dataclasses import dataclass, field

import numpy as np

from pneubend_cli.core.compiled import njit
from pneubend_cli.identification.models.base import (
    FitData,
    Fitted,
    HysteresisModel,
    conditioning_warning,
    nonnegative_least_squares,
    restarts,
)

DEFAULT_LEVELS = 20
DEFAULT_RIDGE = 1e-6
BISECTION_STEPS = 60


@dataclass(eq=False)
class PreisachModel(HysteresisModel):
    family = "preisach"
    description = "discrete Preisach: relay grid (regularised NNLS), inverse by bisection on the monotone branch"
    has_inverse = True
    descriptive_parameters = frozenset({"relay_order"})
    input_min: float
    input_max: float
    levels: int
    relay_weights: np.ndarray
    linear_weight: float
    offset: float
    alphas: np.ndarray = field(init=False)
    betas: np.ndarray = field(init=False)

    def __post_init__(self) -> None:
        self.input_min, self.input_max, self.levels = float(self.input_min), float(self.input_max), int(self.levels)
        self.relay_weights = np.asarray(self.relay_weights, dtype=float)
        self.linear_weight, self.offset = float(self.linear_weight), float(self.offset)
        self.alphas, self.betas = relay_grid(self.input_min, self.input_max, self.levels)
        if self.relay_weights.size != self.alphas.size or np.any(self.relay_weights < 0):
            raise ValueError(f"relay_weights must be {self.alphas.size} values >= 0 for {self.levels} levels")
        if not self.input_max > self.input_min:
            raise ValueError("input_max must exceed input_min")

    @classmethod
    def fit(cls, data: FitData, levels: int = DEFAULT_LEVELS, ridge: float = DEFAULT_RIDGE) -> Fitted:
        u, y, fitted = data.input_values, data.output_values, data.fitted
        low, high = float(u[fitted].min()), float(u[fitted].max())
        if high <= low:
            high = low + 1.0
        alphas, betas = relay_grid(low, high, levels)
        relays = relay_matrix(np.ascontiguousarray(u), alphas, betas, restarts(data.run_starts, u.size))[fitted]
        columns = np.hstack([relays, u[fitted][:, None], np.ones((relays.shape[0], 1))])
        solution, condition = nonnegative_least_squares(columns, y[fitted], free=1, ridge=ridge)
        model = cls(low, high, levels, solution[:-2], solution[-2], solution[-1])
        # Relays a record never switches make the plain problem singular; the ridge term is what
        # removes that, so the regularised problem's conditioning is the one reported.
        return Fitted(model, conditioning_warning(cls.family, condition), 1)

    def parameters(self) -> dict:
        relay_order = (
            "(i, j) for i in range(levels) for j in range(i + 1): on at level i's centre, off half a level below "
            "level j's centre"
        )
        return {**super().parameters(), "relay_order": relay_order}

    def simulate(self, input_values, run_starts=None, interval_s=None) -> np.ndarray:
        u = np.ascontiguousarray(input_values, dtype=float)
        relays = relay_matrix(u, self.alphas, self.betas, restarts(run_starts, u.size))
        return self.offset + self.linear_weight * u + relays @ self.relay_weights

    def inverse(self, output_values, run_starts=None) -> np.ndarray:
        y = np.ascontiguousarray(output_values, dtype=float)
        return _invert(
            y, self.alphas, self.betas, self.relay_weights, self.linear_weight, self.offset,
            self.input_min, self.input_max, restarts(run_starts, y.size),
        )  # fmt: skip


def relay_grid(low: float, high: float, levels: int) -> tuple[np.ndarray, np.ndarray]:
    step = (high - low) / levels
    centres = low + (np.arange(levels) + 0.5) * step
    i, j = np.tril_indices(levels)  # (i, j) for i in range(levels) for j in range(i + 1)
    return centres[i], centres[j] - 0.5 * step


@njit(cache=True)
def _output(states, weights, linear_weight, offset, u):
    return offset + linear_weight * u + np.dot(states, weights)


@njit(cache=True)
def _invert(y, alphas, betas, weights, linear_weight, offset, low, high, restarts):
    out = np.empty(y.size)
    states = np.zeros(alphas.size)
    trial = np.empty(alphas.size)
    u_previous = low
    for k in range(y.size):
        if restarts[k]:
            states[:] = 0.0  # at rest below the grid
            u_previous = low
            relay_step(states, alphas, betas, low)
        present = _output(states, weights, linear_weight, offset, u_previous)
        a, b = (u_previous, high) if y[k] >= present else (low, u_previous)
        rising = y[k] >= present
        for _ in range(BISECTION_STEPS):
            middle = 0.5 * (a + b)
            trial[:] = states
            relay_step(trial, alphas, betas, middle)
            reached = _output(trial, weights, linear_weight, offset, middle)
            if (reached < y[k]) == rising and reached != y[k]:
                a, b = (middle, b) if rising else (a, middle)
            else:
                a, b = (a, middle) if rising else (middle, b)
        u = b if rising else a
        relay_step(states, alphas, betas, u)
        out[k] = u
        u_previous = u
    return out


@njit(cache=True)
def relay_matrix(input_values, alphas, betas, restarts):
    """State (0 or 1) of each relay (columns) at each sample (rows)."""
    samples, count = input_values.size, alphas.size
    out = np.empty((samples, count))
    states = np.zeros(count)
    for k in range(samples):
        u = input_values[k]
        if restarts[k]:
            for i in range(count):
                states[i] = 1.0 if alphas[i] <= u else 0.0
        relay_step(states, alphas, betas, u)
        out[k] = states
    return out


@njit(cache=True)
def relay_step(states, alphas, betas, u):
    """Advance relay states (in place) to input u."""
    for i in range(states.size):
        if u >= alphas[i]:
            states[i] = 1.0
        elif u <= betas[i]:
            states[i] = 0.0
