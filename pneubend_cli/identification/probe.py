"""Dead zones at chosen angles, both directions, from first-order reversal curves (design reference §2).

1. Slow triangles over the full range give the major loop; its last cycle gives the
   loading and unloading branch pressure at each target angle.
2. For each angle, a reversal from the initial loading curve (rise from 0 to the
   loading pressure, back to 0) gives the `up_to_down` dead zone; a reversal from the
   major unloading branch (up to full range, down to the unloading pressure, up again)
   gives the `down_to_up` one.

`identify` runs the same reversal curves after its triangle (`reversal_curve_turning_points`).
"""

from typing import NamedTuple

import numpy as np

from pneubend_cli.backends.base import Backend
from pneubend_cli.control.cascade import ControllerParams
from pneubend_cli.core.log_schema import PRESSURE_LOG_COLUMNS
from pneubend_cli.core.smoothing import moving_average
from pneubend_cli.evaluation.pressure_loop import run_pressure_loop
from pneubend_cli.identification.deadzones import SMOOTHING_TICKS, DeadZone, measure_dead_zones
from pneubend_cli.identification.reversals import DOWN_TO_UP, UP_TO_DOWN
from pneubend_cli.identification.waveforms import ramps_through, triangle_cycles

PRESSURE = PRESSURE_LOG_COLUMNS.index("pressure_kpa")
ANGLE = PRESSURE_LOG_COLUMNS.index("angle_deg")
PRESSURE_REF = PRESSURE_LOG_COLUMNS.index("pressure_ref_kpa")


class DeadZonePair(NamedTuple):
    target_deg: float
    up_to_down: DeadZone
    down_to_up: DeadZone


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


def probe_dead_zones(
    backend: Backend,
    params: ControllerParams,
    angles_deg: list[float],
    max_pressure_kpa: float,
    rate_kpa_s: float,
    threshold_deg: float = 0.5,
    seed: int = 0,
) -> list[DeadZonePair]:
    cycles = 2
    major = run_pressure_loop(
        backend, params, triangle_cycles(max_pressure_kpa, cycles, rate_kpa_s, params.dt_s), seed, _ignore
    )
    loop = major_loop(major[:, PRESSURE], major[:, ANGLE], major[:, PRESSURE_REF], cycles)
    turning_points = reversal_curve_turning_points(loop, angles_deg, max_pressure_kpa)
    log = run_pressure_loop(backend, params, ramps_through(turning_points, rate_kpa_s, params.dt_s), seed + 1, _ignore)
    zones = measure_dead_zones(log[:, PRESSURE], log[:, ANGLE], log[:, PRESSURE_REF], threshold_deg)
    # Reversal order: (top at a_i, bottom at 0) for each angle, then (top at full, bottom at a_i), then full top.
    n = len(angles_deg)
    ups = [zones[2 * i] for i in range(n)]
    downs = [zones[2 * n + 2 * i + 1] for i in range(n)]
    assert all(z.direction == UP_TO_DOWN for z in ups) and all(z.direction == DOWN_TO_UP for z in downs)
    return [DeadZonePair(a, u, d) for a, u, d in zip(angles_deg, ups, downs)]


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


def _ignore(*_args) -> None:
    """Chunk callback that keeps nothing: the probe returns what it measured."""
