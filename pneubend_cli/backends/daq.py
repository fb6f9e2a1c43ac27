"""The `daq` backend: the paper's rig through CONTEC's CAIO boards, paced on the host in real time.

    open      load libcaio, claim the boards, open and reset them, set their ranges, valve to vent
    step(u)   clamp u, write it, sleep and spin to the next deadline, read both sensors, check them

Everything else is the boards' common part (backends/board.py). CAIO has no sample clock
of its own: the host keeps the period against absolute deadlines (backends/realtime.py;
docs/rig.md says it whole).
"""

import ctypes
from typing import Any

from pneubend_cli.backends.board import BoardBackend
from pneubend_cli.backends.caio import Caio, CaioError
from pneubend_cli.backends.claim import RIG_NAME_FUNCTION, emulated_rig_name
from pneubend_cli.backends.realtime import RealtimeProcess, TickClock, host_check
from pneubend_cli.config.daq import DaqConfig
from pneubend_cli.core.errors import InputError, RigFault


class DaqBackend(BoardBackend):
    name = "daq"
    extra_columns = ("lateness_us", "compute_us")
    driver_error = CaioError
    config: DaqConfig

    def __init__(self, config: DaqConfig, dt_s: float, valve_neutral_v: float):
        super().__init__(config, dt_s, valve_neutral_v, RealtimeProcess(config.pacing))
        self.clock = TickClock(dt_s, config.pacing.spin_us * 1e-6)
        self._caio = _load_library(config.library_path)
        inputs = config.input
        channels = (inputs.angle.channel, inputs.pressure.channel, inputs.valve_readback_channel)
        self._ai_count = max(c for c in channels if c is not None) + 1
        self._ai_volts = (ctypes.c_float * self._ai_count)()
        self._device_ids: dict[str, int] = {}
        # Which rig the boards belong to, for claiming them: CONTEC's driver serves this host's (""), the rig
        # emulator's library names the rig it serves.
        rig_function = getattr(self._caio._lib, RIG_NAME_FUNCTION, None)
        try:
            self._rig = "" if rig_function is None else emulated_rig_name(rig_function)
        except OSError as exc:
            raise InputError(f"daq.library_path: {config.library_path}: {exc}") from None
        self._open(self._rig, config.library_path)

    def extra_values(self) -> tuple[float, ...]:
        """(lateness_us, compute_us) of the tick just stepped."""
        return self.clock.last_us()

    def host_check(self, run_ticks: int) -> dict[str, Any]:
        """Before a run: measure this host's pacing and warn if it cannot keep the limit (backends.realtime)."""
        pacing = self.config.pacing
        limit, setting = pacing.max_overruns, "daq.pacing.max_overruns"
        return host_check(self.dt_s, run_ticks, limit, setting, self._rig != "", spin_s=pacing.spin_us * 1e-6)

    # ---- the driver ---------------------------------------------------------------------

    def _open_boards(self) -> None:
        inputs, output = self.config.input, self.config.output
        for key, device in (("input", inputs.device), ("output", output.device)):
            if device in self._device_ids:
                continue  # one board for both
            try:
                self._device_ids[device] = self._caio.init(device)
            except CaioError as exc:
                raise InputError(f"daq.{key}.device {device!r}: cannot open it: {exc}") from None
            self._caio.reset_device(self._device_ids[device])
        self._caio.set_ao_range_all(self._device_ids[output.device], output.range)
        self._write_valve(output.vent_v)
        self._caio.set_ai_range_all(self._device_ids[inputs.device], inputs.range)

    def _close_boards(self) -> None:
        output_id = self._device_ids.get(self.config.output.device)
        if output_id is not None:
            try:
                self._caio.single_ao(output_id, self.config.output.valve_channel, self.config.output.vent_v)
            except CaioError:
                pass  # the rig is gone; nothing more can be commanded
        for device_id in self._device_ids.values():
            try:
                self._caio.exit(device_id)
            except CaioError:
                pass
        self._device_ids.clear()

    def _write_valve(self, volts: float) -> None:
        output = self.config.output
        self._caio.single_ao(self._device_ids[output.device], output.valve_channel, volts)

    def _read_volts(self) -> tuple[float, float]:
        inputs = self.config.input
        self._caio.multi_ai(self._device_ids[inputs.device], self._ai_count, self._ai_volts)
        return self._ai_volts[inputs.angle.channel], self._ai_volts[inputs.pressure.channel]

    def _readback_v(self) -> float:
        channel = self.config.input.valve_readback_channel
        return float("nan") if channel is None else self._ai_volts[channel]

    def _start_clock(self) -> None:
        self.clock.start()

    def _wait_next_tick(self) -> None:
        if self.clock.end_tick() and self.clock.missed_deadlines > self.config.pacing.max_overruns:
            raise RigFault(
                "overruns",
                f"{self.clock.missed_deadlines} ticks missed their deadline (more than "
                f"pacing.max_overruns = {self.config.pacing.max_overruns}) by t = {self._tick * self.dt_s:.3f} s",
            )
        self.clock.wait_next()

    def _timing_report(self) -> dict[str, Any]:
        return {"realtime": {**self.clock.summary(), "process": self.process.report}}


def _load_library(path: str) -> Caio:
    try:
        return Caio(path)
    except OSError as exc:
        raise InputError(
            f"daq.library_path: cannot load {path!r} ({exc}); install CONTEC's CAIO driver for Linux or point "
            "daq.library_path at libcaio.so (to rehearse without the rig, see `pneubend emulate-rig --help`)"
        ) from None
    except AttributeError as exc:
        raise InputError(f"daq.library_path: {path!r} is not a CAIO library ({exc})") from None
