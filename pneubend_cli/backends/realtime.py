"""Real-time pacing for a backend on hardware: absolute deadlines, sleep then spin, per-tick timing; and the
probe of whether this host can keep the loop's period.

Tick k's deadline is start + k * period, so lateness never accumulates into drift. The
loop sleeps until `spin` before it (timer slack set to 1 ns), then busy-waits to it: a
sleep alone wakes tens to hundreds of microseconds late; the spin absorbs that.
docs/rig.md says it whole.

The probe before a run (`measure_host`) never changes the late-tick limit it warns about:
for a rehearsal on an emulator the warning says how far to relax it, on the rig to free
the machine.
"""

import ctypes
import gc
import math
import os
import time
import warnings
from contextlib import ExitStack
from typing import Any, NamedTuple

import numpy as np

from pneubend_cli.config.daq import PacingConfig

_PR_SET_TIMERSLACK = 29
_PR_GET_TIMERSLACK = 30
_MCL_CURRENT, _MCL_FUTURE = 1, 2
PROBE_S = 0.5


class RealtimeWarning(UserWarning):
    """A requested real-time setting the system did not allow."""


class HostTimingWarning(UserWarning):
    """The host missed deadlines in the probe: the run is likely to stop on its late-tick limit."""


def sleep_until(deadline_ns: int, spin_ns: int) -> int:
    """Sleep until `spin_ns` before `deadline_ns`, then spin to it; returns the time it woke at (ns)."""
    remaining = deadline_ns - spin_ns - time.perf_counter_ns()
    if remaining > 0:
        time.sleep(remaining * 1e-9)
    now = time.perf_counter_ns()
    while now < deadline_ns:
        now = time.perf_counter_ns()
    return now


class TickClock:
    def __init__(self, period_s: float, spin_s: float):
        self.period_ns = round(period_s * 1e9)
        self.spin_ns = round(spin_s * 1e9)
        self.lateness_ns: list[int] = []
        self.compute_ns: list[int] = []
        self.missed_deadlines = 0
        self._deadline_ns = 0
        self._tick_start_ns = 0

    def start(self) -> None:
        """Tick 0 begins now (its read is about to happen); forget earlier ticks."""
        self.lateness_ns, self.compute_ns, self.missed_deadlines = [0], [], 0
        self._deadline_ns = self._tick_start_ns = time.perf_counter_ns()

    def end_tick(self) -> bool:
        """The tick's valve write is done: record its compute time; True if it missed its deadline."""
        compute = time.perf_counter_ns() - self._tick_start_ns
        self.compute_ns.append(compute)
        missed = self.lateness_ns[-1] + compute > self.period_ns
        self.missed_deadlines += missed
        return missed

    def wait_next(self) -> None:
        """Sleep, then spin, until the next tick's deadline; the next tick begins when this returns."""
        self._deadline_ns += self.period_ns
        self._tick_start_ns = sleep_until(self._deadline_ns, self.spin_ns)
        self.lateness_ns.append(self._tick_start_ns - self._deadline_ns)

    def last_us(self) -> tuple[float, float]:
        """(lateness, compute time) of the latest completed tick, in microseconds (NaN before the first)."""
        if not self.compute_ns:
            return math.nan, math.nan
        return self.lateness_ns[len(self.compute_ns) - 1] * 1e-3, self.compute_ns[-1] * 1e-3

    def summary(self) -> dict[str, Any]:
        """Lateness and compute time percentiles (us) over the completed ticks, and missed deadlines."""
        ticks = len(self.compute_ns)
        lateness = np.asarray(self.lateness_ns[:ticks], dtype=float) * 1e-3
        return {
            "ticks": ticks,
            "period_us": self.period_ns * 1e-3,
            "spin_us": self.spin_ns * 1e-3,
            "lateness_us": percentiles(lateness),
            "compute_us": compute_figures(self.compute_ns),
            "missed_deadlines": self.missed_deadlines,
        }


class HostTiming(NamedTuple):
    probe_s: float
    ticks: int
    late_ticks: int  # woke more than one period after the deadline
    lateness_p99_us: float
    lateness_max_us: float


def measure_host(dt_s: float, seconds: float = PROBE_S, spin_s: float = 300e-6) -> HostTiming:
    """Sleep (then spin `spin_s`) to `seconds` of absolute deadlines `dt_s` apart; how late each wake-up was."""
    period_ns, spin_ns = round(dt_s * 1e9), round(spin_s * 1e9)
    ticks = max(1, round(seconds / dt_s))
    lateness = np.empty(ticks)
    deadline = time.perf_counter_ns()
    for k in range(ticks):
        deadline += period_ns
        now = sleep_until(deadline, spin_ns)
        lateness[k] = now - deadline
        if now - deadline > period_ns:  # a stall: later deadlines are not caught up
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
    warnings.warn(HostTimingWarning(message), stacklevel=3)
    return message


def host_check(
    dt_s: float, run_ticks: int, limit: int, setting: str, rehearsal: bool, also: str = "", spin_s: float = 300e-6
) -> dict[str, Any]:
    """A backend's check before a run (`host_check`): the host measured, and warned if it cannot keep `limit`."""
    timing = measure_host(dt_s, spin_s=spin_s)
    warning = warn_if_host_too_slow(timing, run_ticks, limit, setting, rehearsal, also)
    return {**timing._asdict(), "rehearsal": rehearsal, "warning": warning}


def compute_figures(compute_ns: list[int]) -> dict[str, float | None]:
    """Percentiles and mean (us) of per-tick compute times (ns)."""
    compute = np.asarray(compute_ns, dtype=float) * 1e-3
    return {**percentiles(compute), "mean": float(compute.mean()) if compute.size else None}


def percentiles(values_us: np.ndarray) -> dict[str, float | None]:
    if not values_us.size:
        return {"p50": None, "p99": None, "max": None}
    p50, p99 = np.percentile(values_us, [50, 99])
    return {"p50": float(p50), "p99": float(p99), "max": float(values_us.max())}


class RealtimeProcess:
    """The process settings of a real-time loop: `enter` before the first tick, `leave` after the last."""

    def __init__(self, config: PacingConfig):
        self.config = config
        self.report: dict[str, Any] = {}
        self._libc = ctypes.CDLL(None, use_errno=True)
        self._undo = ExitStack()

    def enter(self) -> dict[str, Any]:
        self.leave()
        self.report = {
            "timer_slack_ns": self._minimise_timer_slack(),
            "realtime_priority": self._raise_priority(),
            "memory_lock": self._lock_memory(),
            "garbage_collector": self._freeze_gc(),
        }
        return self.report

    def leave(self) -> None:
        self._undo.close()

    def _minimise_timer_slack(self) -> int:
        previous = self._libc.prctl(_PR_GET_TIMERSLACK, 0, 0, 0, 0)
        self._libc.prctl(_PR_SET_TIMERSLACK, 1, 0, 0, 0)
        self._undo.callback(self._libc.prctl, _PR_SET_TIMERSLACK, previous, 0, 0, 0)
        return self._libc.prctl(_PR_GET_TIMERSLACK, 0, 0, 0, 0)

    def _raise_priority(self) -> str:
        priority = self.config.realtime_priority
        if priority is None:
            return "not requested"
        policy, param = os.sched_getscheduler(0), os.sched_getparam(0)
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
        except OSError as exc:
            return _refused(f"real-time priority SCHED_FIFO {priority}", exc)
        self._undo.callback(os.sched_setscheduler, 0, policy, param)
        return f"SCHED_FIFO {priority}"

    def _lock_memory(self) -> str:
        if not self.config.lock_memory:
            return "not requested"
        if self._libc.mlockall(_MCL_CURRENT | _MCL_FUTURE) != 0:
            errno = ctypes.get_errno()
            return _refused("memory locking (mlockall)", OSError(errno, os.strerror(errno)))
        self._undo.callback(self._libc.munlockall)
        return "locked"

    def _freeze_gc(self) -> str:
        if not self.config.freeze_gc:
            return "running (not requested)"
        if gc.isenabled():
            self._undo.callback(gc.enable)
        self._undo.callback(gc.unfreeze)  # last in, first out: unfrozen, then enabled
        gc.freeze()
        gc.disable()
        return "frozen and disabled"


def _refused(what: str, exc: OSError) -> str:
    warnings.warn(
        RealtimeWarning(f"{what} not allowed by the system ({exc.strerror}); running without it"), stacklevel=3
    )
    return f"not allowed: {exc.strerror}"
