"""The serial link to a microcontroller rig: frames, checksums, messages (docs/serial-protocol.md says it whole).

A frame is

    0xA5 | type | seq | length | payload (length bytes) | CRC-16 (2 bytes, big-endian)

and a receiver that meets a bad CRC or an impossible length drops the sync byte and
searches for the next one, so a lost or corrupted byte costs only the frames it touched.
Both ends use this module: the host backend (backends/serial.py) and the board emulator
(hil/serial_emulator.py); the firmware in firmware/ implements the same frames in C.
"""

import binascii
import struct
from typing import NamedTuple

SYNC = 0xA5
MAX_PAYLOAD = 32
PROTOCOL_VERSION = 1
_HEADER = struct.Struct("<BBBB")  # sync, type, seq, length

# Host -> board
START = 0x01  # period_us u16, watchdog_ms u16: stream samples every period, valve at vent until commanded
COMMAND = 0x02  # tick u32 (the sample answered), valve_mv u16: the valve from the next tick on
VENT = 0x03  # valve to vent now (streaming goes on, so the host can watch the pressure fall)
STOP = 0x04  # stop streaming, valve to vent
PING = 0x05  # is a board there? It answers HELLO
HEARTBEAT = 0x06  # the host is alive (while it sends no COMMAND: waiting for the vent); no answer
# Board -> host
SAMPLE = 0x10  # see Sample
HELLO = 0x11  # version u8, streaming u8, board_id u16: after power-up or reset, and in answer to PING

START_PAYLOAD = struct.Struct("<HH")
COMMAND_PAYLOAD = struct.Struct("<IH")
SAMPLE_PAYLOAD = struct.Struct("<IHHHHHB")
HELLO_PAYLOAD = struct.Struct("<BBH")

# Sample flags
FLAG_STREAMING = 0x01
FLAG_WATCHDOG_VENTED = 0x02  # the board vented because the host went silent; latched until the next START
FLAG_VENTING = 0x04  # the valve is held at vent (VENT, STOP or the watchdog)


class Frame(NamedTuple):
    type: int
    seq: int
    payload: bytes


class Sample(NamedTuple):
    """One tick of the board: its sensor voltages (in 100 uV) and what it did with the valve."""

    tick: int  # the board's tick count since START
    angle_100uv: int  # bend sensor voltage, 0.1 mV units
    pressure_100uv: int  # pressure sensor voltage, 0.1 mV units
    valve_mv: int  # the valve voltage held during the tick that ended here
    late_commands: int  # ticks since START that began without the command answering the previous sample
    rx_errors: int  # frames from the host dropped for a bad CRC or length, since START
    flags: int


def crc16(data: bytes) -> int:
    """CRC-16/CCITT-FALSE (binascii's CRC-CCITT with initial value 0xFFFF)."""
    return binascii.crc_hqx(data, 0xFFFF)


def encode(kind: int, seq: int, payload: bytes = b"") -> bytes:
    if len(payload) > MAX_PAYLOAD:
        raise ValueError(f"payload of {len(payload)} bytes; at most {MAX_PAYLOAD}")
    body = bytes([kind, seq & 0xFF, len(payload)]) + payload
    return bytes([SYNC]) + body + crc16(body).to_bytes(2, "big")


def sample_of(frame: Frame) -> Sample | None:
    """The sample a well-formed SAMPLE frame carries; None for any other frame."""
    if frame.type != SAMPLE or len(frame.payload) != SAMPLE_PAYLOAD.size:
        return None
    return Sample(*SAMPLE_PAYLOAD.unpack(frame.payload))


class FrameReader:
    """Bytes in, frames out: `feed` whatever arrived, then take the complete frames.

    `dropped` counts the sync bytes given up on (a bad CRC or length): each is a frame,
    or the start of one, that was lost or corrupted on the way.
    """

    def __init__(self) -> None:
        self._buffer = bytearray()
        self.dropped = 0

    def feed(self, data: bytes) -> list[Frame]:
        self._buffer += data
        frames = []
        while True:
            start = self._buffer.find(SYNC)
            if start < 0:
                self._buffer.clear()
                return frames
            del self._buffer[:start]
            if len(self._buffer) < _HEADER.size:
                return frames
            _, kind, seq, length = _HEADER.unpack_from(self._buffer)
            if length > MAX_PAYLOAD:
                self._drop()
                continue
            end = _HEADER.size + length + 2
            if len(self._buffer) < end:
                return frames
            body = bytes(self._buffer[1 : end - 2])
            if crc16(body) != int.from_bytes(self._buffer[end - 2 : end], "big"):
                self._drop()
                continue
            frames.append(Frame(kind, seq, body[3:]))
            del self._buffer[:end]

    def _drop(self) -> None:
        self.dropped += 1
        del self._buffer[:1]
