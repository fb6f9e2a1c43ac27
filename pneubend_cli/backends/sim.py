"""The `sim` backend: the digital twin of the paper's rig, stepped tick by tick or in compiled chunks."""

import numpy as np

from pneubend_cli.backends.base import SensorReading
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

    def __init__(self, config: PlantConfig, dt_s: float):
        self.config = config
        self.dt_s = dt_s
        self.params = actuator.plant_params(config)
        self._noise_scale = np.array([config.sensors.angle_noise_rms_deg, config.sensors.pressure_noise_rms_kpa])
        self.state = actuator.initial_state(self.params)
        self._rng = np.random.default_rng(0)

    def reset(self, seed: int) -> SensorReading:
        self.state = actuator.initial_state(self.params)
        self._rng = np.random.default_rng(seed)
        return self._read(self.draw_noise(1)[0])

    def step(self, valve_v: float) -> SensorReading:
        actuator.advance(self.params, self.state, write_valve_v(self.params.sensors, valve_v), self.dt_s)
        return self._read(self.draw_noise(1)[0])

    def extra_values(self) -> tuple[float, ...]:
        return (float(self.state[actuator.ANGLE_DEG]), float(self.state[actuator.PRESSURE_KPA]))

    def close(self) -> None:
        """Nothing to release; the twin needs no venting."""

    def draw_noise(self, ticks: int) -> np.ndarray:
        """Sensor noise for the next `ticks` readings: columns angle (deg) and pressure (kPa)."""
        return self._rng.standard_normal((ticks, 2)) * self._noise_scale

    def _read(self, noise: np.ndarray) -> SensorReading:
        angle, pressure = actuator.read_sensors(self.params, self.state, noise[0], noise[1])
        return SensorReading(angle, pressure)
