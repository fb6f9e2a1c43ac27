"""The `sim` backend: the digital twin of the paper's rig, stepped tick by tick or in compiled chunks."""

from typing import Any

import numpy as np

from pneubend_cli.backends import twin_ticks
from pneubend_cli.backends.base import SensorReading, VentOutcome
from pneubend_cli.config.plant import PlantConfig
from pneubend_cli.control.cascade import initial_controller_state
from pneubend_cli.core.log_schema import LOG_COLUMNS
from pneubend_cli.plant import actuator
from pneubend_cli.plant.sensors import draw_noise


class SimBackend:
    """Simulated actuator. Sensor noise comes from a NumPy generator seeded in `reset`.

    Each reading draws one (angle, pressure) pair of standard normals, so stepping tick
    by tick and running a compiled chunk (the `CompiledChunks` fast path, which draws a
    chunk's noise at once) consume the same stream and give identical results.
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
        self._noise_rms = np.array([config.sensors.angle_noise_rms_deg, config.sensors.pressure_noise_rms_kpa])
        self.state = actuator.initial_state(self.params)
        self._rng = np.random.default_rng(0)
        self._truth = self._true_values()

    def reset(self, seed: int) -> SensorReading:
        self.state = actuator.initial_state(self.params)
        self._rng = np.random.default_rng(seed)
        self._truth = self._true_values()
        noise = self._draw_noise(1)[0]
        return SensorReading(*actuator.read_sensors(self.params, self.state, noise[0], noise[1]))

    def step(self, valve_v: float) -> SensorReading:
        self._truth = self._true_values()
        noise = self._draw_noise(1)[0]
        return SensorReading(*twin_ticks.plant_tick(self.params, self.state, valve_v, self.dt_s, noise[0], noise[1]))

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

    # ---- the CompiledChunks fast path ---------------------------------------------------

    def closed_loop_chunk(self, params, state, reading, reference_deg, log, start, stop):
        """Ticks [start, stop) of the closed loop in compiled code, as `step` would run them."""
        noise = self._draw_noise(stop - start)
        state, angle, pressure = twin_ticks.closed_loop_chunk(
            params, state, self.params, self.state, *reading, reference_deg, noise, log, start, stop
        )
        return state, SensorReading(angle, pressure)

    def pressure_loop_chunk(self, params, state, reading, pressure_ref_kpa, log, start, stop):
        """Ticks [start, stop) of the pressure loop alone in compiled code; `state` is (integral, error)."""
        noise = self._draw_noise(stop - start)
        integral, error, angle, pressure = twin_ticks.pressure_loop_chunk(
            params, *state, self.params, self.state, *reading, pressure_ref_kpa, noise, log, start, stop
        )
        return (integral, error), SensorReading(angle, pressure)

    def prepare_chunks(self, params) -> None:
        """Load the closed loop chunk's compiled code (or compile it), on a scratch plant state; the pressure
        loop's (identify's) compiles at its first chunk, so that a run or a compare never waits for it."""
        twin_ticks.closed_loop_chunk(
            params, initial_controller_state(params, 0.0), self.params, self.state.copy(), 0.0, 0.0, np.zeros(1),
            np.zeros((1, 2)), np.zeros((1, len(LOG_COLUMNS) + len(self.extra_columns))), 0, 1,
        )  # fmt: skip

    def _draw_noise(self, ticks: int) -> np.ndarray:
        return draw_noise(self._rng, self._noise_rms, ticks)

    def _true_values(self) -> tuple[float, float]:
        return (float(self.state[actuator.ANGLE_DEG]), float(self.state[actuator.PRESSURE_KPA]))
