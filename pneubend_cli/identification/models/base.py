"""The interface every hysteresis model family shares, the linear-in-weights solver several use, and the
fits' diagnostics stated as warnings (parameters at bounds, early stops, ill-conditioning).

A model maps a recorded input to an output (`simulate`); its parameters, a plain dict,
are all a controller needs from the model file; a family with an inverse gives the input
for a desired output (`inverse`), for inverse-hysteresis feedforward.
"""

from abc import ABC, abstractmethod
from dataclasses import dataclass, fields
from typing import Any, ClassVar, NamedTuple

import numpy as np
from pydantic import BaseModel

# Added to the Gram matrix's diagonal, relative to its mean: far below any ridge, enough for Cholesky.
GRAM_JITTER = 1e-13
# A linear-in-weights problem whose scaled columns have a condition number above this is
# reported as ill-conditioned (weights then trade off against each other freely).
ILL_CONDITIONED = 1e10


class FitData(NamedTuple):
    """What a family is fitted to: the whole record, and which of its samples count."""

    input_values: np.ndarray
    output_values: np.ndarray
    fitted: np.ndarray  # bool per sample: the residuals of these samples are minimised
    run_starts: np.ndarray  # int64: samples where the actuator restarts at rest (the first is 0)
    interval_s: np.ndarray | None  # time from each sample to the next; None: samples only (no dynamics)


class Fitted(NamedTuple):
    model: "HysteresisModel"
    warnings: list[str]  # each a sentence: a parameter at a bound, an early stop, ill-conditioning
    evaluations: int  # model evaluations the fit took (1 for a linear solve)


@dataclass(eq=False)
class HysteresisModel(ABC):
    """A family's model; its parameters are its dataclass fields taken as arguments."""

    family: ClassVar[str]
    description: ClassVar[str]
    has_inverse: ClassVar[bool] = False
    # Parameters that describe rather than set (text in the model file, e.g. how relays are ordered).
    descriptive_parameters: ClassVar[frozenset[str]] = frozenset()

    @classmethod
    @abstractmethod
    def fit(cls, data: FitData) -> Fitted: ...

    def parameters(self) -> dict:
        """JSON-ready numbers that `from_parameters` turns back into the same model."""
        return {f.name: _json_ready(getattr(self, f.name)) for f in fields(self) if f.init}

    @classmethod
    def from_parameters(cls, parameters: dict) -> "HysteresisModel":
        return cls(**{name: value for name, value in parameters.items() if name not in cls.descriptive_parameters})

    @abstractmethod
    def simulate(
        self, input_values: np.ndarray, run_starts: np.ndarray | None = None, interval_s: np.ndarray | None = None
    ) -> np.ndarray:
        """The model's output at every sample of `input_values`, each run starting at rest."""

    def inverse(self, output_values: np.ndarray, run_starts: np.ndarray | None = None) -> np.ndarray:
        """The input that makes the model produce `output_values` (clipped to what it can reach)."""
        raise NotImplementedError(f"the {self.family} family has no inverse")


def _json_ready(value: Any) -> Any:
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, BaseModel):
        return value.model_dump()
    return value


def restarts(run_starts: np.ndarray | None, samples: int) -> np.ndarray:
    """True at the first sample and at each of `run_starts`: where the actuator starts a run at rest."""
    mask = np.zeros(samples, dtype=np.bool_)
    mask[:1] = True
    if run_starts is not None:
        mask[np.asarray(run_starts, dtype=np.int64)] = True
    return mask


def nonnegative_least_squares(
    columns: np.ndarray, target: np.ndarray, free: int = 0, ridge: float = 0.0
) -> tuple[np.ndarray, float]:
    """Weights minimising |columns w - target|^2 + ridge * |w_constrained|^2 (columns scaled to unit
    norm), w >= 0 except the last `free` weights (an offset, say); and the condition number.

    A free weight is the difference of two non-negative ones. The tall problem is reduced to
    a square one with the same minimiser: with the Gram matrix G = A^T A = R^T R (Cholesky),
    |A w - b|^2 = |R w - R^-T A^T b|^2 + const, so the active-set solver (Lawson & Hanson
    1974, Solving Least Squares Problems, ch. 23) works on R whatever the record's length,
    and forming G is one matrix product. G gets GRAM_JITTER of its mean diagonal added, so
    columns a record never excites (zero, or equal to others) do not stop the factorisation.
    The condition number is that of the scaled columns (with the ridge term, if any). On a
    14,001-sample Preisach fit (212 columns) this took 0.12 s against 0.81 s for
    scipy.optimize.lsq_linear (bvls) on the tall problem, to the same weights (7e-13).
    """
    # scipy.linalg and scipy.optimize cost ~0.4 s to import: only where a fit runs, not for every command.
    from scipy.linalg import solve_triangular
    from scipy.optimize import nnls

    norms = np.linalg.norm(columns, axis=0)
    norms[norms == 0] = 1.0
    scaled = columns / norms
    gram = scaled.T @ scaled
    constrained = columns.shape[1] - free
    gram[np.arange(constrained), np.arange(constrained)] += ridge
    eigenvalues = np.linalg.eigvalsh(gram)
    condition = float(np.sqrt(eigenvalues[-1] / eigenvalues[0])) if eigenvalues[0] > 0 else float("inf")
    gram += GRAM_JITTER * np.trace(gram) / gram.shape[0] * np.eye(gram.shape[0])
    upper = np.linalg.cholesky(gram).T
    rhs = solve_triangular(upper, scaled.T @ target, trans="T")
    split = np.hstack([upper, -upper[:, constrained:]])
    solution, _ = nnls(split, rhs, maxiter=50 * split.shape[1])
    weights = solution[: columns.shape[1]].copy()
    if free:
        weights[constrained:] -= solution[columns.shape[1] :]
    return weights / norms, condition


def rms(values: np.ndarray) -> float:
    return float(np.sqrt(np.mean(values**2)))


def conditioning_warning(family: str, condition: float) -> list[str]:
    if condition > ILL_CONDITIONED:
        return [
            f"{family}: the fit is ill-conditioned (condition number {condition:.2g}): "
            "several weights explain the data equally well"
        ]
    return []


def bound_warnings(
    family: str, names: list[str], values: np.ndarray, lower: np.ndarray, upper: np.ndarray
) -> list[str]:
    """One warning per named parameter that ended on a bound of the optimiser."""
    notes = []
    tolerance = 1e-6 * np.maximum(upper - lower, 1e-12)
    for name, value, low, high, tol in zip(names, values, lower, upper, tolerance):
        if value - low <= tol and np.isfinite(low):
            notes.append(f"{family}: {name} ended at its lower bound ({low:.4g})")
        elif high - value <= tol and np.isfinite(high):
            notes.append(f"{family}: {name} ended at its upper bound ({high:.4g})")
    return notes


def optimiser_warnings(family: str, solution) -> list[str]:
    """scipy.optimize.least_squares: status 0 is a stop at the evaluation limit, not convergence."""
    if solution.status == 0:
        return [f"{family}: the optimiser stopped at its limit of {solution.nfev} evaluations before converging"]
    if solution.status < 0:
        return [f"{family}: the optimiser failed: {solution.message}"]
    return []
