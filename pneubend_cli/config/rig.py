"""The settings every rig backend shares, so that scaling, limits and the confirmed vent mean the same on each.

`RigSafetyConfig` (`limits`, `sanity`, `vent`) is the serial section's base; `BoardRigConfig` adds an input
board (the sensors' channels and scaling, the valve readback) and an output board (the valve's channel and
vent voltage), the base of the `daq` and `nidaqmx` sections. Defaults describe the paper's rig (Sec. II.B):
a bend sensor through a converter giving 1 V at 0 deg and 20 deg/V, an SMC PSE540 pressure sensor (1-5 V
for 0-1 MPa), a Festo MPYE-5-M5-010B valve (0-10 V, 5 V neutral, 0 V full exhaust).
"""

from typing import Literal

from pydantic import Field, model_validator

from pneubend_cli.core.models import FieldsError, StrictModel

# Input and output ranges, by the names of CAIO's range constants (PM10 = ±10 V, P10 = 0-10 V, ...).
BoardRange = Literal["pm10", "pm5", "pm25", "p10", "p5"]
RANGE_LIMITS_V: dict[str, tuple[float, float]] = {
    "pm10": (-10.0, 10.0),
    "pm5": (-5.0, 5.0),
    "pm25": (-2.5, 2.5),
    "p10": (0.0, 10.0),
    "p5": (0.0, 5.0),
}


class SensorInputConfig(StrictModel):
    """One sensor on an input channel. Outside [min_v, max_v] the sensor is broken or miswired: a fault."""

    channel: int = Field(ge=0, le=15, description="Input channel on the input board")
    zero_v: float = Field(description="Sensor output at zero (0 deg, 0 kPa gauge): the zero offset")
    min_v: float = Field(description="Lowest voltage a working sensor gives")
    max_v: float = Field(description="Highest voltage a working sensor gives")

    @model_validator(mode="after")
    def _range_ordered(self) -> "SensorInputConfig":
        if not self.min_v < self.zero_v < self.max_v:
            raise FieldsError("expected min_v < zero_v < max_v", "min_v", "zero_v", "max_v")
        return self


class AngleInputConfig(SensorInputConfig):
    """Bend sensor: angle_deg = (volts - zero_v) * deg_per_v."""

    channel: int = Field(0, ge=0, le=15, description="Input channel of the sensor")
    zero_v: float = Field(1.0, description="Sensor output at 0 (deg or kPa)")
    deg_per_v: float = Field(20.0, gt=0, description="Scale of the bend sensor's output")
    min_v: float = Field(0.8, description="Lowest voltage a working sensor gives; below: fault")
    max_v: float = Field(5.6, description="Highest voltage a working sensor gives; above: fault")


class PressureInputConfig(SensorInputConfig):
    """Pressure sensor: pressure_kpa = (volts - zero_v) * kpa_per_v (SMC PSE540: 1-5 V for 0-1 MPa)."""

    channel: int = Field(1, ge=0, le=15, description="Input channel of the sensor")
    zero_v: float = Field(1.0, description="Sensor output at 0 (deg or kPa)")
    kpa_per_v: float = Field(250.0, gt=0, description="Scale of the pressure sensor's output")
    min_v: float = Field(0.8, description="Lowest voltage a working sensor gives; below: fault")
    max_v: float = Field(5.2, description="Highest voltage a working sensor gives; above: fault")


class InputBoardConfig(StrictModel):
    device: str = Field(
        "AIO000", min_length=1, max_length=31, description="Device name of the input board (CAIO: AIO000; NI: Dev1)"
    )
    range: BoardRange = Field("pm10", description="Input range of every channel (CAIO: AioSetAiRangeAll)")
    angle: AngleInputConfig = AngleInputConfig()
    pressure: PressureInputConfig = PressureInputConfig()
    valve_readback_channel: int | None = Field(
        None,
        ge=0,
        le=15,
        description="Input channel wired to the valve's command line, so a vent can be read back; null: not wired",
    )

    @model_validator(mode="after")
    def _channels_fit(self) -> "InputBoardConfig":
        if self.angle.channel == self.pressure.channel:
            raise FieldsError(
                f"angle and pressure are both on channel {self.angle.channel}", "angle.channel", "pressure.channel"
            )
        for name in ("angle", "pressure"):
            if self.valve_readback_channel == getattr(self, name).channel:
                raise FieldsError(
                    f"the valve readback and the {name} sensor are both on channel {self.valve_readback_channel}",
                    "valve_readback_channel",
                    f"{name}.channel",
                )
        low, high = RANGE_LIMITS_V[self.range]
        for name, sensor in (("angle", self.angle), ("pressure", self.pressure)):
            if not (low <= sensor.min_v and sensor.max_v <= high):
                raise FieldsError(
                    f"{name}: [{sensor.min_v}, {sensor.max_v}] V does not fit the {self.range} range",
                    "range",
                    f"{name}.min_v",
                    f"{name}.max_v",
                )
        return self


class OutputBoardConfig(StrictModel):
    device: str = Field(
        "AIO001", min_length=1, max_length=31, description="Device name of the output board (CAIO: AIO001; NI: Dev1)"
    )
    range: BoardRange = Field("pm10", description="Output range (CAIO: AioSetAoRangeAll); the valve takes 0-10 V")
    valve_channel: int = Field(0, ge=0, le=15, description="Output channel of the valve")
    vent_v: float = Field(0.0, description="Valve voltage that exhausts the chamber (MPYE-5: 0 V)")


class LimitsConfig(StrictModel):
    """Interlocks. A reading past a pressure or angle limit is a fault; a valve command is clamped to its limits."""

    pressure_max_kpa: float = Field(300.0, gt=0, description="Above this the run stops (fault)")
    angle_min_deg: float = Field(-3.0, description="Below this the run stops (fault)")
    angle_max_deg: float = Field(85.0, description="Above this the run stops (fault)")
    valve_min_v: float = Field(0.0, description="Valve commands are clamped to [valve_min_v, valve_max_v]")
    valve_max_v: float = Field(10.0, description="Valve commands are clamped to [valve_min_v, valve_max_v]")

    @model_validator(mode="after")
    def _ordered(self) -> "LimitsConfig":
        if not self.angle_min_deg < self.angle_max_deg:
            raise FieldsError("expected angle_min_deg < angle_max_deg", "angle_min_deg", "angle_max_deg")
        if not self.valve_min_v < self.valve_max_v:
            raise FieldsError("expected valve_min_v < valve_max_v", "valve_min_v", "valve_max_v")
        return self


class SanityConfig(StrictModel):
    """Sensor sanity: a working sensor's reading changes (noise, at least) while the valve is open."""

    stuck_after_s: float | None = Field(
        0.5, gt=0, description="A reading unchanged this long while the valve is open is a fault; null disables"
    )
    valve_open_band_v: float = Field(
        0.25, gt=0, description="The valve counts as open when its command is this far from the controller's neutral"
    )
    frozen_after_s: float = Field(
        0.2,
        gt=0,
        description="Both sensors unchanged, bit for bit, this long while the valve is open: the board stopped "
        "converting (a fault, whatever pacing.max_overruns allows)",
    )
    read_timeout_s: float = Field(
        0.1, gt=0, description="A read of the input board that takes longer than this is stale (a fault)"
    )


class VentConfig(StrictModel):
    """Venting: at the start of a run (reset), and on every end (completed, fault, Ctrl-C, error).

    The vent command is rewritten every `rewrite_interval_s` until the vent is confirmed: the
    pressure reads below `below_kpa` and, with `input.valve_readback_channel`, the valve line
    reads the vent voltage within `valve_tolerance_v`. Past `timeout_s` unconfirmed, the run
    ends `fault` with exit code 5 (check the rig by hand).
    """

    below_kpa: float = Field(5.0, gt=0, description="Venting is done once the pressure reads below this")
    timeout_s: float = Field(5.0, gt=0, description="Venting gives up confirming after this long (valve left at vent)")
    settle_s: float = Field(0.5, ge=0, description="Before a run, extra time at vent so the actuator comes to rest")
    rewrite_interval_s: float = Field(
        0.05, gt=0, description="Until confirmed, the vent command is written again this often"
    )
    valve_tolerance_v: float = Field(
        0.1, gt=0, description="The valve read back within this of output.vent_v counts as at vent"
    )


class RigSafetyConfig(StrictModel):
    """Interlocks, sensor sanity and venting: the part of a rig's settings every backend on hardware has."""

    limits: LimitsConfig = LimitsConfig()
    sanity: SanityConfig = SanityConfig()
    vent: VentConfig = VentConfig()

    @model_validator(mode="after")
    def _vent_below_limit(self) -> "RigSafetyConfig":
        if self.vent.below_kpa >= self.limits.pressure_max_kpa:
            raise FieldsError(
                "vent.below_kpa must be below limits.pressure_max_kpa", "vent.below_kpa", "limits.pressure_max_kpa"
            )
        return self


class BoardRigConfig(RigSafetyConfig):
    """A rig of analog boards: an input board reading both sensors, an output board driving the valve."""

    input: InputBoardConfig = InputBoardConfig()
    output: OutputBoardConfig = OutputBoardConfig()

    @model_validator(mode="after")
    def _valve_fits(self) -> "BoardRigConfig":
        low, high = RANGE_LIMITS_V[self.output.range]
        limits = self.limits
        if not (low <= limits.valve_min_v and limits.valve_max_v <= high):
            raise FieldsError(
                f"limits: valve [{limits.valve_min_v}, {limits.valve_max_v}] V is outside the "
                f"{self.output.range} range",
                "output.range",
                "limits.valve_min_v",
                "limits.valve_max_v",
            )
        if not self.limits.valve_min_v <= self.output.vent_v <= self.limits.valve_max_v:
            raise FieldsError(
                "output.vent_v must lie within [limits.valve_min_v, limits.valve_max_v]",
                "output.vent_v",
                "limits.valve_min_v",
                "limits.valve_max_v",
            )
        return self
