"""The serial board emulator: the twin at real time behind a pseudo-terminal, speaking the board's protocol.

It is the board of firmware/pneubend_serial (`pneubend emulate-rig CONFIG --kind serial`):
each tick of its timer advances the twin with the valve it holds and sends the tick's
SAMPLE; a COMMAND answering sample k applies from tick k+1 on, and a tick that begins
without it is late, counted by the board. With no valid frame for the START's watchdog_ms
it vents by itself and flags every later sample until the next START.
docs/serial-protocol.md says the rest: its converters and the faults it injects.
"""

import os
import time
import tty
from collections.abc import Callable
from typing import NamedTuple

from pneubend_cli.backends import serial_protocol as proto
from pneubend_cli.backends.realtime import RealtimeProcess
from pneubend_cli.config.daq import PacingConfig
from pneubend_cli.config.experiment import ExperimentConfig
from pneubend_cli.config.serial import SerialConfig
from pneubend_cli.hil.emulator import EmulatedTwin
from pneubend_cli.hil.faults import FaultPlan
from pneubend_cli.plant import actuator

ADC_FULL_SCALE_V = 6.6
DAC_FULL_SCALE_V = 10.0
CONVERTER_LEVELS = 4095  # 12 bits
BOARD_ID = 0x0E51  # the emulator's id in HELLO (the firmware sends its own)


class SerialEmulatorSummary(NamedTuple):
    ticks: int
    catch_up_ticks: int
    valve_v: float
    pressure_kpa: float
    late_commands: int
    rx_errors: int
    fault_injected: bool


class SerialBoardEmulator(EmulatedTwin):
    def __init__(
        self, config: ExperimentConfig, settings: SerialConfig, seed: int, fault: FaultPlan, say: Callable[[str], None]
    ):
        super().__init__(config, settings.input.angle, settings.vent_v, seed, fault)
        self.settings = settings
        self.say = say  # events (the watchdog, an injected fault) as they happen
        self._reader = proto.FrameReader()
        self._master = self._slave = -1
        self._seq = 0
        self.valve_v = settings.vent_v
        self._streaming = False
        self._tick = 0
        self._flags = 0
        self._late = 0
        self._rx_dropped_at_start = 0
        self._last_rx_ns = 0
        self._watchdog_ns = 0
        self._command: tuple[int, float] | None = None  # (tick answered, valve V), applied at the next tick
        self._fault_done = False
        self._vented_at: tuple[int, float] | None = None  # watchdog vent: (ns, kPa) until the pressure is low

    def open(self) -> str:
        """Compile the twin, open the pseudo-terminal and send HELLO; returns the terminal's path for the host."""
        self.compile()
        self._master, self._slave = os.openpty()
        tty.setraw(self._slave)  # bytes pass untouched until the host's pyserial configures the port itself
        os.set_blocking(self._master, False)
        self._send(proto.HELLO, proto.HELLO_PAYLOAD.pack(proto.PROTOCOL_VERSION, 0, BOARD_ID))
        return os.ttyname(self._slave)

    def run(self, should_stop: Callable[[], bool]) -> SerialEmulatorSummary:
        """Tick at real time until `should_stop()`."""
        period = round(self.dt_s * 1e9)
        process = RealtimeProcess(PacingConfig())
        process.enter()
        ticks = catch_up = 0
        next_tick = time.perf_counter_ns() + period
        try:
            while not should_stop():
                self._receive(time.perf_counter_ns())
                remaining = next_tick - time.perf_counter_ns()
                if remaining > 0:
                    time.sleep(min(remaining, period // 4) * 1e-9)  # wake to take commands as they come
                    continue
                now = time.perf_counter_ns()
                due = 1 + max(0, (now - next_tick) // period)
                for _ in range(due):
                    self.tick(now)
                ticks, catch_up = ticks + due, catch_up + due - 1
                next_tick += due * period
        finally:
            process.leave()
        return SerialEmulatorSummary(
            ticks,
            catch_up,
            self.valve_v,
            float(self.state[actuator.PRESSURE_KPA]),
            self._late,
            self._reader.dropped,
            self._fault_done or self._frozen_v is not None,
        )

    def tick(self, now_ns: int) -> None:
        """One tick of the board's timer: the watchdog, the valve, the twin, the sample."""
        if self._streaming and not self._flags & proto.FLAG_VENTING:  # venting already: nothing to do
            if now_ns - self._last_rx_ns > self._watchdog_ns:
                self._flags |= proto.FLAG_WATCHDOG_VENTED | proto.FLAG_VENTING
                self.valve_v = self.settings.vent_v
                self._command = None
                pressure = float(self.state[actuator.PRESSURE_KPA])
                self._vented_at = (now_ns, pressure)
                self.say(
                    f"watchdog: no frame from the host for {self._watchdog_ns / 1e6:g} ms at board tick "
                    f"{self._tick}: valve vented with the chamber at {pressure:.1f} kPa"
                )
        if self._command is not None and not self._flags & proto.FLAG_VENTING:
            # A late tick: it begins without the command answering the previous sample (the valve holds).
            # Before the loop's first command the host is waiting at vent, and nothing is late.
            self._late += self._command[0] < self._tick
            self.valve_v = self._command[1]
        if self._streaming:
            self.left_vent(self.valve_v, now_ns)
        actuator.advance(self.plant, self.state, self.valve_v, self.dt_s)
        self._report_vent(now_ns)
        if not self._streaming:
            return
        self._tick += 1
        if self.fault_due(now_ns) and self.fault.kind == "board-reset":
            self._fault_done = True
            self._restart()
            self.say(f"fault: the board restarted at board tick {self._tick} (valve to vent, HELLO sent)")
            return
        self._send_sample(now_ns)

    def close(self) -> None:
        for fd in (self._master, self._slave):
            if fd >= 0:
                os.close(fd)
        self._master = self._slave = -1

    # ---- the host's frames --------------------------------------------------------------

    def _receive(self, now_ns: int) -> None:
        try:
            data = os.read(self._master, 4096)
        except (BlockingIOError, OSError):  # nothing there, or no host has the terminal open
            return
        for frame in self._reader.feed(data):
            self._last_rx_ns = now_ns
            if frame.type == proto.PING:
                self._send(proto.HELLO, proto.HELLO_PAYLOAD.pack(proto.PROTOCOL_VERSION, self._streaming, BOARD_ID))
            elif frame.type == proto.START and len(frame.payload) == proto.START_PAYLOAD.size:
                _, watchdog_ms = proto.START_PAYLOAD.unpack(frame.payload)
                self._streaming, self._tick, self._flags, self._late = True, -1, 0, 0
                self._watchdog_ns = watchdog_ms * 1_000_000
                self._rx_dropped_at_start = self._reader.dropped
                self._command, self.valve_v = None, self.settings.vent_v
                self._left_vent_ns = None
            elif frame.type == proto.COMMAND and len(frame.payload) == proto.COMMAND_PAYLOAD.size:
                answered, valve_mv = proto.COMMAND_PAYLOAD.unpack(frame.payload)
                if self._streaming and not self._flags & proto.FLAG_VENTING:  # ignored while venting
                    self._command = (answered, _converted(valve_mv * 1e-3, DAC_FULL_SCALE_V))
            elif frame.type == proto.VENT:
                self._flags |= proto.FLAG_VENTING
                self.valve_v = self.settings.vent_v
            elif frame.type == proto.STOP:
                self._streaming, self._flags = False, 0
                self._command, self.valve_v = None, self.settings.vent_v

    # ---- the board's frames -------------------------------------------------------------

    def _send_sample(self, now_ns: int) -> None:
        voltages = self.voltages(now_ns, lambda text: self.say(f"{text} from board tick {self._tick}"))
        sample = proto.Sample(
            self._tick,
            round(_converted(voltages["angle"], ADC_FULL_SCALE_V) * 1e4),
            round(_converted(voltages["pressure"], ADC_FULL_SCALE_V) * 1e4),
            round(self.valve_v * 1e3),
            self._late,
            self._reader.dropped - self._rx_dropped_at_start,
            self._flags | proto.FLAG_STREAMING,
        )
        frame = bytearray(proto.encode(proto.SAMPLE, self._seq, proto.SAMPLE_PAYLOAD.pack(*sample)))
        self._seq = (self._seq + 1) & 0xFF
        if self.fault_due(now_ns) and self.fault.kind in ("drop-byte", "corrupt-frame") and not self._fault_done:
            self._fault_done = True
            if self.fault.kind == "drop-byte":
                del frame[6]
            else:
                frame[8] ^= 0x10
            self.say(f"fault: {self.fault.kind} in the sample of board tick {self._tick}")
        self._write(bytes(frame))

    def _send(self, kind: int, payload: bytes = b"") -> None:
        self._write(proto.encode(kind, self._seq, payload))
        self._seq = (self._seq + 1) & 0xFF

    def _write(self, data: bytes) -> None:
        try:
            os.write(self._master, data)
        except (BlockingIOError, OSError):
            pass  # nobody reads: a board's transmitter sends into the void

    def _restart(self) -> None:
        self._streaming, self._flags, self._command = False, 0, None
        self.valve_v = self.settings.vent_v
        self._reader = proto.FrameReader()
        self._send(proto.HELLO, proto.HELLO_PAYLOAD.pack(proto.PROTOCOL_VERSION, 0, BOARD_ID))

    def _report_vent(self, now_ns: int) -> None:
        if self._vented_at is None:
            return
        pressure = float(self.state[actuator.PRESSURE_KPA])
        if pressure < self.settings.vent.below_kpa:
            started_ns, _ = self._vented_at
            self._vented_at = None
            self.say(
                f"watchdog: chamber below {self.settings.vent.below_kpa:g} kPa {(now_ns - started_ns) / 1e9:.3f} s "
                "after the watchdog vented"
            )


def _converted(volts: float, full_scale_v: float) -> float:
    """What a 12-bit converter over [0, full_scale_v] makes of `volts`."""
    step = full_scale_v / CONVERTER_LEVELS
    return min(max(round(volts / step), 0), CONVERTER_LEVELS) * step
