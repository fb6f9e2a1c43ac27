"""An example pneubend backend: a toy pneumatic bending actuator, in plain Python.

It shows what a plug-in provides (see pneubend's docs/backends.md): a settings model,
a class that implements the Backend contract, and a `BackendPlugin` that the package's
entry point names. A backend for real hardware has the same shape: `reset` vents and
reads, `step` writes the valve, waits for the tick and reads, `vent` exhausts and waits
for the pressure to read low.

The toy: the valve's flow fills (above the neutral) or exhausts (below it) the chamber at
a rate proportional to the voltage's distance from neutral, the pressure follows that
flow with a first-order lag, and the angle follows the pressure through a gain and a
second first-order lag. No hysteresis, simulated time (it does not pace in real time).
"""

import math
import random

from pydantic import BaseModel, ConfigDict, Field

from pneubend_cli.backends.base import SensorReading, VentOutcome
from pneubend_cli.backends.plugin import BackendContext, BackendPlugin


class ToySettings(BaseModel):
    """The `example:` section of a config."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)

    fill_rate_kpa_per_s_v: float = Field(600.0, gt=0, description="Pressure rate per volt above the neutral")
    exhaust_rate_per_s_v: float = Field(2.0, gt=0, description="Fractional pressure loss per second per volt below")
    max_pressure_kpa: float = Field(400.0, gt=0, description="The supply: the chamber never exceeds it")
    angle_gain_deg_per_kpa: float = Field(0.25, gt=0, description="Steady-state bend per kPa")
    angle_time_constant_s: float = Field(0.05, gt=0, description="First-order lag from pressure to angle")
    noise_deg: float = Field(0.05, ge=0, description="Bend sensor noise, rms")
    vent_below_kpa: float = Field(2.0, gt=0, description="Venting is done below this")
    vent_timeout_s: float = Field(5.0, gt=0, description="Venting gives up after this (simulated) time")


class ToyBackend:
    """The Backend contract (pneubend_cli.backends.base) for the toy actuator."""

    name = "example"
    extra_columns = ("angle_true_deg",)

    def __init__(self, settings: ToySettings, context: BackendContext):
        self.settings = settings
        self.dt_s = context.dt_s
        self.neutral_v = context.valve_neutral_v
        self._rng = random.Random(0)
        self._pressure_kpa = self._angle_deg = 0.0

    def reset(self, seed: int) -> SensorReading:
        self._rng = random.Random(seed)
        self._pressure_kpa = self._angle_deg = 0.0
        return self._read()

    def step(self, valve_v: float) -> SensorReading:
        s = self.settings
        opening_v = valve_v - self.neutral_v
        if opening_v > 0:
            self._pressure_kpa += s.fill_rate_kpa_per_s_v * opening_v * self.dt_s
        else:
            self._pressure_kpa *= math.exp(s.exhaust_rate_per_s_v * opening_v * self.dt_s)
        self._pressure_kpa = min(self._pressure_kpa, s.max_pressure_kpa)
        target_deg = s.angle_gain_deg_per_kpa * self._pressure_kpa
        self._angle_deg += (target_deg - self._angle_deg) * (1 - math.exp(-self.dt_s / s.angle_time_constant_s))
        return self._read()

    def extra_values(self) -> tuple[float, ...]:
        return (self._angle_deg,)

    def vent(self) -> VentOutcome:
        s = self.settings
        ticks = round(s.vent_timeout_s / self.dt_s)
        for tick in range(1, ticks + 1):
            reading = self.step(0.0)
            if reading.pressure_kpa < s.vent_below_kpa:
                return VentOutcome(True, reading.pressure_kpa, tick * self.dt_s, "toy exhaust")
        return VentOutcome(False, reading.pressure_kpa, ticks * self.dt_s, "toy exhaust timed out")

    def run_report(self) -> dict:
        return {"toy": {"final_pressure_kpa": self._pressure_kpa}}

    def close(self) -> None:
        """Nothing to release (real hardware: vent, then close the port or the task)."""

    def _read(self) -> SensorReading:
        return SensorReading(self._angle_deg + self._rng.gauss(0.0, self.settings.noise_deg), self._pressure_kpa)


PLUGIN = BackendPlugin(ToyBackend, settings_model=ToySettings, simulated=True)
