"""The real-time clock and process settings (backends/realtime.py), on the real clock of this machine.

Assertions on lateness are deliberately generous: the suite runs on shared, loaded
machines; the strict target (p99 <= 200 us) is measured by benchmarks/bench_loop.py.
"""

import gc
import os
import time
import warnings

from pneubend_cli.backends.realtime import RealtimeProcess, RealtimeWarning, TickClock
from pneubend_cli.config.daq import PacingConfig

PERIOD_S = 0.002


def test_ticks_keep_absolute_deadlines():
    clock = TickClock(PERIOD_S, spin_s=300e-6)
    start = time.perf_counter()
    clock.start()
    for _ in range(200):
        clock.end_tick()
        clock.wait_next()
    clock.end_tick()
    elapsed = time.perf_counter() - start
    summary = clock.summary()
    assert summary["ticks"] == 201
    # 200 periods, however late single ticks were: deadlines are absolute, lateness never accumulates.
    assert 0.4 <= elapsed < 0.4 + 0.05 + summary["lateness_us"]["max"] * 1e-6
    assert summary["lateness_us"]["p50"] < 1000  # a loaded machine still wakes most ticks on time
    assert summary["compute_us"]["max"] < 2000 or summary["missed_deadlines"] > 0


def test_a_slow_tick_is_a_missed_deadline():
    clock = TickClock(PERIOD_S, spin_s=300e-6)
    clock.start()
    clock.end_tick()
    clock.wait_next()
    time.sleep(0.005)  # this tick's work takes 2.5 periods
    assert clock.end_tick()
    lateness_us, compute_us = clock.last_us()
    assert compute_us >= 5000
    clock.wait_next()  # the next tick begins at once, late
    assert not clock.end_tick() or clock.lateness_ns[-1] > 0
    assert clock.missed_deadlines >= 1
    assert clock.summary()["compute_us"]["max"] >= 5000


def test_process_settings_are_applied_or_refused_clearly_and_undone():
    policy = os.sched_getscheduler(0)
    slack_before = open("/proc/self/timerslack_ns").read().strip()
    process = RealtimeProcess(PacingConfig(realtime_priority=10, lock_memory=True, freeze_gc=True))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        report = process.enter()
        assert not gc.isenabled() and report["garbage_collector"] == "frozen and disabled"
        assert report["timer_slack_ns"] <= 1 or report["realtime_priority"].startswith("SCHED_FIFO")
        process.leave()
    refused = [str(w.message) for w in caught if issubclass(w.category, RealtimeWarning)]
    for setting, word in (("realtime_priority", "real-time priority"), ("memory_lock", "memory locking")):
        if report[setting].startswith("not allowed"):
            assert any(word in message and "running without it" in message for message in refused)
        else:
            assert report[setting] in ("SCHED_FIFO 10", "locked")
    assert gc.isenabled() and os.sched_getscheduler(0) == policy
    assert open("/proc/self/timerslack_ns").read().strip() == slack_before
