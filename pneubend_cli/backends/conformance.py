"""The conformance check of the Backend contract (`pneubend check-backend`), for any backend.

Like Gymnasium's `check_env` for an environment, it drives a backend through the contract
of backends/base.py and says, check by check, what holds (contract, reset, vent hold,
response, vent, timing, report, close: docs/backends.md gives each check's rule). A check
that raises (an interlock's RigFault, a driver error) fails with what was raised, and the
checks after it are not run; the backend is vented and closed whatever happens.
"""

import json
import math
import time
from collections.abc import Callable
from typing import Any, NamedTuple

import numpy as np

from pneubend_cli.backends.base import Backend, SensorReading, VentOutcome

# At rest: what a vented actuator reads, with sensor offsets and noise.
REST_ANGLE_DEG = 2.0
REST_PRESSURE_KPA = 10.0
# A paced backend's median period no shorter than dt_s by more than this fraction;
# a period past LATE_FACTOR * dt_s is a late tick.
PERIOD_TOLERANCE = 0.25
LATE_FACTOR = 1.5
# Below this fraction of dt_s per step, a backend does not pace in real time (a simulation).
UNPACED_FRACTION = 0.5


class Check(NamedTuple):
    name: str
    passed: bool
    detail: str


class ConformanceReport(NamedTuple):
    backend: str
    checks: list[Check]
    timing: dict[str, Any]

    @property
    def passed(self) -> bool:
        return bool(self.checks) and all(check.passed for check in self.checks)


class _Failed(Exception):
    """A check did not hold: the detail says what was seen."""


def check_backend(
    backend: Backend,
    dt_s: float,
    valve_neutral_v: float,
    vent_v: float = 0.0,
    seed: int = 0,
    hold_s: float = 0.5,
    fill_above_neutral_v: float = 1.0,
    fill_s: float = 0.1,
    vent_timeout_s: float = 10.0,
) -> ConformanceReport:
    """Run the checks on an opened `backend`; it is vented and closed at the end.

    Parameters
    ----------
    backend : Backend
        Opened, as `make_backend` returns it.
    dt_s, valve_neutral_v : float
        The config's tick and the controller's valve neutral.
    vent_v : float
        The valve voltage that exhausts (0 V on a 5/3 proportional valve).
    vent_timeout_s : float
        The longest `vent()` may take to report the pressure low.
    """
    checks: list[Check] = []
    periods_s: list[float] = []
    stamps: list[float] = []

    def steps(valve_v: float, seconds: float) -> list[SensorReading]:
        readings = []
        for _ in range(max(1, round(seconds / dt_s))):
            readings.append(backend.step(valve_v))
            stamps.append(time.perf_counter())
        return readings

    def run(name: str, body: Callable[[], str]) -> bool:
        try:
            checks.append(Check(name, True, body()))
        except _Failed as failed:
            checks.append(Check(name, False, str(failed)))
        except Exception as exc:  # the backend's own fault or error is this check's verdict
            checks.append(Check(name, False, f"raised {type(exc).__name__}: {exc}"))
        return checks[-1].passed

    def contract() -> str:
        methods = ("reset", "step", "extra_values", "vent", "run_report", "close")
        missing = [n for n in ("name", "dt_s", "extra_columns") if not hasattr(backend, n)]
        missing += [n for n in methods if not callable(getattr(backend, n, None))]
        if missing or not isinstance(backend, Backend):
            raise _Failed(f"missing: {', '.join(missing)}")
        if backend.dt_s != dt_s:
            raise _Failed(f"dt_s = {backend.dt_s!r}, the config's tick is {dt_s!r} s")
        columns = backend.extra_columns
        if not isinstance(columns, tuple) or not all(isinstance(c, str) and c for c in columns):
            raise _Failed(f"extra_columns must be a tuple of column names, got {columns!r}")
        return f"name {backend.name!r}, dt_s {dt_s:g} s, extra columns {', '.join(columns) or 'none'}"

    def reset() -> str:
        reading = backend.reset(seed)
        stamps.append(time.perf_counter())
        _finite_reading(reading)
        if abs(reading.angle_deg) > REST_ANGLE_DEG or abs(reading.pressure_kpa) > REST_PRESSURE_KPA:
            raise _Failed(f"not at rest after reset: {_shown(reading)}")
        values = backend.extra_values()
        if len(values) != len(backend.extra_columns):
            raise _Failed(f"extra_values() gives {len(values)} values for {len(backend.extra_columns)} columns")
        return f"at rest: {_shown(reading)}"

    def vent_hold() -> str:
        readings = steps(vent_v, hold_s)
        for reading in readings:
            _finite_reading(reading)
        worst = max(abs(r.pressure_kpa) for r in readings)
        if worst > REST_PRESSURE_KPA:
            raise _Failed(f"pressure reached {worst:.2f} kPa with the valve at vent ({vent_v:g} V)")
        return f"{len(readings)} ticks at {vent_v:g} V: |pressure| <= {worst:.2f} kPa"

    def response() -> str:
        rest = steps(vent_v, dt_s)[-1]
        filled = steps(valve_neutral_v + fill_above_neutral_v, fill_s)[-1]
        bent = steps(valve_neutral_v, hold_s)[-1]
        for reading in (filled, bent):
            _finite_reading(reading)
        rise = filled.pressure_kpa - rest.pressure_kpa
        bend = bent.angle_deg - rest.angle_deg
        if rise < 5.0 or bend < 1.0:
            raise _Failed(
                f"after {fill_s:g} s at {valve_neutral_v + fill_above_neutral_v:g} V the pressure rose "
                f"{rise:.2f} kPa and the angle {bend:.2f} deg (expected > 5 kPa and > 1 deg)"
            )
        return f"filled +{rise:.1f} kPa, bent +{bend:.1f} deg"

    def vent() -> str:
        started = time.perf_counter()
        outcome = backend.vent()
        wall_s = time.perf_counter() - started
        if not isinstance(outcome, VentOutcome):
            raise _Failed(f"vent() returned {type(outcome).__name__}, not a VentOutcome")
        if not outcome.reached:
            raise _Failed(f"not vented: {outcome.note}")
        if outcome.waited_s > vent_timeout_s:
            raise _Failed(f"vented in {outcome.waited_s:.2f} s, longer than {vent_timeout_s:g} s")
        return f"{outcome.pressure_kpa:.2f} kPa after {outcome.waited_s:.3f} s ({wall_s:.3f} s wall): {outcome.note}"

    def timing() -> str:
        periods_s.extend(np.diff(stamps)[1:])  # the first step warms up (a compiled twin compiles there)
        if not periods_s:
            raise _Failed("no steps were timed")
        summary = _timing(np.asarray(periods_s), dt_s)
        timing_figures.update(summary)
        if summary["paced"] and summary["period_p50_ms"] * 1e-3 < (1 - PERIOD_TOLERANCE) * dt_s:
            raise _Failed(f"median period {summary['period_p50_ms']:.3f} ms, shorter than the tick {dt_s * 1e3:g} ms")
        return _timing_text(summary)

    def report() -> str:
        values = backend.run_report()
        if not isinstance(values, dict):
            raise _Failed(f"run_report() returned {type(values).__name__}, not a dict")
        try:
            json.dumps(values, allow_nan=False)
        except (TypeError, ValueError) as exc:
            raise _Failed(f"run_report() is not strict JSON: {exc}") from None
        return f"keys: {', '.join(values) or 'none'}"

    def close() -> str:
        backend.close()
        backend.close()
        return "closed twice"

    timing_figures: dict[str, Any] = {}
    try:
        for name, body in (
            ("contract", contract),
            ("reset", reset),
            ("vent hold", vent_hold),
            ("response", response),
            ("vent", vent),
            ("timing", timing),
            ("report", report),
        ):
            if not run(name, body):
                break
    finally:
        try:
            if not any(check.name == "vent" and check.passed for check in checks):
                backend.vent()
        except Exception as exc:  # the verdict is already failed; say what venting did
            checks.append(Check("vent on failure", False, f"raised {type(exc).__name__}: {exc}"))
        run("close", close)
    return ConformanceReport(getattr(backend, "name", "?"), checks, timing_figures)


def _finite_reading(reading: Any) -> None:
    if not isinstance(reading, SensorReading):
        raise _Failed(f"a reading must be a SensorReading, got {type(reading).__name__}")
    if not all(isinstance(v, float) and math.isfinite(v) for v in reading):
        raise _Failed(f"a reading that is not finite floats: {reading!r}")


def _shown(reading: SensorReading) -> str:
    return f"{reading.angle_deg:.3f} deg, {reading.pressure_kpa:.3f} kPa"


def _timing(periods_s: np.ndarray, dt_s: float) -> dict[str, Any]:
    p50, p99 = np.percentile(periods_s, [50, 99])
    return {
        "steps": int(periods_s.size),
        "paced": bool(p50 >= UNPACED_FRACTION * dt_s),
        "period_p50_ms": float(p50 * 1e3),
        "period_p99_ms": float(p99 * 1e3),
        "period_max_ms": float(periods_s.max() * 1e3),
        "late_ticks": int(np.count_nonzero(periods_s > LATE_FACTOR * dt_s)),
    }


def _timing_text(summary: dict[str, Any]) -> str:
    periods = (
        f"period p50 {summary['period_p50_ms']:.3f} ms, p99 {summary['period_p99_ms']:.3f} ms, "
        f"max {summary['period_max_ms']:.3f} ms over {summary['steps']} steps"
    )
    if not summary["paced"]:
        return f"unpaced (simulated time): {periods}"
    return f"paced: {periods}; {summary['late_ticks']} late (> {LATE_FACTOR:g} ticks)"
