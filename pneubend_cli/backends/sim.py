"""The `sim` backend: the digital twin of the paper's rig, stepped tick by tick or in compiled chunks."""

from typing import Any

import numpy as np

from pneubend_cli.backends.base import SensorReading, VentOutcome
from pneubend_cli.config.plant import PlantConfig
from pneubend_cli.plant import actuator
from pneubend_cli.plant.sensors import write_valve_v


class SimBackend:
    """Simulated actuator. Sensor noise comes from a NumPy generator seeded in `reset`.

    Each reading draws one (angle, pressure) pair of standard normals, so stepping tick
    by tick and running a compiled chunk (`draw_noise` then the experiment's compiled
    loop) consume the same stream and give identical results.
    """

    name = "sim"
    extra_columns = ("angle_true_deg", "pressure_true_kpa")
    # Venting holds the DAC's lowest voltage (full exhaust) until the reading is below this, or the timeout.
    VENT_BELOW_KPA = 2.0
    VENT_TIMEOUT_S = 5.0

    def __init__(self, config: PlantConfig, dt_s: float):
        self.config = config
        self.dt_s = dt_s
        self.params = actuator.plant_params(config)
        self._noise_scale = np.array([config.sensors.angle_noise_rms_deg, config.sensors.pressure_noise_rms_kpa])
        self.state = actuator.initial_state(self.params)
        self._rng = np.random.default_rng(0)
        self._truth = self._true_values()

    def reset(self, seed: int) -> SensorReading:
        self.state = actuator.initial_state(self.params)
        self._rng = np.random.default_rng(seed)
        self._truth = self._true_values()
        return self._read(self.draw_noise(1)[0])

    def step(self, valve_v: float) -> SensorReading:
        self._truth = self._true_values()
        actuator.advance(self.params, self.state, write_valve_v(self.params.sensors, valve_v), self.dt_s)
        return self._read(self.draw_noise(1)[0])

    def extra_values(self) -> tuple[float, ...]:
        """The true angle and pressure behind the reading the stepped tick acted on."""
        return self._truth

    def vent(self) -> VentOutcome:
        """Exhaust the twin's chamber in simulated time (instant in wall time)."""
        ticks = round(self.VENT_TIMEOUT_S / self.dt_s)
        for tick in range(1, ticks + 1):
            reading = self.step(self.params.sensors.dac_min_v)
            if reading.pressure_kpa < self.VENT_BELOW_KPA:
                return VentOutcome(True, reading.pressure_kpa, tick * self.dt_s, "simulated exhaust")
        return VentOutcome(False, reading.pressure_kpa, ticks * self.dt_s, "simulated exhaust timed out")

    def run_report(self) -> dict[str, Any]:
        """Nothing beyond the log: the twin keeps no time and has no interlocks."""
        return {}

    def close(self) -> None:
        """Nothing to release."""

    def draw_noise(self, ticks: int) -> np.ndarray:
        """Sensor noise for the next `ticks` readings: columns angle (deg) and pressure (kPa)."""
        return self._rng.standard_normal((ticks, 2)) * self._noise_scale

    def _true_values(self) -> tuple[float, float]:
        return (float(self.state[actuator.ANGLE_DEG]), float(self.state[actuator.PRESSURE_KPA]))

    def _read(self, noise: np.ndarray) -> SensorReading:
        angle, pressure = actuator.read_sensors(self.params, self.state, noise[0], noise[1])
        return SensorReading(angle, pressure)
