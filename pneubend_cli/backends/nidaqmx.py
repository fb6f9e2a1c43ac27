"""The `nidaqmx` backend: the rig through an NI-DAQmx multifunction board, paced by the board's sample clock.

    open      claim the board, create an AI task (both sensors, the valve readback) and an AO task (the valve)
              through NI's `nidaqmx` package, both hardware-timed single point at the loop's rate; valve to vent
    step(u)   clamp u, write it, wait for the board's next sample clock, read both sensors, check them

Everything else is the boards' common part (backends/board.py). NI's package (1.7) wraps
neither DAQmxWaitForNextSampleClock nor the late-to-warning attribute: `_DriverCalls` calls
both in the C library the package loaded. docs/backends.md says it whole.
"""

import ctypes
import math
import time
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

import nidaqmx
import numpy as np
from nidaqmx._lib import lib_importer
from nidaqmx.constants import AcquisitionType
from nidaqmx.errors import DaqError, DaqFunctionNotSupportedError, DaqNotFoundError
from nidaqmx.stream_readers import AnalogMultiChannelReader
from nidaqmx.stream_writers import AnalogSingleChannelWriter

from pneubend_cli.backends.board import BoardBackend
from pneubend_cli.backends.claim import emulated_rig_name
from pneubend_cli.backends.realtime import RealtimeProcess, compute_figures, host_check
from pneubend_cli.config.daq import PacingConfig
from pneubend_cli.config.nidaqmx import NidaqmxConfig
from pneubend_cli.config.rig import RANGE_LIMITS_V
from pneubend_cli.core.errors import InputError, RigFault

# DAQmxWaitForNextSampleClock's warning when the host missed a sample clock (its error, converted; NIDAQmx.h).
LATE_WARNING = 209802
# Writes and reads of one sample wait at most this long for the board (s).
IO_TIMEOUT_S = 0.1
_ERROR_BYTES = 2048


class NidaqmxError(RigFault):
    """An NI-DAQmx call failed. During a run this is a fault; at open, the backend reports bad input."""

    def __init__(self, what: str, code: int, message: str):
        super().__init__("driver_error", f"{what} failed with NI-DAQmx error {code}: {message}")
        self.code = code


class NidaqmxBackend(BoardBackend):
    name = "nidaqmx"
    extra_columns = ("late_ticks", "compute_us")
    driver_error = NidaqmxError
    config: NidaqmxConfig

    def __init__(self, config: NidaqmxConfig, dt_s: float, valve_neutral_v: float):
        super().__init__(config, dt_s, valve_neutral_v, RealtimeProcess(PacingConfig()))
        self._tasks: list[nidaqmx.Task] = []
        self._writer: AnalogSingleChannelWriter | None = None
        self._readback = config.input.valve_readback_channel is not None
        self._volts = np.zeros(3 if self._readback else 2)
        self._late_ticks = 0
        self._compute_ns: list[int] = []
        self._clock_ns = 0  # when the latest wait for the sample clock returned
        try:
            self._driver = _DriverCalls()
        except (DaqNotFoundError, DaqFunctionNotSupportedError) as exc:
            raise InputError(
                f"nidaqmx: NI-DAQmx's C library cannot be used ({exc}); install NI-DAQmx for Linux (to rehearse "
                "without the rig, see `pneubend emulate-rig --kind nidaqmx`)"
            ) from None
        self._open(self._driver.rig_name, "NI-DAQmx")

    def extra_values(self) -> tuple[float, ...]:
        """(late ticks so far, compute_us of the tick just stepped)."""
        compute_us = self._compute_ns[-1] * 1e-3 if self._compute_ns else math.nan
        return float(self._late_ticks), compute_us

    def host_check(self, run_ticks: int) -> dict[str, Any]:
        """Before a run: the board keeps the period, but the host must answer every tick; warn if it cannot."""
        rehearsal = self._driver.rig_name != ""
        return host_check(self.dt_s, run_ticks, self.config.max_late_ticks, "nidaqmx.max_late_ticks", rehearsal)

    # ---- the driver ---------------------------------------------------------------------

    def _open_boards(self) -> None:
        inputs, output = self.config.input, self.config.output
        rate_hz = 1.0 / self.dt_s
        with _nidaqmx_errors("creating the tasks"):
            ai = self._task("pneubend-inputs")
            low, high = RANGE_LIMITS_V[inputs.range]
            channels = [inputs.angle.channel, inputs.pressure.channel]
            channels += [inputs.valve_readback_channel] if self._readback else []
            for channel in channels:
                ai.ai_channels.add_ai_voltage_chan(f"{inputs.device}/ai{channel}", min_val=low, max_val=high)
            ao = self._task("pneubend-valve")
            low, high = RANGE_LIMITS_V[output.range]
            ao.ao_channels.add_ao_voltage_chan(f"{output.device}/ao{output.valve_channel}", min_val=low, max_val=high)
            # The valve updates on the inputs' sample clock when both are on one board.
            source = f"/{inputs.device}/ai/SampleClock" if inputs.device == output.device else ""
            ao.timing.cfg_samp_clk_timing(rate_hz, source, sample_mode=AcquisitionType.HW_TIMED_SINGLE_POINT)
            ai.timing.cfg_samp_clk_timing(rate_hz, sample_mode=AcquisitionType.HW_TIMED_SINGLE_POINT)
            self._reader = AnalogMultiChannelReader(ai.in_stream)
            self._reader.verify_array_shape = False  # checked here once: one value per channel
            self._writer = AnalogSingleChannelWriter(ao.out_stream, auto_start=False)
            ao.start()
            self._write_valve(output.vent_v)
            ai.start()
        self._driver.convert_late_errors_to_warnings(ai)
        self._clock_task = ai

    def _task(self, name: str) -> "nidaqmx.Task":
        task = nidaqmx.Task(name)
        self._tasks.append(task)
        return task

    def _close_boards(self) -> None:
        if self._writer is not None:
            try:
                self._writer.write_one_sample(self.config.output.vent_v, timeout=IO_TIMEOUT_S)
            except DaqError:
                pass  # the board is gone; its watchdog (or its power-up state) vents
        for task in self._tasks:
            try:
                task.close()
            except DaqError:
                pass
        self._tasks.clear()
        self._writer = None

    def _write_valve(self, volts: float) -> None:
        if self._writer is None:
            raise NidaqmxError("writing the valve", 0, "the valve's task is closed")
        with _nidaqmx_errors("writing the valve"):
            self._writer.write_one_sample(volts, timeout=IO_TIMEOUT_S)

    def _read_volts(self) -> tuple[float, float]:
        with _nidaqmx_errors("reading the inputs"):
            self._reader.read_one_sample(self._volts, timeout=IO_TIMEOUT_S)
        return float(self._volts[0]), float(self._volts[1])

    def _readback_v(self) -> float:
        return float(self._volts[2]) if self._readback else math.nan

    def _start_clock(self) -> None:
        """Tick 0 begins on a sample clock (the wait is late after the vent's: not counted)."""
        self._late_ticks, self._compute_ns = 0, []
        self._driver.wait_for_next_sample_clock(self._clock_task, self.config.sample_clock_timeout_s)
        self._clock_ns = time.perf_counter_ns()

    def _wait_next_tick(self) -> None:
        self._compute_ns.append(time.perf_counter_ns() - self._clock_ns)
        late = self._driver.wait_for_next_sample_clock(self._clock_task, self.config.sample_clock_timeout_s)
        self._clock_ns = time.perf_counter_ns()
        self._late_ticks += late
        if self._late_ticks > self.config.max_late_ticks:
            raise RigFault(
                "overruns",
                f"the host missed sample clocks of the board {self._late_ticks} times (more than "
                f"nidaqmx.max_late_ticks = {self.config.max_late_ticks}) by t = {self._tick * self.dt_s:.3f} s",
            )

    def _timing_report(self) -> dict[str, Any]:
        timing = {
            "pacing": "board sample clock",
            "ticks": len(self._compute_ns),
            "period_us": self.dt_s * 1e6,
            "late_ticks": self._late_ticks,
            "compute_us": compute_figures(self._compute_ns),
        }
        return {"realtime": {**timing, "process": self.process.report}}


class _DriverCalls:
    """The C functions the package does not wrap, in the library it loaded (raises DaqNotFoundError without one)."""

    def __init__(self):
        library = lib_importer.windll
        self._wait = library.DAQmxWaitForNextSampleClock
        self._wait.argtypes = [lib_importer.task_handle, ctypes.c_double, ctypes.POINTER(ctypes.c_uint32)]
        self._wait.restype = ctypes.c_int32
        self._late_to_warning = library.DAQmxSetRealTimeConvLateErrsToWarn
        self._late_to_warning.argtypes = [lib_importer.task_handle, ctypes.c_uint32]
        self._late_to_warning.restype = ctypes.c_int32
        self._error_info = library.DAQmxGetExtendedErrorInfo
        self._error_info.argtypes = [ctypes.c_char_p, ctypes.c_uint32]
        self._error_info.restype = ctypes.c_int32
        self._late = ctypes.c_uint32()
        try:
            self.rig_name = emulated_rig_name(library.RigEmuClientPath)
        except DaqFunctionNotSupportedError:
            self.rig_name = ""  # NI's driver: the boards of this host

    def convert_late_errors_to_warnings(self, task: "nidaqmx.Task") -> None:
        self._check("DAQmxSetRealTimeConvLateErrsToWarn", self._late_to_warning(task._handle, 1))

    def wait_for_next_sample_clock(self, task: "nidaqmx.Task", timeout_s: float) -> bool:
        """Wait for the task's next sample clock; True if one passed since the previous wait (isLate)."""
        code = self._wait(task._handle, timeout_s, ctypes.byref(self._late))
        if code != LATE_WARNING:
            self._check("DAQmxWaitForNextSampleClock", code)
        return bool(self._late.value)

    def _check(self, function: str, code: int) -> None:
        if code < 0:
            message = ctypes.create_string_buffer(_ERROR_BYTES)
            self._error_info(message, _ERROR_BYTES)
            raise NidaqmxError(function, code, message.value.decode(errors="replace"))


@contextmanager
def _nidaqmx_errors(what: str) -> Iterator[None]:
    """A DaqError raised inside, as a NidaqmxError saying what was being done."""
    try:
        yield
    except DaqError as exc:
        raise NidaqmxError(what, exc.error_code, str(exc).split("\n")[0]) from None
