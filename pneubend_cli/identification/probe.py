"""Dead zones at chosen angles, both directions, from first-order reversal curves (design reference §2).

1. Two slow triangles over the full range give the major loop; its second cycle gives
   the loading and unloading branch pressure at each target angle.
2. For each angle, a reversal from the initial loading curve (rise from 0 to the
   loading pressure, back to 0) gives the `up_to_down` dead zone; a reversal from the
   major unloading branch (up to full range, down to the unloading pressure, up again)
   gives the `down_to_up` one.
"""

from typing import NamedTuple

import numpy as np

from pneubend_cli.backends.base import Backend
from pneubend_cli.control.cascade import ControllerParams
from pneubend_cli.experiment.pressure_loop import PRESSURE_LOG_COLUMNS, run_pressure_loop
from pneubend_cli.identification.deadzones import DOWN_TO_UP, UP_TO_DOWN, DeadZone, measure_dead_zones
from pneubend_cli.identification.waveforms import ramps_through, triangle_cycles

PRESSURE = PRESSURE_LOG_COLUMNS.index("pressure_kpa")
ANGLE = PRESSURE_LOG_COLUMNS.index("angle_deg")
PRESSURE_REF = PRESSURE_LOG_COLUMNS.index("pressure_ref_kpa")


class DeadZonePair(NamedTuple):
    target_deg: float
    up_to_down: DeadZone
    down_to_up: DeadZone


def probe_dead_zones(
    backend: Backend,
    params: ControllerParams,
    angles_deg: list[float],
    max_pressure_kpa: float,
    rate_kpa_s: float,
    threshold_deg: float = 0.5,
    seed: int = 0,
) -> list[DeadZonePair]:
    major = run_pressure_loop(
        backend, params, triangle_cycles(max_pressure_kpa, 2, rate_kpa_s, params.dt_s), seed, _ignore
    )
    loading, unloading = _second_cycle_branches(major)
    turning_points: list[float] = []
    for angle in angles_deg:
        turning_points += [_pressure_at(loading, angle), 0.0]
    for angle in angles_deg:
        turning_points += [max_pressure_kpa, _pressure_at(unloading, angle)]
    turning_points += [max_pressure_kpa, 0.0]
    log = run_pressure_loop(backend, params, ramps_through(turning_points, rate_kpa_s, params.dt_s), seed + 1, _ignore)
    zones = measure_dead_zones(log[:, PRESSURE], log[:, ANGLE], log[:, PRESSURE_REF], threshold_deg)
    # Reversal order: (top at a_i, bottom at 0) for each angle, then (top at full, bottom at a_i), then full top.
    n = len(angles_deg)
    ups = [zones[2 * i] for i in range(n)]
    downs = [zones[2 * n + 2 * i + 1] for i in range(n)]
    assert all(z.direction == UP_TO_DOWN for z in ups) and all(z.direction == DOWN_TO_UP for z in downs)
    return [DeadZonePair(a, u, d) for a, u, d in zip(angles_deg, ups, downs)]


def _second_cycle_branches(log: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(pressure, angle) samples of the second cycle's loading and unloading branches."""
    reference = log[:, PRESSURE_REF]
    n = reference.size
    second = np.arange(n) >= n // 2
    rising = np.diff(reference, prepend=reference[0]) > 0
    loading = log[second & rising][:, [PRESSURE, ANGLE]]
    unloading = log[second & ~rising][:, [PRESSURE, ANGLE]]
    return loading, unloading


def _pressure_at(branch: np.ndarray, angle_deg: float) -> float:
    order = np.argsort(branch[:, 1])
    if not branch[order[0], 1] <= angle_deg <= branch[order[-1], 1]:
        raise ValueError(f"angle {angle_deg} deg is outside the major loop's range")
    return float(np.interp(angle_deg, branch[order, 1], branch[order, 0]))


def _ignore(*_args) -> None:
    """Chunk callback that keeps nothing: the probe returns what it measured."""
