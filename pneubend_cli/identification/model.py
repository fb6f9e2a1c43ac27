"""The twin's pressure -> angle path run on a recorded pressure: the model that `fit` adjusts.

The same compiled functions as the sim's plant (`plant.hysteresis`, `plant.mechanics`):
the play bank, the static output map and, optionally, the second-order mechanical lag.
So a fitted parameter set means exactly what it means in the twin.
"""

import math

import numpy as np

from pneubend_cli.core.compiled import njit
from pneubend_cli.plant.hysteresis import output_map_deg, update_play_bank
from pneubend_cli.plant.mechanics import advance_mechanics

# Semi-implicit Euler steps of the lag are kept below this fraction of 1/omega_n.
MAX_STEP_OMEGA = 0.25
# After this many times the lag's slowest decay time (1/(zeta omega_n) underdamped, at most
# 2 zeta/omega_n overdamped) it has settled (e^-30) on the held static angle: a longer
# pause costs no more steps.
SETTLED_DECAY_TIMES = 30.0


def max_lag_step_s(natural_frequency_hz: float) -> float:
    """The longest integration step of the lag that keeps it accurate at this natural frequency."""
    return MAX_STEP_OMEGA / (2.0 * math.pi * natural_frequency_hz)


@njit(cache=True)
def simulate_angle_deg(hysteresis, mechanics, pressure_kpa, interval_s, run_starts, max_step_s, lagged):
    """Angle at each sample for this pressure record.

    Each run (from each index of `run_starts`, the first 0) starts in equilibrium at its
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
    next_run = 0
    omega = mechanics.natural_frequency_rad_s
    zeta = max(mechanics.damping_ratio, 1e-3)
    settle_s = SETTLED_DECAY_TIMES * max(1.0 / zeta, 2.0 * zeta) / omega
    for k in range(pressure_kpa.size):
        if next_run < run_starts.size and k == run_starts[next_run]:
            states[:] = max(pressure_kpa[k], 0.0)
            angle = output_map_deg(hysteresis, update_play_bank(hysteresis, states, pressure_kpa[k]))
            rate = 0.0
            next_run += 1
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
