"""The baseline without hysteresis: output = gain * input + offset, by ordinary least squares.

In the family table it shows what modelling the hysteresis buys.
"""

from dataclasses import dataclass

import numpy as np

from pneubend_cli.identification.models.base import FitData, Fitted, HysteresisModel


@dataclass(eq=False)
class LinearModel(HysteresisModel):
    family = "linear"
    description = "linear map, no hysteresis: y = gain u + offset (least squares)"
    has_inverse = True
    gain: float
    offset: float

    def __post_init__(self) -> None:
        self.gain, self.offset = float(self.gain), float(self.offset)

    @classmethod
    def fit(cls, data: FitData) -> Fitted:
        u, y = data.input_values[data.fitted], data.output_values[data.fitted]
        (gain, offset), *_ = np.linalg.lstsq(np.column_stack([u, np.ones_like(u)]), y, rcond=None)
        return Fitted(cls(gain, offset), [], 1)

    def simulate(self, input_values, run_starts=None, interval_s=None) -> np.ndarray:
        return self.gain * np.asarray(input_values, dtype=float) + self.offset

    def inverse(self, output_values, run_starts=None) -> np.ndarray:
        if self.gain == 0:
            raise ValueError("a linear model of zero gain has no inverse")
        return (np.asarray(output_values, dtype=float) - self.offset) / self.gain
