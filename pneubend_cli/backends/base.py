"""The backend contract, whole: a rig (simulated or real) that reads sensors and takes a valve voltage.

    reading = backend.reset(seed)        # at rest, valve vented; first sensor reading
    reading = backend.step(valve_v)      # hold valve_v for one tick, then read again
    backend.close()                      # vent and release the hardware

A reading is what the sensors report (angle in deg, pressure in kPa gauge), never the
true state. Every implementation passes the conformance test in tests/test_backend_conformance.py.
"""

from typing import NamedTuple, Protocol, runtime_checkable


class SensorReading(NamedTuple):
    angle_deg: float
    pressure_kpa: float


@runtime_checkable
class Backend(Protocol):
    name: str
    dt_s: float
    # Columns this backend adds to log.csv after the standard ones, and their current values.
    extra_columns: tuple[str, ...]

    def reset(self, seed: int) -> SensorReading: ...

    def step(self, valve_v: float) -> SensorReading: ...

    def extra_values(self) -> tuple[float, ...]: ...

    def close(self) -> None: ...
