"""The pressure reference waveforms of identification: the slow triangle, and first-order reversal curves.

A waveform is a list of turning pressures joined by ramps at a constant rate, sampled
at the control rate, starting at rest (0 kPa) (design reference §2):

1. Slow triangles over the full range give the major loop; its last cycle gives the
   loading and unloading branch pressure at each target angle (`major_loop`).
2. For each angle, a reversal from the initial loading curve (rise from 0 to the
   loading pressure, back to 0) gives the `up_to_down` dead zone; a reversal from the
   major unloading branch (up to full range, down to the unloading pressure, up again)
   gives the `down_to_up` one (`reversal_curve_turning_points`).
"""

from typing import NamedTuple

import numpy as np

from pneubend_cli.core.smoothing import moving_average
from pneubend_cli.identification.deadzones import SMOOTHING_TICKS


def ramps_through(turning_points_kpa: list[float], rate_kpa_s: float, dt_s: float, hold_s: float = 0.0) -> np.ndarray:
    """Pressure reference from 0 kPa through each turning point in turn at `rate_kpa_s`,
    holding `hold_s` at each turning point."""
    if rate_kpa_s <= 0:
        raise ValueError("rate_kpa_s must be positive")
    pieces = [np.zeros(1)]
    current = 0.0
    hold_ticks = int(round(hold_s / dt_s))
    for target in turning_points_kpa:
        ticks = max(1, int(round(abs(target - current) / rate_kpa_s / dt_s)))
        pieces.append(np.linspace(current, target, ticks + 1)[1:])
        pieces.append(np.full(hold_ticks, target))
        current = target
    return np.concatenate(pieces)


def triangle_cycles(max_pressure_kpa: float, cycles: int, rate_kpa_s: float, dt_s: float) -> np.ndarray:
    """The paper's single slow triangular sweep over the full range, repeated `cycles` times."""
    return ramps_through([max_pressure_kpa, 0.0] * cycles, rate_kpa_s, dt_s)


class MajorLoop(NamedTuple):
    """(pressure, angle) samples, in time order, of the last cycle's loading and unloading branches."""

    loading: np.ndarray
    unloading: np.ndarray

    def pressure_at(self, branch: np.ndarray, angle_deg: float) -> float:
        """Pressure where the branch's (smoothed) angle first reaches `angle_deg`."""
        if not self.reaches(angle_deg):
            raise ValueError(f"angle {angle_deg} deg is outside the major loop's range")
        pressure, angle = (moving_average(branch[:, i], SMOOTHING_TICKS) for i in (0, 1))
        crossed = angle >= angle_deg if angle[-1] > angle[0] else angle <= angle_deg
        k = int(np.argmax(crossed))
        if k == 0:
            return float(pressure[0])
        fraction = (angle_deg - angle[k - 1]) / (angle[k] - angle[k - 1])
        return float(pressure[k - 1] + fraction * (pressure[k] - pressure[k - 1]))

    def reaches(self, angle_deg: float) -> bool:
        ranges = [moving_average(b[:, 1], SMOOTHING_TICKS) for b in (self.loading, self.unloading)]
        return bool(max(r.min() for r in ranges) <= angle_deg <= min(r.max() for r in ranges))


def major_loop(pressure_kpa: np.ndarray, angle_deg: np.ndarray, pressure_ref_kpa: np.ndarray, cycles: int) -> MajorLoop:
    """The last of `cycles` equal triangle cycles, split by the reference's slope into its two branches."""
    n = pressure_ref_kpa.size
    last = np.arange(n) >= n - n // cycles
    rising = np.diff(pressure_ref_kpa, prepend=pressure_ref_kpa[0]) > 0
    samples = np.column_stack([pressure_kpa, angle_deg])
    return MajorLoop(samples[last & rising], samples[last & ~rising])


def reversal_curve_turning_points(loop: MajorLoop, angles_deg: list[float], max_pressure_kpa: float) -> list[float]:
    """Turning pressures of the reversal curves at `angles_deg`, starting and ending at rest (0 kPa).

    First each angle's loading-curve reversal (up to it, back to 0), then each angle's
    unloading-branch reversal (up to full range, down to it), then full range and back to 0.
    """
    turning_points: list[float] = []
    for angle in angles_deg:
        turning_points += [loop.pressure_at(loop.loading, angle), 0.0]
    for angle in angles_deg:
        turning_points += [max_pressure_kpa, loop.pressure_at(loop.unloading, angle)]
    return turning_points + [max_pressure_kpa, 0.0]
