"""Interlocks and sensor sanity for the rig, tick by tick; no clock here (time is ticks times dt).

Each reading is checked in this order, and the first failure is raised as a RigFault:
1. electrical range: a sensor's voltage outside what a working sensor gives (broken
   wire, short, wrong channel) -- checked first, since it makes the value meaningless;
2. frozen board: both sensors' voltages unchanged, bit for bit, for `frozen_after_s` of
   ticks on which the valve was open. Two live sensors behind a 16-bit converter show
   noise of several codes each; both holding every bit at once means the board or its
   driver stopped converting (a hung board, a dead emulator) and hands back its last
   values. It is checked apart from the pacing (`pacing.max_overruns`), and sooner than
   one stuck sensor, so the vent reaches a board that still answers;
3. stuck sensor: a voltage unchanged, bit for bit, for `stuck_after_s` of ticks on
   which the valve was open (a live sensor shows noise at least, and an open valve
   moves the actuator). Open means filling, or exhausting while there is pressure to
   exhaust: at rest at vent nothing moves, and a quiet sensor may legitimately hold;
4. limits: pressure above its maximum, angle outside its range.
Valve commands are clamped to their limits; a command that is not a number is a fault.
"""

import math

from pneubend_cli.backends.base import SensorReading
from pneubend_cli.config.rig import BoardRigConfig, SensorInputConfig
from pneubend_cli.config.serial import SerialConfig
from pneubend_cli.core.errors import RigFault


class SafetyMonitor:
    def __init__(self, config: BoardRigConfig | SerialConfig, dt_s: float, valve_neutral_v: float):
        self.config = config
        self.dt_s = dt_s
        self.valve_neutral_v = valve_neutral_v
        stuck_after_s = config.sanity.stuck_after_s
        self.stuck_ticks = None if stuck_after_s is None else max(1, math.ceil(stuck_after_s / dt_s))
        self.frozen_ticks = max(1, math.ceil(config.sanity.frozen_after_s / dt_s))
        self.restart()

    def restart(self) -> None:
        """A new run: forget the stuck counters, the clamp count and which sensors failed."""
        self.clamped_ticks = 0
        # Sensors whose last check failed; their readings should not confirm anything (venting, say).
        self.failed_sensors: set[str] = set()
        self._previous_v = {"angle": math.nan, "pressure": math.nan}
        self._unchanged_open = {"angle": 0, "pressure": 0}
        self._frozen_open = 0

    def command_v(self, valve_v: float) -> float:
        """The voltage to write for a controller command: clamped to the valve limits."""
        limits = self.config.limits
        if not math.isfinite(valve_v):
            raise RigFault("valve_command_invalid", f"valve command {valve_v!r} is not a number")
        clamped = min(max(valve_v, limits.valve_min_v), limits.valve_max_v)
        self.clamped_ticks += clamped != valve_v
        return clamped

    def reading(self, angle_v: float, pressure_v: float, valve_v: float, tick: int) -> SensorReading:
        """Scale a pair of voltages to a reading, after the checks; `valve_v` was held during the tick."""
        inputs = self.config.input
        self._check_electrical("angle", inputs.angle, angle_v, tick)
        self._check_electrical("pressure", inputs.pressure, pressure_v, tick)
        reading = scale(self.config, angle_v, pressure_v)
        band = self.config.sanity.valve_open_band_v
        filling = valve_v >= self.valve_neutral_v + band
        exhausting = valve_v <= self.valve_neutral_v - band and reading.pressure_kpa > self.config.vent.below_kpa
        self._check_frozen(angle_v, pressure_v, filling or exhausting, tick)
        self._check_stuck("angle", angle_v, filling or exhausting, tick)
        self._check_stuck("pressure", pressure_v, filling or exhausting, tick)
        limits = self.config.limits
        if reading.pressure_kpa > limits.pressure_max_kpa:
            raise RigFault(
                "pressure_over_limit",
                f"pressure {reading.pressure_kpa:.1f} kPa above the limit {limits.pressure_max_kpa:g} kPa "
                f"at t = {tick * self.dt_s:.3f} s",
            )
        if not limits.angle_min_deg <= reading.angle_deg <= limits.angle_max_deg:
            raise RigFault(
                "angle_out_of_limits",
                f"angle {reading.angle_deg:.1f} deg outside the limits [{limits.angle_min_deg:g}, "
                f"{limits.angle_max_deg:g}] deg at t = {tick * self.dt_s:.3f} s",
            )
        return reading

    def _check_electrical(self, name: str, sensor: SensorInputConfig, volts: float, tick: int) -> None:
        if not sensor.min_v <= volts <= sensor.max_v:
            self.failed_sensors.add(name)
            raise RigFault(
                "sensor_out_of_range",
                f"{name} sensor reads {volts:.3f} V on channel {sensor.channel}, outside its electrical range "
                f"[{sensor.min_v:g}, {sensor.max_v:g}] V (broken wire, short or wrong channel?) "
                f"at t = {tick * self.dt_s:.3f} s",
            )

    def _check_frozen(self, angle_v: float, pressure_v: float, valve_open: bool, tick: int) -> None:
        if angle_v != self._previous_v["angle"] or pressure_v != self._previous_v["pressure"]:
            self._frozen_open = 0
            return
        self._frozen_open += valve_open
        if self._frozen_open >= self.frozen_ticks:  # the sensors are not to blame: no failed_sensors
            raise RigFault(
                "readings_frozen",
                f"both sensors unchanged, bit for bit, for {self.frozen_ticks * self.dt_s:g} s with the valve open "
                f"(angle {angle_v:.4f} V, pressure {pressure_v:.4f} V): the input board stopped converting "
                f"at t = {tick * self.dt_s:.3f} s",
            )

    def _check_stuck(self, name: str, volts: float, valve_open: bool, tick: int) -> None:
        if volts != self._previous_v[name]:
            self._previous_v[name] = volts
            self._unchanged_open[name] = 0
            return
        self._unchanged_open[name] += valve_open
        if self.stuck_ticks is not None and self._unchanged_open[name] >= self.stuck_ticks:
            self.failed_sensors.add(name)
            raise RigFault(
                "sensor_stuck",
                f"{name} sensor stuck at {volts:.4f} V for {self.stuck_ticks * self.dt_s:g} s with the valve open "
                f"at t = {tick * self.dt_s:.3f} s",
            )


def scale(config: BoardRigConfig | SerialConfig, angle_v: float, pressure_v: float) -> SensorReading:
    """The sensors' linear scaling, volts to deg and kPa gauge."""
    angle, pressure = config.input.angle, config.input.pressure
    return SensorReading(
        (angle_v - angle.zero_v) * angle.deg_per_v,
        (pressure_v - pressure.zero_v) * pressure.kpa_per_v,
    )
