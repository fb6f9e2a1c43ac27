"""What the backends on hardware share: the loop's endings, the interlocks, the confirmed vent, claimed boards.

`RigBackend` is the Backend protocol on a rig: `reset` vents until at rest and reads tick
0; `step(u)` clamps u, has the rig hold it for a tick and checks the reading
(backends/safety.py); a RigFault stops the loop where it is raised and is kept for the
manifest. The `serial` backend builds on it; `BoardBackend` adds analog boards (`daq`:
CONTEC's CAIO, paced on the host; `nidaqmx`: paced by the board's sample clock), whose
subclass opens the boards, writes the valve, reads the inputs and waits for the next tick.

The boards are claimed before anything is written to them, so a second run on them is
refused (exit 2) naming the process that holds them. From any ending on only the vent
command is written until the next `reset`, and `vent` confirms it: a fresh reading (a
board that stopped converting repeats itself) of the pressure below `vent.below_kpa`
and, where the valve line is wired back to an input, that line at the vent voltage.
Until then the vent is rewritten every `vent.rewrite_interval_s`; past `vent.timeout_s`
`vent` raises VentUnconfirmed (exit 5). A failed pressure sensor confirms nothing.
docs/rig-safety.md says it whole.
"""

import math
import time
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


class RigBackend:
    """The Backend protocol on a rig; a subclass supplies how a tick is held and read (the methods raising
    NotImplementedError).

    Parameters
    ----------
    config : BoardRigConfig or SerialConfig
        The backend's section (`daq`, `nidaqmx`, `serial`).
    dt_s, valve_neutral_v : float
        The loop's tick and the controller's valve neutral.
    """

    name: ClassVar[str]
    extra_columns: ClassVar[tuple[str, ...]]
    _tick: int

    def __init__(self, config: BoardRigConfig | SerialConfig, dt_s: float, valve_neutral_v: float):
        self.config = config
        self.dt_s = dt_s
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

    def _wait_vented(self, settle_s: float) -> VentOutcome:
        """Vent and confirm it; confirmed once it has held for `settle_s`, or given up after `vent.timeout_s`."""
        raise NotImplementedError

    def _timing_report(self) -> dict[str, Any]:
        raise NotImplementedError

    # ---- helpers ------------------------------------------------------------------------

    def _vent_problem(
        self, pressure_v: float, readback_v: float = math.nan, vent_v: float = math.nan
    ) -> tuple[str, str] | None:
        """Why a fresh reading does not confirm the vent, as (reason, note); None if it does. `readback_v` is the
        valve line read back (NaN: not wired), `vent_v` the voltage it should read."""
        vent = self.config.vent
        if not self._pressure_trusted(pressure_v):
            return (
                "pressure_not_trusted",
                f"pressure sensor not trusted ({pressure_v:.3f} V): valve held at vent for the whole timeout",
            )
        if not math.isnan(readback_v) and abs(readback_v - vent_v) > vent.valve_tolerance_v:
            return (
                "valve_not_at_vent",
                f"the valve line reads {readback_v:.3f} V on channel {self.config.input.valve_readback_channel}, "
                f"not the vent's {vent_v:g} V",
            )
        pressure_kpa = scale(self.config, math.nan, pressure_v).pressure_kpa
        if pressure_kpa >= vent.below_kpa:
            return "pressure_above_threshold", self._still_pressurised(pressure_kpa)
        return None

    def _still_pressurised(self, pressure_kpa: float) -> str:
        vent = self.config.vent
        return (
            f"pressure still {pressure_kpa:.1f} kPa after {vent.timeout_s:g} s at vent (threshold {vent.below_kpa:g})"
        )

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
        super().__init__(config, dt_s, valve_neutral_v)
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
        self._vent_outcome = outcome
        if not outcome.reached:
            raise VentUnconfirmed(outcome.reason, outcome.note, outcome.pressure_kpa)
        return outcome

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

    def _wait_vented(self, settle_s: float) -> VentOutcome:
        """Write the vent and confirm it (the module's docstring), polling once a tick."""
        vent, output = self.config.vent, self.config.output
        start = time.perf_counter()
        next_write, writes = start, 0
        pressure = readback = math.nan
        previous, below_since, last_fresh = None, None, start
        reason, note = "board_not_answering", "no reading came back"
        while (now := time.perf_counter()) - start < vent.timeout_s:
            if now >= next_write:
                next_write = now + vent.rewrite_interval_s
                try:
                    self._write_valve(output.vent_v)
                    writes += 1
                except self.driver_error as exc:
                    reason, note = "board_not_answering", f"the vent command was refused ({exc})"
            time.sleep(self.dt_s)
            try:
                volts = self._read_volts()
            except self.driver_error as exc:
                reason, note, below_since = "board_not_answering", f"the inputs could not be read ({exc})", None
                continue
            fresh, previous = previous is not None and volts != previous, volts
            readback = self._readback_v()
            pressure = scale(self.config, *volts).pressure_kpa if self._pressure_trusted(volts[1]) else math.nan
            if not fresh:  # polled before the board converted again, or a board that stopped converting
                if time.perf_counter() - last_fresh > self.config.sanity.frozen_after_s:
                    reason, note, below_since = "board_not_answering", "the input board repeats its last reading", None
                continue
            last_fresh = time.perf_counter()
            problem = self._vent_problem(volts[1], readback, output.vent_v)
            if problem is not None:
                (reason, note), below_since = problem, None
                continue
            now = time.perf_counter()
            below_since = below_since or now
            if now - below_since >= settle_s:
                how = f"pressure read below {vent.below_kpa:g} kPa"
                if not math.isnan(readback):
                    how += f", valve line at {readback:.3f} V"
                return VentOutcome(True, pressure, now - start, how, None, readback, writes)
        return VentOutcome(False, pressure, time.perf_counter() - start, note, reason, readback, writes)


def _json_safe(values: dict[str, Any]) -> dict[str, Any]:
    """NaN (a pressure that could not be read) as null, so the manifest stays strict JSON."""
    return {k: None if isinstance(v, float) and math.isnan(v) else v for k, v in values.items()}
