"""What the backends on analog boards share: claimed boards, interlocks, the confirmed vent, the loop's endings.

    open      claim the boards (`backends.claim`), then open them through their driver, valve to vent
    reset     vent until the pressure is low and the actuator at rest; start the clock (tick 0)
    step(u)   clamp u, write it, wait for the next tick (the driver's pacing), read both sensors, check them
    vent      valve to exhaust, confirmed: rewritten until the pressure reads low (bounded)
    close     valve to vent, release the boards and the claim

`BoardBackend` holds all of it but the driver: a subclass (`daq`: CONTEC's CAIO, paced on
the host; `nidaqmx`: NI-DAQmx, paced by the board's sample clock) opens its boards, writes
the valve, reads the inputs and waits for the next tick.

The boards are claimed before anything is written to them: a second process opening
them while one runs is refused (bad input, exit 2) and says which process holds them.

The valve sits at vent from `open` until the loop's first `step`, and again from any
ending on; after a vent only the vent command is written until the next `reset`. A
fault (RigFault) stops the loop where it is raised; the experiment loop's ending then
calls `vent`, which writes the vent command and confirms it. Confirmed means a fresh
reading (one that differs from the one before in some channel: a board that stopped
converting repeats itself) of the pressure below `vent.below_kpa` and, where the valve
line is wired back to an input (`input.valve_readback_channel`), that line at the vent
voltage. Until then the vent is written again every `vent.rewrite_interval_s`, whether
or not the board answered the last time, for `vent.timeout_s`; past that, `vent`
raises VentUnconfirmed (the run ends with exit code 5: check the rig by hand). After a
fault of the pressure sensor its readings are not trusted to confirm venting: the valve
is held at vent for the whole timeout, and the vent is unconfirmed.
"""

import math
import time
from typing import Any, ClassVar, NamedTuple

from pneubend_cli.backends.base import SensorReading, VentOutcome
from pneubend_cli.backends.claim import Claim, board_lock_path, claim
from pneubend_cli.backends.realtime import RealtimeProcess
from pneubend_cli.backends.safety import SafetyMonitor, scale
from pneubend_cli.config.rig import BoardRigConfig
from pneubend_cli.core.errors import InputError, RigFault, VentUnconfirmed


class ChannelReading(NamedTuple):
    """What one configured input channel reads, for `check-daq`."""

    sensor: str
    channel: int
    volts: float
    value: float
    unit: str
    in_range: bool  # inside the sensor's electrical range


class BoardBackend:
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

    name: ClassVar[str]
    extra_columns: ClassVar[tuple[str, ...]]
    driver_error: ClassVar[type[RigFault]]  # what the driver raises when a call fails

    def __init__(self, config: BoardRigConfig, dt_s: float, valve_neutral_v: float, process: RealtimeProcess):
        self.config = config
        self.dt_s = dt_s
        self.safety = SafetyMonitor(config, dt_s, valve_neutral_v)
        self.process = process
        self._claims: dict[str, Claim] = {}  # by device name
        self._running = False
        self._tick = 0
        self._fault: dict[str, str] | None = None
        self._vent_outcome: VentOutcome | None = None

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

    # ---- the Backend protocol -----------------------------------------------------------

    def reset(self, seed: int) -> SensorReading:
        """Vent until at rest, then take tick 0's reading. `seed` is unused: the rig's noise is its own."""
        self.process.leave()
        self.safety.restart()
        self._fault, self._vent_outcome, self._tick = None, None, 0
        outcome = None
        try:
            outcome = self._wait_vented(settle_s=self.config.vent.settle_s)
            if not outcome.reached:
                raise RigFault("not_at_rest", f"before the run: {outcome.note}")
            self.process.enter()
            self._start_clock()
            reading = self._read_checked(self.config.output.vent_v)
        except RigFault as fault:
            self._record(fault)
            if outcome is not None and not outcome.reached:
                self._vent_outcome = outcome  # it has just been vented as long as venting may take
            else:
                self.vent()  # the loop never started, so no loop will vent: do it here
            raise fault from None
        self._running = True
        return reading

    def step(self, valve_v: float) -> SensorReading:
        if not self._running:
            raise RuntimeError(f"step() before reset(): the {self.name} backend starts each loop with reset()")
        try:
            command = self.safety.command_v(valve_v)
            self._write_valve(command)
            self._wait_next_tick()
            self._tick += 1
            return self._read_checked(command)
        except RigFault as fault:
            self._running = False
            raise self._record(fault) from None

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

    def run_report(self) -> dict[str, Any]:
        return {
            "realtime": {**self._timing_report(), "process": self.process.report},
            "safety": {"fault": self._fault, "valve_clamped_ticks": self.safety.clamped_ticks},
            "vent": _json_safe(self._vent_outcome._asdict()) if self._vent_outcome else None,
        }

    def close(self) -> None:
        """Valve to vent (best effort) and release every board and claim; harmless twice."""
        self._running = False
        self.process.leave()
        self._close_boards()
        for held in self._claims.values():
            held.release()
        self._claims.clear()

    # ---- pre-flight ---------------------------------------------------------------------

    def read_channels(self) -> list[ChannelReading]:
        """Every configured input channel once, in volts and scaled; the valve stays at vent."""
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

    def _timing_report(self) -> dict[str, Any]:
        raise NotImplementedError

    # ---- helpers ------------------------------------------------------------------------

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
        """Write the vent and confirm it (the module's docstring), polling once a tick; confirmed once it has
        held for `settle_s`, or given up after `vent.timeout_s`."""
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
            trusted = self._pressure_trusted(volts[1])
            pressure = scale(self.config, *volts).pressure_kpa if trusted else math.nan
            if not fresh:  # polled before the board converted again, or a board that stopped converting
                if time.perf_counter() - last_fresh > self.config.sanity.frozen_after_s:
                    reason, note, below_since = "board_not_answering", "the input board repeats its last reading", None
                continue
            last_fresh = time.perf_counter()
            problem = self._vent_problem(volts[1], pressure, readback)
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

    def _pressure_trusted(self, pressure_v: float) -> bool:
        sensor = self.config.input.pressure
        return "pressure" not in self.safety.failed_sensors and sensor.min_v <= pressure_v <= sensor.max_v

    def _vent_problem(self, pressure_v: float, pressure_kpa: float, readback_v: float) -> tuple[str, str] | None:
        """Why this reading does not confirm the vent, as (reason, note); None if it does."""
        vent, vent_v = self.config.vent, self.config.output.vent_v
        if math.isnan(pressure_kpa):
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
        if pressure_kpa >= vent.below_kpa:
            return (
                "pressure_above_threshold",
                f"pressure still {pressure_kpa:.1f} kPa after {vent.timeout_s:g} s at vent "
                f"(threshold {vent.below_kpa:g})",
            )
        return None

    def _record(self, fault: RigFault) -> RigFault:
        self._fault = {"kind": fault.kind, "message": str(fault), "t_s": round(self._tick * self.dt_s, 6)}
        return fault


def _json_safe(values: dict[str, Any]) -> dict[str, Any]:
    """NaN (a pressure that could not be read) as null, so the manifest stays strict JSON."""
    return {k: None if isinstance(v, float) and math.isnan(v) else v for k, v in values.items()}
