"""What the emulated rig's board holds, read from the board's side: the valve command the output
board was last told (the shared file), the valve's driven voltage (looped back onto an input) and
the chamber pressure through the input board.
"""

import ctypes
import os
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import NamedTuple

from pneubend_cli.backends.caio import Caio, CaioError
from pneubend_cli.hil.emulator import LOOPBACK_CHANNEL
from pneubend_cli.hil.library import SHM_ENV, RigSharedMemory

__all__ = ["LOOPBACK_CHANNEL", "BoardReading", "read_board", "valve_command"]
PRESSURE_CHANNEL, KPA_PER_V, ZERO_V = 1, 250.0, 1.0  # the paper's pressure sensor: 1-5 V for 0-1 MPa
VENTED_KPA = 5.0  # a chamber below this reads as vented
POLL_S = 0.05
INPUTS = 16


class BoardReading(NamedTuple):
    valve_command_v: float
    valve_driven_v: float
    pressure_kpa: float


def valve_command(library: Path, shm: Path) -> tuple[float, int]:
    """(the valve command the output board holds, writes so far), from the emulator's side of the shared file."""
    shared = RigSharedMemory(library)
    shared.attach(shm)
    outputs, _, writes = shared.read_ao(1, 8)
    return outputs[0], writes


def read_board(library: Path, shm: Path, within_s: float = 20.0) -> BoardReading:
    """The board once it answers again (a resumed emulator catches up with the clock first), polled until
    the chamber reads below VENTED_KPA or `within_s` has passed; CaioError if it never answers in that time."""
    with _shared_file(shm):
        caio = Caio(str(library))
        volts = (ctypes.c_float * INPUTS)()
        deadline = time.monotonic() + within_s
        while True:
            try:
                board = caio.init("AIO000")
                break
            except CaioError:
                if time.monotonic() > deadline:
                    raise
                time.sleep(POLL_S)
        try:
            while True:
                caio.multi_ai(board, INPUTS, volts)
                pressure_kpa = (volts[PRESSURE_CHANNEL] - ZERO_V) * KPA_PER_V
                if pressure_kpa < VENTED_KPA or time.monotonic() > deadline:
                    break
                time.sleep(POLL_S)
        finally:
            caio.exit(board)
    return BoardReading(valve_command(library, shm)[0], float(volts[LOOPBACK_CHANNEL]), pressure_kpa)


@contextmanager
def _shared_file(shm: Path) -> Iterator[None]:
    """The emulated library's shared file set to `shm` (the library finds it by SHM_ENV) while the block runs."""
    previous = os.environ.get(SHM_ENV)
    os.environ[SHM_ENV] = str(shm)
    try:
        yield
    finally:
        if previous is None:
            del os.environ[SHM_ENV]
        else:
            os.environ[SHM_ENV] = previous
