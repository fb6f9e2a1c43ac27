"""The `serial` backend: a microcontroller rig over a serial port, paced by the board's timer.

    open      open the port (pyserial), PING until the board answers HELLO
    reset     START: the board streams a sample every tick, valve at vent; wait until vented, at rest
    step(u)   clamp u, send it as the COMMAND answering the latest sample, read the next sample, check it
    vent      VENT, then watch the pressure fall below the threshold (bounded)
    close     STOP (valve to vent), close the port

The host never sleeps to a deadline: it blocks on the next sample, and late ticks are
counted on the board's clock (`late_commands`). docs/serial-protocol.md says it whole,
timing and faults included.
"""

import math
import os
import select
import time
from collections.abc import Iterator
from typing import Any

import serial

from pneubend_cli.backends import serial_protocol as proto
from pneubend_cli.backends.base import SensorReading, VentOutcome
from pneubend_cli.backends.board import RigBackend, VentProblem
from pneubend_cli.backends.claim import board_lock_path, claim
from pneubend_cli.backends.realtime import host_check
from pneubend_cli.config.serial import SerialConfig
from pneubend_cli.core.errors import InputError, RigFault


class SerialBackend(RigBackend):
    name = "serial"
    extra_columns = ("board_tick", "late_commands")
    config: SerialConfig

    def __init__(self, config: SerialConfig, dt_s: float, valve_neutral_v: float):
        super().__init__(config, dt_s, valve_neutral_v, config.vent_v)
        self._reader = proto.FrameReader()
        self._seq = 0
        self._sample: proto.Sample | None = None
        self._counts = {"samples": 0, "lost_samples": 0, "stale_samples": 0}
        # One run on a board at a time: the port is claimed before it is opened, so a refusal writes nothing to it.
        self._claim = claim(board_lock_path(os.path.realpath(config.port), ""), f"serial.port {config.port!r}")
        try:
            self._port = serial.Serial(config.port, config.link.baud_rate, timeout=0)
        except (serial.SerialException, ValueError) as exc:
            self._claim.release()
            raise InputError(f"serial.port {config.port!r}: cannot open it ({exc})") from None
        try:
            self.hello = self._handshake()
        except InputError:
            self._port.close()
            self._claim.release()
            raise

    @property
    def _tick(self) -> int:
        return self._sample.tick if self._sample else 0

    def extra_values(self) -> tuple[float, ...]:
        """(board_tick, late_commands) of the latest sample."""
        if self._sample is None:
            return math.nan, math.nan
        return float(self._sample.tick), float(self._sample.late_commands)

    def vent(self) -> VentOutcome:
        """VENT, then wait until the pressure reads below `vent.below_kpa`; VentUnconfirmed if not in
        `vent.timeout_s` (the board's watchdog vents it by itself once the host is silent)."""
        self._running = False
        try:
            if self._fault is not None and self._fault["kind"] == "board_reset":
                # A restarted board holds the valve at vent but streams nothing: START it to watch the pressure.
                self._start_stream()
            self._send(proto.VENT)
            outcome = self._wait_vented(0.0)
        except (serial.SerialException, OSError) as exc:
            outcome = VentOutcome(False, math.nan, 0.0, f"could not command the vent: {exc}", "board_not_answering")
        return self._confirmed(outcome)

    def close(self) -> None:
        """STOP (the board vents) and close the port; harmless twice."""
        self._running = False
        if self._port.is_open:
            try:
                self._send(proto.STOP)
                self._port.flush()
            except (serial.SerialException, OSError):
                pass  # the board is gone; its watchdog vents
            self._port.close()
        self._claim.release()

    def host_check(self, run_ticks: int) -> dict[str, Any]:
        """Before a run: the board keeps the period, but the host must answer every tick; warn if it cannot."""
        rehearsal = os.path.realpath(self.config.port).startswith("/dev/pts/")  # a pseudo-terminal: the emulator
        stalls = (
            f" (a stall past serial.link.watchdog_ms = {self.config.link.watchdog_ms} is vented by the board: "
            "--set serial.link.watchdog_ms=5000)"
        )
        return host_check(self.dt_s, run_ticks, self.config.max_late_ticks, "serial.max_late_ticks", rehearsal, stalls)

    # ---- the rig's part, over the link --------------------------------------------------

    def _begin_loop(self) -> None:
        """START the board's stream (it holds the valve at vent)."""
        self._counts = dict.fromkeys(self._counts, 0)
        self._port.reset_input_buffer()
        self._reader = proto.FrameReader()
        self._start_stream()

    def _first_reading(self) -> SensorReading:
        return self._checked(self._sample, self.config.vent_v)

    def _hold(self, command_v: float) -> SensorReading:
        """Send `command_v` as the COMMAND answering the latest sample, then read the next sample."""
        self._send(proto.COMMAND, proto.COMMAND_PAYLOAD.pack(self._sample.tick, round(command_v * 1000)))
        sample = self._next_sample()
        if sample.late_commands > self.config.max_late_ticks:
            raise RigFault(
                "overruns",
                f"{sample.late_commands} ticks began on the board before their command arrived (more than "
                f"max_late_ticks = {self.config.max_late_ticks}) by board tick {sample.tick}",
            )
        return self._checked(sample, command_v)

    def _timing_report(self) -> dict[str, Any]:
        board = self._sample
        return {
            "serial": {
                "port": self.config.port,
                "pacing": "board timer",
                **self._counts,
                "late_commands": board.late_commands if board else None,
                "board_rx_errors": board.rx_errors if board else None,
                "host_rx_dropped": self._reader.dropped,
            }
        }

    # ---- helpers ------------------------------------------------------------------------

    def _handshake(self) -> tuple[int, int, int]:
        """(version, streaming, board id) from the board's HELLO; an InputError if none comes in time."""
        deadline = time.monotonic() + self.config.link.open_timeout_s
        next_ping = 0.0
        while time.monotonic() < deadline:
            if time.monotonic() >= next_ping:
                self._send(proto.PING)
                next_ping = time.monotonic() + 0.2
            for frame in self._frames(0.05):
                if frame.type == proto.HELLO and len(frame.payload) == proto.HELLO_PAYLOAD.size:
                    hello = proto.HELLO_PAYLOAD.unpack(frame.payload)
                    if hello[0] != proto.PROTOCOL_VERSION:
                        raise InputError(
                            f"serial.port {self.config.port!r}: the board speaks protocol version {hello[0]}, "
                            f"this pneubend version {proto.PROTOCOL_VERSION}: flash the firmware shipped with it"
                        )
                    return hello
        raise InputError(
            f"serial.port {self.config.port!r}: no pneubend board answered within "
            f"{self.config.link.open_timeout_s:g} s (wrong port or baud rate, or no firmware?)"
        )

    def _start_stream(self) -> None:
        self._send(proto.START, proto.START_PAYLOAD.pack(round(self.dt_s * 1e6), self.config.link.watchdog_ms))

    def _send(self, kind: int, payload: bytes = b"") -> None:
        self._port.write(proto.encode(kind, self._seq, payload))
        self._seq = (self._seq + 1) & 0xFF

    def _frames(self, wait_s: float) -> list[proto.Frame]:
        """The frames complete now, waiting up to `wait_s` for the first bytes if none are buffered."""
        if not self._port.in_waiting and wait_s > 0:
            select.select([self._port.fileno()], [], [], wait_s)
        return self._reader.feed(self._port.read(self._port.in_waiting or 1))

    def _next_sample(self) -> proto.Sample:
        """The newest sample after the current one; samples queued behind it are skipped (counted stale)."""
        timeout_s = self.config.link.sample_timeout_s
        deadline = time.monotonic() + timeout_s
        newest, skipped = None, 0
        while newest is None or self._port.in_waiting:
            remaining = deadline - time.monotonic()
            if newest is None and remaining <= 0:
                raise RigFault("link_lost", f"no valid sample from the board for {timeout_s:g} s")
            for frame in self._frames(max(remaining, 0.0) if newest is None else 0.0):
                sample = self._sample_of(frame)
                if sample is not None and sample.tick > self._sample.tick:
                    skipped += newest is not None
                    newest = sample
        self._counts["stale_samples"] += skipped
        self._counts["lost_samples"] += newest.tick - self._sample.tick - 1 - skipped
        self._counts["samples"] += 1
        if self._counts["lost_samples"] > self.config.link.max_lost_samples:
            raise RigFault(
                "link_lost",
                f"{self._counts['lost_samples']} samples lost on the link (more than link.max_lost_samples = "
                f"{self.config.link.max_lost_samples}) by board tick {newest.tick}",
            )
        self._sample = newest
        return newest

    def _sample_of(self, frame: proto.Frame) -> proto.Sample | None:
        """A SAMPLE frame's sample; a HELLO mid-stream means the board restarted (a fault)."""
        if frame.type == proto.HELLO:
            raise RigFault("board_reset", "the board restarted mid-run (it sent HELLO); its valve output is at reset")
        sample = proto.sample_of(frame)
        if sample is not None and sample.flags & proto.FLAG_WATCHDOG_VENTED:
            raise RigFault(
                "board_watchdog",
                f"the board vented on its watchdog: no frame from the host for {self.config.link.watchdog_ms} ms",
            )
        return sample

    def _checked(self, sample: proto.Sample, valve_v: float) -> SensorReading:
        return self.safety.reading(sample.angle_100uv * 1e-4, sample.pressure_100uv * 1e-4, valve_v, sample.tick)

    def _vent_polls(self) -> Iterator[VentProblem | tuple[float, float, bool] | None]:
        """Heartbeats (no commands while venting: the board's watchdog needs them) and the stream's newest sample."""
        heartbeat_s = self.config.link.watchdog_ms * 1e-3 / 4
        next_heartbeat = 0.0
        while True:
            if time.perf_counter() >= next_heartbeat:
                self._send(proto.HEARTBEAT)
                next_heartbeat = time.perf_counter() + heartbeat_s
            frames = self._frames(min(self.config.link.sample_timeout_s, heartbeat_s))
            # While venting every sample counts, whatever the board's flags (a watchdog vent is a vent).
            samples = [s for s in map(proto.sample_of, frames) if s is not None]
            if not samples:
                yield VentProblem("board_not_answering", "no sample from the board")
                continue
            self._sample = samples[-1]
            yield self._sample.pressure_100uv * 1e-4, math.nan, True
