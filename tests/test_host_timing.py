"""The host's pacing, measured before a real-time run: the warning, what it projects and the setting it names."""

import warnings

import pytest

from pneubend_cli.backends.realtime import HostTiming, HostTimingWarning, measure_host, warn_if_host_too_slow


def test_the_probe_measures_every_tick_of_its_time():
    timing = measure_host(0.002, seconds=0.2)
    assert timing.ticks == 100 and 0 <= timing.late_ticks <= 100
    assert 0.0 <= timing.lateness_p99_us <= timing.lateness_max_us


def test_a_host_too_slow_for_the_limit_is_warned_with_the_setting_to_relax_for_a_rehearsal():
    slow = HostTiming(0.5, 250, 25, 4000.0, 30000.0)  # one tick in ten late: 1500 of a 30 s run's 15000
    with pytest.warns(HostTimingWarning) as caught:
        message = warn_if_host_too_slow(slow, 15000, 10, "daq.pacing.max_overruns", rehearsal=True)
    assert str(caught[0].message) == message
    assert "about 1500 late" in message and "--set daq.pacing.max_overruns=15000" in message


def test_on_the_rig_the_warning_keeps_the_limit():
    slow = HostTiming(0.5, 250, 25, 4000.0, 30000.0)
    with pytest.warns(HostTimingWarning) as caught:
        warn_if_host_too_slow(slow, 15000, 10, "serial.max_late_ticks", rehearsal=False)
    assert "keep serial.max_late_ticks" in str(caught[0].message) and "--set" not in str(caught[0].message)


def test_a_host_that_keeps_time_is_not_warned():
    steady = HostTiming(0.5, 250, 0, 80.0, 300.0)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert warn_if_host_too_slow(steady, 15000, 10, "daq.pacing.max_overruns", rehearsal=True) is None
    # A projection within the limit is no warning either: 1 late in 250 is 60 of 15000, under 100.
    assert warn_if_host_too_slow(HostTiming(0.5, 250, 1, 0.0, 0.0), 15000, 100, "x", rehearsal=True) is None
