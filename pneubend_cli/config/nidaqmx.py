"""The `nidaqmx` backend's settings: the rig through an NI-DAQmx multifunction board, paced by its sample clock.

The boards, sensors, limits and vent are the shared rig settings (config/rig.py), with
NI's device names (NI MAX names a board Dev1, Dev2, ...): `input.angle.channel` 0 is
`Dev1/ai0`, `output.valve_channel` 0 is `Dev1/ao0`, and a range is the channel's
minimum and maximum voltage (`pm10`: -10 to 10 V).
"""

from pydantic import Field

from pneubend_cli.config.rig import BoardRigConfig, InputBoardConfig, OutputBoardConfig

DEFAULT_DEVICE = "Dev1"


class NidaqmxInputConfig(InputBoardConfig):
    device: str = Field(DEFAULT_DEVICE, min_length=1, max_length=31, description="NI-DAQmx device of the inputs")


class NidaqmxOutputConfig(OutputBoardConfig):
    device: str = Field(DEFAULT_DEVICE, min_length=1, max_length=31, description="NI-DAQmx device of the valve")


class NidaqmxConfig(BoardRigConfig):
    input: NidaqmxInputConfig = NidaqmxInputConfig()
    output: NidaqmxOutputConfig = NidaqmxOutputConfig()
    max_late_ticks: int = Field(
        10, ge=0, description="Sample clocks the host missed (the driver's isLate), tolerated in one run"
    )
    sample_clock_timeout_s: float = Field(
        0.1, gt=0, le=10, description="Waiting this long for the next sample clock is a driver error (a fault)"
    )
