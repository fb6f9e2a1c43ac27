"""The faults the rig emulators can inject (a sensor's; the serial link's and its board's), and the watchdog's
time: apart from the emulators, so the command line names them cheaply."""

from typing import Annotated, Literal, NamedTuple, get_args

from pydantic import Field

FaultKind = Literal["none", "over-range", "stuck"]
SensorName = Literal["angle", "pressure"]
FaultDelay = Annotated[float, Field(ge=0, allow_inf_nan=False)]  # s after the valve first leaves vent


class FaultPlan(NamedTuple):
    kind: FaultKind = "none"
    sensor: SensorName = "pressure"
    after_s: FaultDelay = 0.0


# The output board's watchdog: the valve vents once the host has written nothing for this long (s).
WatchdogTime = Annotated[float, Field(gt=0, le=60, allow_inf_nan=False)]
DEFAULT_WATCHDOG_S = 0.2

LinkFaultKind = Literal["drop-byte", "corrupt-frame", "board-reset"]
LINK_FAULTS = get_args(LinkFaultKind)
# Every fault `emulate-rig --fault` can name; the link's only with --kind serial.
AnyFaultKind = Literal[get_args(FaultKind) + LINK_FAULTS]  # type: ignore[valid-type]
EmulatorKind = Literal["caio", "nidaqmx", "serial"]
