"""The `serial` backend: a microcontroller rig on a serial port (docs/serial-protocol.md, firmware/).

The board streams one sample per tick from its own timer (the board keeps the period) and
applies the valve command the host sends in answer; it vents by itself when the host goes
silent for `watchdog_ms`. Scaling, limits, sensor sanity and venting mean what they mean
for every rig (config/rig.py); the defaults describe the same sensors and valve.
"""

from pydantic import Field, model_validator

from pneubend_cli.config.rig import AngleInputConfig, PressureInputConfig, RigSafetyConfig
from pneubend_cli.core.models import FieldsError, StrictModel


class SerialInputConfig(StrictModel):
    """The board's analog inputs; `channel` is the analog pin (A0, A1, ...) the sensor is wired to."""

    angle: AngleInputConfig = AngleInputConfig()
    pressure: PressureInputConfig = PressureInputConfig()


class SerialLinkConfig(StrictModel):
    baud_rate: int = Field(1_000_000, ge=9600, description="Bits per second (a 500 Hz stream needs about 250 000)")
    open_timeout_s: float = Field(2.0, gt=0, description="How long the board may take to answer when the port opens")
    sample_timeout_s: float = Field(
        0.05, gt=0, description="No valid sample for this long mid-run: the link is lost (fault)"
    )
    max_lost_samples: int = Field(
        20, ge=0, description="Samples lost to a corrupted or missing frame tolerated in one run"
    )
    watchdog_ms: int = Field(
        100, ge=10, le=10_000, description="The board vents by itself when no valid frame arrives for this long"
    )


class SerialConfig(RigSafetyConfig):
    port: str = Field("/dev/ttyACM0", min_length=1, description="The board's serial device")
    link: SerialLinkConfig = SerialLinkConfig()
    input: SerialInputConfig = SerialInputConfig()
    vent_v: float = Field(0.0, description="Valve voltage that exhausts the chamber (MPYE-5: 0 V)")
    max_late_ticks: int = Field(
        10, ge=0, description="Ticks that began on the board before their command arrived, tolerated in one run"
    )

    @model_validator(mode="after")
    def _consistent(self) -> "SerialConfig":
        if self.input.angle.channel == self.input.pressure.channel:
            raise FieldsError("angle and pressure are on the same pin", "input.angle.channel", "input.pressure.channel")
        if not self.limits.valve_min_v <= self.vent_v <= self.limits.valve_max_v:
            raise FieldsError("vent_v must lie within the valve limits", "vent_v", "limits.valve_min_v")
        if not (0 <= self.limits.valve_min_v and self.limits.valve_max_v <= 65.535):
            raise FieldsError("the valve's limits must lie within 0-65.535 V (millivolts, 16 bits)", "limits")
        return self
