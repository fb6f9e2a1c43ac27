"""Can this host keep the loop's period? Measured before a run on a hardware backend, and said if not.

A real-time run ends in a fault when its backend counts more late ticks than its limit
(`daq.pacing.max_overruns`, `serial.max_late_ticks`). On a loaded or virtual machine that
is certain before the run starts; a probe of the host's own pacing says so first:
`PROBE_S` of ticks slept to absolute deadlines, as the software-paced loop sleeps, count
the ticks that woke more than a period late. Projected over the run, more late ticks than
the limit means the run will stop as a fault; the warning names the setting.

The limit is never changed here. Against an emulator (a rehearsal) the warning says how
far to relax it, for that rehearsal; on the rig it says to free the machine instead, and
the strict limit stays.
"""

import math
import time
import warnings
from typing import Any, NamedTuple

import numpy as np

PROBE_S = 0.5


class HostTimingWarning(UserWarning):
    """The host missed deadlines in the probe: the run is likely to stop on its late-tick limit."""


class HostTiming(NamedTuple):
    probe_s: float
    ticks: int
    late_ticks: int  # woke more than one period after the deadline
    lateness_p99_us: float
    lateness_max_us: float

    def as_dict(self) -> dict[str, Any]:
        return self._asdict()


def measure_host(dt_s: float, seconds: float = PROBE_S, spin_s: float = 300e-6) -> HostTiming:
    """Sleep (then spin `spin_s`) to `seconds` of absolute deadlines `dt_s` apart; how late each wake-up was."""
    period_ns, spin_ns = round(dt_s * 1e9), round(spin_s * 1e9)
    ticks = max(1, round(seconds / dt_s))
    lateness = np.empty(ticks)
    deadline = time.perf_counter_ns()
    for k in range(ticks):
        deadline += period_ns
        remaining = deadline - spin_ns - time.perf_counter_ns()
        if remaining > 0:
            time.sleep(remaining * 1e-9)
        now = time.perf_counter_ns()
        while now < deadline:
            now = time.perf_counter_ns()
        lateness[k] = now - deadline
        if now - deadline > period_ns:  # a stall: later deadlines are not caught up, as the loop does not
            deadline = now
    late = int(np.count_nonzero(lateness > period_ns))
    return HostTiming(seconds, ticks, late, float(np.percentile(lateness, 99) * 1e-3), float(lateness.max() * 1e-3))


def warn_if_host_too_slow(
    timing: HostTiming, run_ticks: int, limit: int, setting: str, rehearsal: bool, also: str = ""
) -> str | None:
    """Warn (HostTimingWarning) when the probe's rate of late ticks, over `run_ticks`, exceeds `limit`;
    returns the message, or None when the host keeps time well enough. `also` names, for a rehearsal,
    another setting that judges the host."""
    projected = math.ceil(timing.late_ticks / timing.ticks * run_ticks)
    if projected <= limit:
        return None
    measured = (
        f"this host woke late by more than a period on {timing.late_ticks} of {timing.ticks} ticks of a "
        f"{timing.probe_s:g} s probe (p99 {timing.lateness_p99_us:.0f} us, max "
        f"{timing.lateness_max_us / 1e3:.1f} ms): over this run's {run_ticks} ticks about {projected} late, past "
        f"{setting} = {limit}, so the run will likely end in a fault (overruns)"
    )
    if rehearsal:
        advice = f"for this rehearsal against an emulator, relax it: --set {setting}={max(10 * projected, 1000)}{also}"
    else:
        advice = f"on the rig keep {setting}: free the machine (other programs, a real-time priority) and run again"
    message = f"{measured}; {advice}"
    warnings.warn(HostTimingWarning(message), stacklevel=2)
    return message
