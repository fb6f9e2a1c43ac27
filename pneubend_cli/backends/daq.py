"""The `daq` backend: the paper's rig through CONTEC's CAIO boards, paced in real time, behind interlocks.

    open      load libcaio, claim the boards, open and reset them, set their ranges, valve to vent
    reset     vent until the pressure is low and the actuator at rest; start the clock (tick 0)
    step(u)   clamp u, write it, wait for the next deadline, read both sensors, check them
    vent      valve to exhaust, confirmed: rewritten until the pressure reads low (bounded)
    close     valve to vent, release the boards and the claim

The boards are claimed before anything is written to them (`backends.claim`): a second
process opening them while one runs is refused (bad input, exit 2) and says which
process holds them.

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

Timing per tick (lateness and compute time, in microseconds) goes to the log as this
backend's extra columns and, summarised, to the manifest through `run_report`.
"""

import ctypes
import math
import time
from typing import Any, NamedTuple

from pneubend_cli.backends.base import SensorReading, VentOutcome
from pneubend_cli.backends.caio import Caio, CaioError
from pneubend_cli.backends.claim import Claim, board_lock_path, claim
from pneubend_cli.backends.host_timing import measure_host, warn_if_host_too_slow
from pneubend_cli.backends.realtime import RealtimeProcess, TickClock
from pneubend_cli.backends.safety import SafetyMonitor, scale
from pneubend_cli.config.daq import DaqConfig
from pneubend_cli.core.errors import InputError, RigFault, VentUnconfirmed


class ChannelReading(NamedTuple):
    """What one configured input channel reads, for `check-daq`."""

    sensor: str
    channel: int
    volts: float
    value: float
    unit: str
    in_range: bool  # inside the sensor's electrical range


class DaqBackend:
    name = "daq"
    extra_columns = ("lateness_us", "compute_us")

    def __init__(self, config: DaqConfig, dt_s: float, valve_neutral_v: float):
        self.config = config
        self.dt_s = dt_s
        self.safety = SafetyMonitor(config, dt_s, valve_neutral_v)
        self.clock = TickClock(dt_s, config.pacing.spin_us * 1e-6)
        self.process = RealtimeProcess(config.pacing)
        self._caio = _load_library(config.library_path)
        inputs = config.input
        channels = (inputs.angle.channel, inputs.pressure.channel, inputs.valve_readback_channel)
        self._ai_count = max(c for c in channels if c is not None) + 1
        self._ai_volts = (ctypes.c_float * self._ai_count)()
        self._device_ids: dict[str, int] = {}
        self._claims: dict[str, Claim] = {}  # by device name
        self._running = False
        self._tick = 0
        self._fault: dict[str, str] | None = None
        self._vent_outcome: VentOutcome | None = None
        try:
            self._claim_boards()
            self._open_boards()
        except CaioError as exc:
            self.close()
            raise InputError(f"daq: setting up the boards through {config.library_path} failed: {exc}") from None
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
            self.clock.start()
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
            raise RuntimeError("step() before reset(): the daq backend starts each loop with reset()")
        try:
            command = self.safety.command_v(valve_v)
            self._write_valve(command)
            if self.clock.end_tick() and self.clock.missed_deadlines > self.config.pacing.max_overruns:
                raise RigFault(
                    "overruns",
                    f"{self.clock.missed_deadlines} ticks missed their deadline (more than "
                    f"pacing.max_overruns = {self.config.pacing.max_overruns}) by t = {self._tick * self.dt_s:.3f} s",
                )
            self.clock.wait_next()
            self._tick += 1
            return self._read_checked(command)
        except RigFault as fault:
            self._running = False
            raise self._record(fault) from None

    def extra_values(self) -> tuple[float, ...]:
        """(lateness_us, compute_us) of the tick just stepped."""
        return self.clock.last_us()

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
            "realtime": {**self.clock.summary(), "process": self.process.report},
            "safety": {"fault": self._fault, "valve_clamped_ticks": self.safety.clamped_ticks},
            "vent": _json_safe(self._vent_outcome._asdict()) if self._vent_outcome else None,
        }

    def close(self) -> None:
        """Valve to vent (best effort) and release every board; harmless twice."""
        self._running = False
        self.process.leave()
        output_id = self._device_ids.get(self.config.output.device)
        if output_id is not None:
            try:
                self._caio.single_ao(output_id, self.config.output.valve_channel, self.config.output.vent_v)
            except CaioError:
                pass  # the rig is gone; nothing more can be commanded
        for device_id in self._device_ids.values():
            try:
                self._caio.exit(device_id)
            except CaioError:
                pass
        self._device_ids.clear()
        for held in self._claims.values():
            held.release()
        self._claims.clear()

    # ---- pre-flight ---------------------------------------------------------------------

    def host_check(self, run_ticks: int) -> dict[str, Any]:
        """Before a run: measure this host's pacing and warn if it cannot keep the limit (host_timing)."""
        rehearsal = hasattr(self._caio._lib, "RigEmuAttach")  # the rig emulator's library, not CONTEC's
        timing = measure_host(self.dt_s, spin_s=self.config.pacing.spin_us * 1e-6)
        limit = self.config.pacing.max_overruns
        warning = warn_if_host_too_slow(timing, run_ticks, limit, "daq.pacing.max_overruns", rehearsal)
        return {**timing.as_dict(), "rehearsal": rehearsal, "warning": warning}

    def read_channels(self) -> list[ChannelReading]:
        """Every configured input channel once (AioSingleAiEx), in volts and scaled; the valve stays at vent."""
        inputs = self.config.input
        device_id = self._device_ids[inputs.device]
        angle_v = self._caio.single_ai(device_id, inputs.angle.channel)
        pressure_v = self._caio.single_ai(device_id, inputs.pressure.channel)
        reading = scale(self.config, angle_v, pressure_v)
        sensors = (
            ("angle", inputs.angle, angle_v, reading.angle_deg, "deg"),
            ("pressure", inputs.pressure, pressure_v, reading.pressure_kpa, "kPa"),
        )
        return [
            ChannelReading(name, sensor.channel, volts, value, unit, sensor.min_v <= volts <= sensor.max_v)
            for name, sensor, volts, value, unit in sensors
        ]

    # ---- helpers ------------------------------------------------------------------------

    def _claim_boards(self) -> None:
        try:
            rig = self._caio.rig_name()
        except OSError as exc:
            raise InputError(f"daq.library_path: {exc}") from None
        inputs, output = self.config.input, self.config.output
        for key, device in (("input", inputs.device), ("output", output.device)):
            if device not in self._claims:
                self._claims[device] = claim(board_lock_path(device, rig), f"daq.{key}.device {device!r}")

    def _open_boards(self) -> None:
        inputs, output = self.config.input, self.config.output
        for key, device in (("input", inputs.device), ("output", output.device)):
            if device in self._device_ids:
                continue  # one board for both
            try:
                self._device_ids[device] = self._caio.init(device)
            except CaioError as exc:
                raise InputError(f"daq.{key}.device {device!r}: cannot open it: {exc}") from None
            self._caio.reset_device(self._device_ids[device])
        self._caio.set_ao_range_all(self._device_ids[output.device], output.range)
        self._write_valve(output.vent_v)
        self._caio.set_ai_range_all(self._device_ids[inputs.device], inputs.range)

    def _write_valve(self, volts: float) -> None:
        output = self.config.output
        self._caio.single_ao(self._device_ids[output.device], output.valve_channel, volts)

    def _read_volts(self) -> tuple[float, float]:
        inputs = self.config.input
        self._caio.multi_ai(self._device_ids[inputs.device], self._ai_count, self._ai_volts)
        return self._ai_volts[inputs.angle.channel], self._ai_volts[inputs.pressure.channel]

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
                except CaioError as exc:
                    reason, note = "board_not_answering", f"the vent command was refused ({exc})"
            time.sleep(self.dt_s)
            try:
                volts = self._read_volts()
            except CaioError as exc:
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

    def _readback_v(self) -> float:
        channel = self.config.input.valve_readback_channel
        return math.nan if channel is None else self._ai_volts[channel]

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


def _load_library(path: str) -> Caio:
    try:
        return Caio(path)
    except OSError as exc:
        raise InputError(
            f"daq.library_path: cannot load {path!r} ({exc}); install CONTEC's CAIO driver for Linux or point "
            "daq.library_path at libcaio.so (to rehearse without the rig, see `pneubend emulate-rig --help`)"
        ) from None
    except AttributeError as exc:
        raise InputError(f"daq.library_path: {path!r} is not a CAIO library ({exc})") from None


def _json_safe(values: dict[str, Any]) -> dict[str, Any]:
    """NaN (a pressure that could not be read) as null, so the manifest stays strict JSON."""
    return {k: None if isinstance(v, float) and math.isnan(v) else v for k, v in values.items()}
