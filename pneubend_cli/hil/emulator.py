"""The rig emulator: the project's twin, at real time, behind the emulated driver libraries' shared file.

`pneubend emulate-rig CONFIG` runs it in a process of its own. Every tick it advances
the twin with the valve voltage a client (through the CAIO or the NI-DAQmx library) last
wrote and publishes the sensors' voltages, noise included; after a stall it catches up
tick by tick. Its ticks lock on half a period after the client's valve writes, so a
client that reads at its deadline steps the twin in the sim backend's order. The valve's
driven voltage (the output board's watchdog vents it) is looped back onto an input so a
client can read the vent back. docs/rig.md and docs/rig-safety.md say more.
"""

import ctypes
import time
from collections.abc import Callable
from typing import NamedTuple

import numpy as np

from pneubend_cli.backends.realtime import RealtimeProcess
from pneubend_cli.config.daq import PacingConfig
from pneubend_cli.config.experiment import ExperimentConfig
from pneubend_cli.config.rig import BoardRigConfig, SensorInputConfig
from pneubend_cli.core.compiled import njit
from pneubend_cli.hil.faults import FaultPlan
from pneubend_cli.hil.library import RigSharedMemory
from pneubend_cli.plant import actuator
from pneubend_cli.plant.sensors import draw_noise, pressure_sensor_v, read_angle_deg

# The paper's boards: AI-1616L-LPE (16 inputs), AO-1608L-LPE (8 outputs).
AI_CHANNELS = 16
AO_CHANNELS = 8
# The library reports the rig gone when the emulator's heartbeat is older than this.
STALE_AFTER_S = 0.5
# An over-range sensor reads this (a short to a supply rail, say), far outside any sensor's range.
OVER_RANGE_V = 9.5
# The valve has left vent once its voltage differs from vent by more than this.
LEFT_VENT_V = 0.05
# The input channel the valve's voltage is looped back onto unless the config names one.
LOOPBACK_CHANNEL = 15


class EmulatedTwin:
    """What every emulator keeps: the twin, its sensors' voltages with noise, and the sensor fault it injects
    `fault.after_s` after the valve first leaves vent (`left_vent`)."""

    def __init__(self, config: ExperimentConfig, angle: SensorInputConfig, vent_v: float, seed: int, fault: FaultPlan):
        self.dt_s = config.controller.dt_s
        self.plant = actuator.plant_params(config.plant)
        self.state = actuator.initial_state(self.plant)
        self.fault = fault
        sensors = config.plant.sensors
        self._noise_rms = np.array([sensors.angle_noise_rms_deg, sensors.pressure_noise_rms_kpa])
        self._rng = np.random.default_rng(seed)
        self._angle = angle
        self._vent_v = vent_v
        self._left_vent_ns: int | None = None
        self._frozen_v: float | None = None

    def compile(self) -> None:
        """Compile the twin's code on a scratch state: on a cold cache it takes seconds, before the rig goes live."""
        scratch = self.state.copy()
        actuator.advance(self.plant, scratch, self._vent_v, self.dt_s)
        sensor_voltages(self.plant, scratch, 0.0, 1.0, 0.0, 0.0)

    def left_vent(self, valve_v: float, now_ns: int) -> None:
        """Note the first time the valve leaves vent: the loop has started, and the fault's clock with it."""
        if self._left_vent_ns is None and abs(valve_v - self._vent_v) > LEFT_VENT_V:
            self._left_vent_ns = now_ns

    def fault_due(self, now_ns: int) -> bool:
        return (
            self.fault.kind != "none"
            and self._left_vent_ns is not None
            and now_ns - self._left_vent_ns >= self.fault.after_s * 1e9
        )

    def voltages(self, now_ns: int, say: Callable[[str], None] = lambda _: None) -> dict[str, float]:
        """The sensors' voltages now, noise included, and a sensor fault once due (said when it begins)."""
        noise = draw_noise(self._rng, self._noise_rms, 1)[0]
        angle_v, pressure_v = sensor_voltages(
            self.plant, self.state, self._angle.zero_v, self._angle.deg_per_v, float(noise[0]), float(noise[1])
        )
        voltages = {"angle": angle_v, "pressure": pressure_v}
        if self.fault_due(now_ns) and self.fault.kind in ("over-range", "stuck"):
            if self._frozen_v is None:
                self._frozen_v = voltages[self.fault.sensor]
                say(f"fault: the {self.fault.sensor} sensor {self.fault.kind}")
            voltages[self.fault.sensor] = OVER_RANGE_V if self.fault.kind == "over-range" else self._frozen_v
        return voltages


class EmulatorSummary(NamedTuple):
    ticks: int
    catch_up_ticks: int  # ticks run late, after the emulator itself was held up
    valve_v: float  # last voltage the valve was driven with (the watchdog's vent, if it ran out)
    pressure_kpa: float  # true chamber pressure at the end
    fault_injected: bool
    watchdog_trips: int  # times the watchdog ran out and took the valve from a command to vent


class RigEmulator(EmulatedTwin):
    """The twin behind the shared file, wired as `rig` says (default: the config's `daq` section); `watchdog_s`
    None: no watchdog (a test stepping it by hand)."""

    def __init__(
        self,
        config: ExperimentConfig,
        shared: RigSharedMemory,
        seed: int,
        fault: FaultPlan,
        watchdog_s: float | None = None,
        rig: BoardRigConfig | None = None,
    ):
        self.rig = config.daq if rig is None else rig
        super().__init__(config, self.rig.input.angle, self.rig.output.vent_v, seed, fault)
        self.shared = shared
        self._inputs = (ctypes.c_float * AI_CHANNELS)()
        self._ai_device = self._ao_device = -1
        self.valve_v = self.rig.output.vent_v  # the latest command written
        self.driven_v = self.valve_v  # what the valve is driven with (the watchdog's vent once it ran out)
        self.watchdog_ns = None if watchdog_s is None else round(watchdog_s * 1e9)
        self.watchdog_trips = 0
        readback = self.rig.input.valve_readback_channel
        self._loopback = LOOPBACK_CHANNEL if readback is None else readback
        if self._loopback in (self.rig.input.angle.channel, self.rig.input.pressure.channel):
            self._loopback = None  # a sensor is wired there
        self._written_ns = self._writes = 0

    def open(self, path) -> None:
        """Compile the twin, create the shared file with the config's boards, publish the twin at rest, and go live.

        Compiling comes first: a client finding the shared file meanwhile, with no heartbeat
        yet, would be told the rig is not running.
        """
        self.compile()
        inputs, output = self.rig.input, self.rig.output
        self.shared.create(path, STALE_AFTER_S)
        if inputs.device == output.device:
            self._ai_device = self._ao_device = self.shared.add_device(inputs.device, AI_CHANNELS, AO_CHANNELS)
        else:
            self._ai_device = self.shared.add_device(inputs.device, AI_CHANNELS, 0)
            self._ao_device = self.shared.add_device(output.device, 0, AO_CHANNELS)
        now = time.perf_counter_ns()
        self._publish(now)
        self.shared.start(now)

    def run(self, should_stop: Callable[[], bool]) -> EmulatorSummary:
        """Tick at real time until `should_stop()`; the shared file stays live (see `close`)."""
        period = round(self.dt_s * 1e9)
        half = period // 2
        process = RealtimeProcess(PacingConfig())  # timer slack to 1 ns, garbage collector frozen
        process.enter()
        ticks = catch_up = writes_seen = 0
        next_tick = time.perf_counter_ns() + period
        try:
            while not should_stop():
                remaining = next_tick - time.perf_counter_ns()
                if remaining > 0:
                    time.sleep(remaining * 1e-9)
                now = time.perf_counter_ns()
                due = 1 + max(0, (now - next_tick) // period)  # after a stall, the twin catches up with the clock
                written_ns, writes = self.tick(now, due, next_tick, period)
                ticks, catch_up = ticks + due, catch_up + due - 1
                if writes != writes_seen:  # re-phase: tick half a period after the client's latest write
                    writes_seen = writes
                    base = written_ns + half
                    next_tick = base + ((now + half - base) // period + 1) * period
                else:
                    next_tick += due * period
        finally:
            process.leave()
        pressure_kpa = float(self.state[actuator.PRESSURE_KPA])
        injected = self._frozen_v is not None
        return EmulatorSummary(ticks, catch_up, self.driven_v, pressure_kpa, injected, self.watchdog_trips)

    def tick(
        self, now_ns: int, ticks: int = 1, first_tick_ns: int | None = None, period_ns: int = 0
    ) -> tuple[int, int]:
        """Advance the twin `ticks` ticks, due at `first_tick_ns` + i `period_ns`, then publish the sensors.

        Each tick holds the valve voltage the board held at its time: the latest write's
        if that came before, else the voltage of the previous tick (after a stall, the
        real valve held the old command until the late write); the vent instead once the
        watchdog has run out since the write held. Returns (CLOCK_MONOTONIC ns of the
        client's latest write, writes so far), for `run`'s pacing.
        """
        held_v, held_written_ns, held_writes = self.valve_v, self._written_ns, self._writes
        latest = self.shared.read_ao(self._ao_device, AO_CHANNELS)
        if latest is not None:  # None: a client died mid-write, and the board holds what it held
            outputs, self._written_ns, self._writes = latest
            self.valve_v = outputs[self.rig.output.valve_channel]
        if self._writes:
            self.left_vent(self.valve_v, now_ns)
        first = now_ns if first_tick_ns is None else first_tick_ns
        for i in range(ticks):
            tick_ns = first + i * period_ns
            if self._written_ns <= tick_ns:
                valve_v, silent_ns = self.valve_v, tick_ns - self._written_ns
            elif self._writes - held_writes > 1:  # writes came between, unseen by a held-up emulator: not silent
                valve_v, silent_ns = held_v, 0
            else:
                valve_v, silent_ns = held_v, tick_ns - held_written_ns
            actuator.advance(self.plant, self.state, self._watched(valve_v, silent_ns), self.dt_s)
        self._publish(now_ns)
        return self._written_ns, self._writes

    def _watched(self, valve_v: float, silent_ns: int) -> float:
        """The voltage the valve is driven with when the host has been silent for `silent_ns`."""
        expired = self.watchdog_ns is not None and silent_ns > self.watchdog_ns
        driven_v = self.rig.output.vent_v if expired else valve_v
        if expired and self.driven_v != driven_v:
            self.watchdog_trips += 1
        self.driven_v = driven_v
        return driven_v

    def close(self) -> None:
        """Mark the rig stopped (clients get a timeout) and remove the shared file."""
        self.shared.stop()

    def _publish(self, now_ns: int) -> None:
        voltages = self.voltages(now_ns)
        self._inputs[self.rig.input.angle.channel] = voltages["angle"]
        self._inputs[self.rig.input.pressure.channel] = voltages["pressure"]
        if self._loopback is not None:
            self._inputs[self._loopback] = self.driven_v
        self.shared.publish_ai(self._ai_device, self._inputs, now_ns)


@njit(cache=True)
def sensor_voltages(plant, state, angle_zero_v, angle_deg_per_v, angle_noise_deg, pressure_noise_kpa):
    """(bend sensor V, pressure sensor V) at the connector: the bend sensor quantises before its output stage."""
    angle_deg = read_angle_deg(plant.sensors, state[actuator.ANGLE_DEG], angle_noise_deg)
    pressure_v = pressure_sensor_v(plant.sensors, state[actuator.PRESSURE_KPA], pressure_noise_kpa)
    return angle_zero_v + angle_deg / angle_deg_per_v, pressure_v
