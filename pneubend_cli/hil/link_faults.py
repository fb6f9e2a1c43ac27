"""Faults of a serial link and its board, which the serial board emulator injects besides the sensors' faults."""

from typing import Literal, get_args

from pneubend_cli.hil.faults import FaultKind

LinkFaultKind = Literal["drop-byte", "corrupt-frame", "board-reset"]
LINK_FAULTS = get_args(LinkFaultKind)
# Every fault `emulate-rig --fault` can name; the link's only with --kind serial.
AnyFaultKind = Literal[get_args(FaultKind) + LINK_FAULTS]  # type: ignore[valid-type]
EmulatorKind = Literal["caio", "nidaqmx", "serial"]
