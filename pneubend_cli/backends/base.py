"""The backend contract, whole: a rig (simulated or real) that reads sensors and takes a valve voltage.

    reading = backend.reset(seed)        # at rest, valve vented; first sensor reading (tick 0)
    reading = backend.step(valve_v)      # hold valve_v for one tick, then read again
    values = backend.extra_values()      # this backend's log columns for the tick just stepped
    outcome = backend.vent()             # end of a loop: valve to exhaust, confirmed (bounded) by low pressure
    report = backend.run_report()        # what the manifest should hold about the loop since reset
    backend.close()                      # vent and release the hardware; harmless twice

A reading is what the sensors report (angle in deg, pressure in kPa gauge), never the
true state. A backend on hardware paces `step` in real time and raises RigFault when
its interlocks stop a run; after `vent`, `step` needs a new `reset`, and nothing but the
vent command is written. The experiment loops call `vent` on every ending: completion,
fault, Ctrl-C or error. A backend on hardware raises VentUnconfirmed from `vent` when
it could not confirm the vent in its timeout (the rig may be left pressurised: that
ending overrides the one it interrupted). Every implementation passes the conformance
test in tests/test_backend_conformance.py.

A backend may also declare a fast path, `CompiledChunks`: it runs a chunk of ticks of a
loop in compiled code (the twin does), doing what the loop would do tick by tick with
`step`, in the same order, with the same readings. The loops use it where a backend has it.
"""

import math
from typing import TYPE_CHECKING, Any, NamedTuple, Protocol, runtime_checkable

if TYPE_CHECKING:  # the command line loads this module at start-up, without numpy
    import numpy as np


class SensorReading(NamedTuple):
    angle_deg: float
    pressure_kpa: float


class VentOutcome(NamedTuple):
    reached: bool  # the pressure read below the backend's vent threshold in time
    pressure_kpa: float  # the last pressure read (NaN if it could not be read)
    waited_s: float
    note: str  # why not reached, or how it was confirmed
    reason: str | None = None  # why not reached, as a name (errors.VentUnconfirmed); None when reached
    valve_readback_v: float = math.nan  # the valve line read back at the end (NaN: not wired, or unreadable)
    writes: int = 0  # vent commands the board took (the first, then one per rewrite interval until confirmed)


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


@runtime_checkable
class CompiledChunks(Protocol):
    """The optional fast path: chunks of a loop's ticks run in compiled code, tick for tick as `step` would.

    Both take the loop's state and the reading it acts on next, fill `log[k - start]` for
    ticks k in [start, stop) (the loop's standard columns, then `extra_columns`) and return
    the state and the reading after the chunk.
    """

    def closed_loop_chunk(
        self, params: Any, state: Any, reading: SensorReading, reference_deg: "np.ndarray", log: "np.ndarray",
        start: int, stop: int,
    ) -> tuple[Any, SensorReading]: ...  # fmt: skip

    def pressure_loop_chunk(
        self, params: Any, state: tuple[float, float], reading: SensorReading, pressure_ref_kpa: "np.ndarray",
        log: "np.ndarray", start: int, stop: int,
    ) -> tuple[tuple[float, float], SensorReading]: ...  # fmt: skip

    def prepare_chunks(self, params: Any) -> None:
        """Load (or compile) the closed loop chunk's code, so that a timed run does not wait for it."""
