"""What the backends on hardware share: the loop's endings, the interlocks, the confirmed vent, claimed boards.

`RigBackend` is the Backend protocol on a rig (the `serial` backend builds on it);
`BoardBackend` adds analog boards (`daq`, `nidaqmx`), claimed before anything is written to
them. From any ending on only the vent is commanded until the next `reset`, and it is
confirmed by a fresh reading of the pressure below `vent.below_kpa` and, where the valve
line is wired back to an input, that line at the vent voltage; a failed pressure sensor
confirms nothing. docs/rig-safety.md says it whole.
"""

import math
import time
from collections.abc import Iterator
from typing import Any, ClassVar, NamedTuple

from pneubend_cli.backends.base import SensorReading, VentOutcome
from pneubend_cli.backends.claim import Claim, board_lock_path, claim
from pneubend_cli.backends.realtime import RealtimeProcess
from pneubend_cli.backends.safety import SafetyMonitor, scale
from pneubend_cli.config.rig import BoardRigConfig
from pneubend_cli.config.serial import SerialConfig
from pneubend_cli.core.errors import InputError, RigFault, VentUnconfirmed


class ChannelReading(NamedTuple):
    """What one configured input channel reads, for `check-daq`."""

    sensor: str
    channel: int
    volts: float
    value: float
    unit: str
    in_range: bool  # inside the sensor's electrical range


class VentProblem(NamedTuple):
    """Why the vent is not confirmed yet, as a name (errors.VentUnconfirmed) and a note."""

    reason: str
    note: str


class RigBackend:
    """The Backend protocol on a rig; a subclass supplies how a tick is held and read (the methods raising
    NotImplementedError).

    Parameters
    ----------
    config : BoardRigConfig or SerialConfig
        The backend's section (`daq`, `nidaqmx`, `serial`).
    dt_s, valve_neutral_v, vent_v : float
        The loop's tick, the controller's valve neutral and the valve voltage that vents.
    """

    name: ClassVar[str]
    extra_columns: ClassVar[tuple[str, ...]]
    _tick: int

    def __init__(self, config: BoardRigConfig | SerialConfig, dt_s: float, valve_neutral_v: float, vent_v: float):
        self.config = config
        self.dt_s = dt_s
        self._vent_v = vent_v
        self._vent_writes = 0
        self.safety = SafetyMonitor(config, dt_s, valve_neutral_v)
        self._running = False
        self._fault: dict[str, Any] | None = None
        self._vent_outcome: VentOutcome | None = None

    def reset(self, seed: int) -> SensorReading:
        """Vent until at rest, then take tick 0's reading. `seed` is unused: the rig's noise is its own."""
        self.safety.restart()
        self._fault, self._vent_outcome, self._running = None, None, False
        self._begin_loop()
        try:
            outcome = self._wait_vented(settle_s=self.config.vent.settle_s)
            if not outcome.reached:
                self._vent_outcome = outcome  # it has just been vented as long as venting may take
                raise RigFault("not_at_rest", f"before the run: {outcome.note}")
            reading = self._first_reading()
        except RigFault as fault:
            self._record(fault)
            if self._vent_outcome is None:
                self.vent()  # the loop never started, so no loop will vent: do it here
            raise fault from None
        self._running = True
        return reading

    def step(self, valve_v: float) -> SensorReading:
        if not self._running:
            raise RuntimeError(f"step() before reset(): the {self.name} backend starts each loop with reset()")
        try:
            return self._hold(self.safety.command_v(valve_v))
        except RigFault as fault:
            self._running = False
            raise self._record(fault) from None

    def run_report(self) -> dict[str, Any]:
        return {
            **self._timing_report(),
            "safety": {"fault": self._fault, "valve_clamped_ticks": self.safety.clamped_ticks},
            "vent": _json_safe(self._vent_outcome._asdict()) if self._vent_outcome else None,
        }

    # ---- what a subclass supplies -------------------------------------------------------

    def _begin_loop(self) -> None:
        """Before `reset` vents: forget the previous loop's counts."""
        raise NotImplementedError

    def _first_reading(self) -> SensorReading:
        """Tick 0's reading, once vented and at rest; the clock starts with it."""
        raise NotImplementedError

    def _hold(self, command_v: float) -> SensorReading:
        """Have the rig hold the clamped `command_v` for one tick; the reading after it, checked."""
        raise NotImplementedError

    def _vent_polls(self) -> Iterator["VentProblem | tuple[float, float, bool] | None"]:
        """Hold the vent; at each poll a problem, a reading (pressure V, valve readback V or NaN, fresh), or None."""
        raise NotImplementedError

    def _timing_report(self) -> dict[str, Any]:
        raise NotImplementedError

    # ---- helpers ------------------------------------------------------------------------

    def _confirmed(self, outcome: VentOutcome) -> VentOutcome:
        """`vent`'s end on every rig: the outcome kept for the run report, VentUnconfirmed if it was not reached."""
        self._vent_outcome = outcome
        if not outcome.reached:
            raise VentUnconfirmed(outcome.reason, outcome.note, outcome.pressure_kpa)
        return outcome

    def _wait_vented(self, settle_s: float) -> VentOutcome:
        """Hold the vent and confirm it (the module's docstring): confirmed once fresh readings have confirmed it
        for `settle_s`, given up after `vent.timeout_s` with the last problem as the reason."""
        vent = self.config.vent
        start = time.perf_counter()
        self._vent_writes = 0
        pressure = readback = math.nan
        problem, below_since = VentProblem("board_not_answering", "no reading came back"), None
        polls = self._vent_polls()
        while time.perf_counter() - start < vent.timeout_s:
            polled = next(polls)
            if polled is None:
                continue
            if isinstance(polled, VentProblem):
                problem, below_since = polled, None
                continue
            pressure_v, readback, fresh = polled
            trusted = self._pressure_trusted(pressure_v)
            pressure = scale(self.config, math.nan, pressure_v).pressure_kpa if trusted else math.nan
            if not fresh:  # polled before the board converted again, or a board that stopped converting
                continue
            if not trusted:
                note = f"pressure sensor not trusted ({pressure_v:.3f} V): valve held at vent for the whole timeout"
                problem, below_since = VentProblem("pressure_not_trusted", note), None
            elif not math.isnan(readback) and abs(readback - self._vent_v) > vent.valve_tolerance_v:
                channel = self.config.input.valve_readback_channel
                note = f"the valve line reads {readback:.3f} V on channel {channel}, not the vent's {self._vent_v:g} V"
                problem, below_since = VentProblem("valve_not_at_vent", note), None
            elif pressure >= vent.below_kpa:
                note = f"pressure still {pressure:.1f} kPa after {vent.timeout_s:g} s at vent "
                note += f"(threshold {vent.below_kpa:g})"
                problem, below_since = VentProblem("pressure_above_threshold", note), None
            else:
                now = time.perf_counter()
                below_since = below_since or now
                if now - below_since >= settle_s:
                    how = f"pressure read below {vent.below_kpa:g} kPa"
                    if not math.isnan(readback):
                        how += f", valve line at {readback:.3f} V"
                    return VentOutcome(True, pressure, now - start, how, None, readback, self._vent_writes)
        waited_s = time.perf_counter() - start
        return VentOutcome(False, pressure, waited_s, problem.note, problem.reason, readback, self._vent_writes)

    def _pressure_trusted(self, pressure_v: float) -> bool:
        sensor = self.config.input.pressure
        return "pressure" not in self.safety.failed_sensors and sensor.min_v <= pressure_v <= sensor.max_v

    def _record(self, fault: RigFault) -> RigFault:
        self._fault = {"kind": fault.kind, "message": str(fault), "t_s": round(self._tick * self.dt_s, 6)}
        return fault


class BoardBackend(RigBackend):
    """The Backend protocol on analog boards; a subclass supplies the driver (the methods raising NotImplementedError).

    Parameters
    ----------
    config : BoardRigConfig
        The backend's section (`daq`, `nidaqmx`).
    dt_s, valve_neutral_v : float
        The loop's tick and the controller's valve neutral.
    process : RealtimeProcess
        The process settings applied during a loop.
    """

    driver_error: ClassVar[type[RigFault]]  # what the driver raises when a call fails
    config: BoardRigConfig

    def __init__(self, config: BoardRigConfig, dt_s: float, valve_neutral_v: float, process: RealtimeProcess):
        super().__init__(config, dt_s, valve_neutral_v, config.output.vent_v)
        self.process = process
        self._claims: dict[str, Claim] = {}  # by device name
        self._tick = 0

    def _open(self, rig: str, driver: str) -> None:
        """Claim the boards of rig `rig` (see `board_lock_path`), then open them; on a failure release everything
        and raise InputError (a driver error names `driver`)."""
        try:
            for key, device in (("input", self.config.input.device), ("output", self.config.output.device)):
                if device not in self._claims:
                    self._claims[device] = claim(board_lock_path(device, rig), f"{self.name}.{key}.device {device!r}")
            self._open_boards()
        except self.driver_error as exc:
            self.close()
            raise InputError(f"{self.name}: setting up the boards through {driver} failed: {exc}") from None
        except InputError:
            self.close()
            raise

    def vent(self) -> VentOutcome:
        """Valve to exhaust, confirmed (see the module's docstring); VentUnconfirmed if not in `vent.timeout_s`."""
        self._running = False
        try:
            outcome = self._wait_vented(settle_s=0.0)
        finally:
            self.process.leave()
        return self._confirmed(outcome)

    def close(self) -> None:
        """Valve to vent (best effort) and release every board and claim; harmless twice."""
        self._running = False
        self.process.leave()
        self._close_boards()
        for held in self._claims.values():
            held.release()
        self._claims.clear()

    def read_channels(self) -> list[ChannelReading]:
        """Every configured input channel once, in volts and scaled; the valve stays at vent (`check-daq`)."""
        inputs = self.config.input
        angle_v, pressure_v = self._read_volts()
        reading = scale(self.config, angle_v, pressure_v)
        sensors = (
            ("angle", inputs.angle, angle_v, reading.angle_deg, "deg"),
            ("pressure", inputs.pressure, pressure_v, reading.pressure_kpa, "kPa"),
        )
        return [
            ChannelReading(name, sensor.channel, volts, value, unit, sensor.min_v <= volts <= sensor.max_v)
            for name, sensor, volts, value, unit in sensors
        ]

    # ---- the driver: what a subclass supplies -------------------------------------------

    def _open_boards(self) -> None:
        """Open the claimed boards, set their ranges and write the vent."""
        raise NotImplementedError

    def _close_boards(self) -> None:
        """Write the vent (best effort) and release the boards; harmless twice, and before `_open_boards`."""
        raise NotImplementedError

    def _write_valve(self, volts: float) -> None:
        raise NotImplementedError

    def _read_volts(self) -> tuple[float, float]:
        """(angle V, pressure V) now, the valve readback (`_readback_v`) with them."""
        raise NotImplementedError

    def _readback_v(self) -> float:
        """The valve line as the latest `_read_volts` read it; NaN if not wired."""
        raise NotImplementedError

    def _start_clock(self) -> None:
        """Tick 0 begins now."""
        raise NotImplementedError

    def _wait_next_tick(self) -> None:
        """After the tick's valve write: wait for the next tick; RigFault("overruns") past the late-tick limit."""
        raise NotImplementedError

    # ---- the rig's part, on boards ------------------------------------------------------

    def _begin_loop(self) -> None:
        self.process.leave()
        self._tick = 0

    def _first_reading(self) -> SensorReading:
        self.process.enter()
        self._start_clock()
        return self._read_checked(self.config.output.vent_v)

    def _hold(self, command_v: float) -> SensorReading:
        self._write_valve(command_v)
        self._wait_next_tick()
        self._tick += 1
        return self._read_checked(command_v)

    def _read_checked(self, valve_v: float) -> SensorReading:
        start = time.perf_counter()
        volts = self._read_volts()
        took_s = time.perf_counter() - start
        if took_s > self.config.sanity.read_timeout_s:
            raise RigFault(
                "reading_late",
                f"the input board took {took_s:.3f} s to answer a read (more than sanity.read_timeout_s = "
                f"{self.config.sanity.read_timeout_s:g} s) at t = {self._tick * self.dt_s:.3f} s",
            )
        return self.safety.reading(*volts, valve_v, self._tick)

    def _vent_polls(self) -> Iterator[VentProblem | tuple[float, float, bool] | None]:
        """Write the vent, again every `vent.rewrite_interval_s` whether or not the board answered, and read once a
        tick; a reading is fresh if it differs from the one before (a board that stopped converting repeats it)."""
        next_write, previous, last_fresh = 0.0, None, time.perf_counter()
        while True:
            if time.perf_counter() >= next_write:
                next_write = time.perf_counter() + self.config.vent.rewrite_interval_s
                try:
                    self._write_valve(self.config.output.vent_v)
                    self._vent_writes += 1
                except self.driver_error as exc:
                    yield VentProblem("board_not_answering", f"the vent command was refused ({exc})")
            time.sleep(self.dt_s)
            try:
                volts = self._read_volts()
            except self.driver_error as exc:
                yield VentProblem("board_not_answering", f"the inputs could not be read ({exc})")
                continue
            fresh, previous = previous is not None and volts != previous, volts
            if fresh:
                last_fresh = time.perf_counter()
            elif time.perf_counter() - last_fresh > self.config.sanity.frozen_after_s:
                yield VentProblem("board_not_answering", "the input board repeats its last reading")
            yield volts[1], self._readback_v(), fresh


def _json_safe(values: dict[str, Any]) -> dict[str, Any]:
    """NaN (a pressure that could not be read) as null, so the manifest stays strict JSON."""
    return {k: None if isinstance(v, float) and math.isnan(v) else v for k, v in values.items()}
