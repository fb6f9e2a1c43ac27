"""The backend contract, whole: a rig (simulated or real) that reads sensors and takes a valve voltage.

    reading = backend.reset(seed)        # at rest, valve vented; first sensor reading (tick 0)
    reading = backend.step(valve_v)      # hold valve_v for one tick, then read again
    values = backend.extra_values()      # this backend's log columns for the tick just stepped
    outcome = backend.vent()             # end of a loop: valve to exhaust, wait (bounded) for low pressure
    report = backend.run_report()        # what the manifest should hold about the loop since reset
    backend.close()                      # vent and release the hardware; harmless twice

A reading is what the sensors report (angle in deg, pressure in kPa gauge), never the
true state. A backend on hardware paces `step` in real time and raises RigFault when
its interlocks stop a run; after `vent`, `step` needs a new `reset`. The experiment
loops call `vent` on every ending: completion, fault, Ctrl-C or error. Every
implementation passes the conformance test in tests/test_backend_conformance.py.
"""

from typing import Any, NamedTuple, Protocol, runtime_checkable


class SensorReading(NamedTuple):
    angle_deg: float
    pressure_kpa: float


class VentOutcome(NamedTuple):
    reached: bool  # the pressure read below the backend's vent threshold in time
    pressure_kpa: float  # the last pressure read (NaN if it could not be read)
    waited_s: float
    note: str  # why not reached, or how it was confirmed


@runtime_checkable
class Backend(Protocol):
    name: str
    dt_s: float
    # Columns this backend adds to log.csv after the standard ones.
    extra_columns: tuple[str, ...]

    def reset(self, seed: int) -> SensorReading: ...

    def step(self, valve_v: float) -> SensorReading: ...

    def extra_values(self) -> tuple[float, ...]: ...

    def vent(self) -> VentOutcome: ...

    def run_report(self) -> dict[str, Any]: ...

    def close(self) -> None: ...
