"""The ctypes binding (backends/caio.py) and the daq backend's I/O, against the emulator's CAIO library.

The test process plays the emulator itself here (RigSharedMemory publishes chosen
connector voltages), so every value read back is known exactly: arguments, error
codes and CONTEC messages, board conversion (16-bit, clipped to the range) and the
sensors' scaling.
"""

import ctypes
import math
import mmap
import time

import pytest

from pneubend_cli.backends.caio import Caio, CaioError
from pneubend_cli.backends.daq import DaqBackend
from pneubend_cli.config.daq import DaqConfig
from pneubend_cli.core.errors import InputError
from pneubend_cli.hil.library import SHM_ENV, RigSharedMemory

STEP_PM10_V = 20.0 / 65535  # one code of a 16-bit converter over ±10 V


def board(volts: float, low: float = -10.0, high: float = 10.0) -> float:
    """What the library's 16-bit board makes of a voltage (then stored as a C float)."""
    step = (high - low) / 65535
    code = round((min(max(volts, low), high) - low) / step)
    return ctypes.c_float(low + code * step).value


class FakeRig:
    """Two boards as on the paper's rig: AIO000 (16 inputs), AIO001 (8 outputs)."""

    def __init__(self, library, path):
        self.shared = RigSharedMemory(library)
        self.shared.create(path, stale_after_s=0.5)
        self.ai = self.shared.add_device("AIO000", 16, 0)
        self.ao = self.shared.add_device("AIO001", 0, 8)
        self.inputs = (ctypes.c_float * 16)()
        self.publish()
        self.shared.start(time.perf_counter_ns())

    def publish(self, **channels: float) -> None:
        for channel, volts in channels.items():
            self.inputs[int(channel[2:])] = volts
        self.shared.publish_ai(self.ai, self.inputs, time.perf_counter_ns())

    def valve_v(self) -> float:
        return self.shared.read_ao(self.ao, 8)[0][0]


@pytest.fixture
def rig(emulator_library, tmp_path, monkeypatch):
    monkeypatch.setenv(SHM_ENV, str(tmp_path / "rig.shm"))
    fake = FakeRig(emulator_library, tmp_path / "rig.shm")
    yield fake
    fake.shared.stop()


@pytest.fixture
def caio(emulator_library):
    return Caio(str(emulator_library))


def test_error_codes_carry_contecs_messages(rig, caio):
    with pytest.raises(CaioError) as unknown:
        caio.init("AIO009")
    assert unknown.value.code == 10000 and unknown.value.function == "AioInit"
    assert "device name is not registered" in str(unknown.value)
    ai, ao = caio.init("AIO000"), caio.init("AIO001")
    cases = [
        (lambda: caio.set_ao_range_all(ai, "pm10"), 20001, "cannot be used with this device"),
        (lambda: caio.single_ai(ai, 16), 21420, "beyond this device's channels"),
        (lambda: caio.single_ai(ai, -1), 11420, "out of the function's range"),
        (lambda: caio.multi_ai(ai, 17, (ctypes.c_float * 17)()), 21420, "beyond"),
        (lambda: caio.single_ao(ao, 8, 1.0), 23000, "beyond this device's channels"),
        (lambda: caio.single_ao(ao, 0, math.nan), 23001, "D/A conversion error"),
        (lambda: caio.single_ai(ai + 5, 0), 10001, "Invalid ID"),
    ]
    for call, code, message in cases:
        with pytest.raises(CaioError) as error:
            call()
        assert error.value.code == code and message in error.value.message, error.value
    caio.exit(ai)
    with pytest.raises(CaioError, match="AioExit failed with CONTEC error 10001"):
        caio.exit(ai)
    assert caio.error_string(12345) == "Unknown error code 12345"


def test_voltages_cross_the_boards_quantised_and_clipped(rig, caio):
    ai, ao = caio.init("AIO000"), caio.init("AIO001")
    rig.publish(ch0=1.23456, ch3=-4.0, ch7=12.5)
    volts = (ctypes.c_float * 8)()
    caio.multi_ai(ai, 8, volts)
    assert volts[0] == board(1.23456) and volts[3] == board(-4.0) and volts[7] == board(10.0)  # clipped at +10
    assert caio.single_ai(ai, 3) == board(-4.0)
    caio.set_ai_range_all(ai, "p5")
    assert caio.single_ai(ai, 3) == 0.0 and caio.single_ai(ai, 0) == board(1.23456, 0.0, 5.0)
    for volts_out in (0.0, 3.3, 7.77777, 10.0):
        caio.single_ao(ao, 0, volts_out)
        assert rig.valve_v() == board(volts_out)
    caio.set_ao_range_all(ao, "p10")
    caio.single_ao(ao, 0, 12.0)
    assert rig.valve_v() == 10.0
    assert abs(board(3.3) - 3.3) <= STEP_PM10_V / 2


def test_a_dead_emulator_is_a_timeout_not_a_hang(rig, caio):
    ai = caio.init("AIO000")
    rig.shared.stop()  # the emulator is gone
    with pytest.raises(CaioError) as error:
        caio.single_ai(ai, 0)
    assert error.value.code == 28004 and "stopped responding" in error.value.message
    with pytest.raises(CaioError) as error:
        Caio(caio.path).init("AIO001")
    assert error.value.code == 10003 and "emulator is not running" in error.value.message


def test_daq_backend_scales_each_sensor_and_vents_at_open(rig, emulator_library):
    config = DaqConfig(library_path=str(emulator_library))
    rig.publish(ch0=2.0, ch1=1.4)
    backend = DaqBackend(config, 0.002, 5.0)
    try:
        assert rig.valve_v() == board(0.0)  # vent, from the moment the boards are open (0 V to one code)
        angle, pressure = backend.read_channels()
        assert angle.volts == board(2.0) and angle.value == pytest.approx((2.0 - 1.0) * 20.0, abs=20 * STEP_PM10_V)
        assert pressure.value == pytest.approx((1.4 - 1.0) * 250.0, abs=250 * STEP_PM10_V)
        assert angle.in_range and pressure.in_range
        rig.publish(ch1=0.2)  # a disconnected pressure sensor
        assert not backend.read_channels()[1].in_range
    finally:
        backend.close()
    backend.close()


def test_missing_library_or_device_is_bad_input(rig, emulator_library, tmp_path):
    with pytest.raises(InputError, match="cannot load '/nowhere/libcaio.so'"):
        DaqBackend(DaqConfig(library_path="/nowhere/libcaio.so"), 0.002, 5.0)
    with pytest.raises(InputError, match="is not a CAIO library"):
        DaqBackend(DaqConfig(library_path="libm.so.6"), 0.002, 5.0)
    config = DaqConfig.model_validate({"library_path": str(emulator_library), "output": {"device": "AIO005"}})
    with pytest.raises(InputError, match="daq.output.device 'AIO005': cannot open it: .* error 10000"):
        DaqBackend(config, 0.002, 5.0)


class _Block(ctypes.Structure):
    _fields_ = [
        ("seq", ctypes.c_uint32),
        ("reserved", ctypes.c_uint32),
        ("stamp_ns", ctypes.c_int64),
        ("count", ctypes.c_uint64),
        ("volts_bits", ctypes.c_uint32 * 16),
    ]


class _Device(ctypes.Structure):
    _fields_ = [
        ("name", ctypes.c_char * 32),
        ("kinds", ctypes.c_int32),
        ("ai_channels", ctypes.c_int32),
        ("ao_channels", ctypes.c_int32),
        ("reserved", ctypes.c_int32),
        ("ai", _Block),
        ("ao", _Block),
    ]


class _Shared(ctypes.Structure):
    """The shared file's layout (rig_shared in caio_emulator.c)."""

    _fields_ = [
        ("magic", ctypes.c_uint32),
        ("version", ctypes.c_uint32),
        ("emulator_pid", ctypes.c_int32),
        ("running", ctypes.c_int32),
        ("heartbeat_ns", ctypes.c_int64),
        ("stale_after_ns", ctypes.c_int64),
        ("device_count", ctypes.c_int32),
        ("reserved", ctypes.c_int32),
        ("devices", _Device * 4),
    ]


def test_a_writer_dying_mid_write_delays_but_does_not_wedge_the_rig(rig, caio, tmp_path):
    ao = caio.init("AIO001")
    caio.single_ao(ao, 0, 2.0)
    with open(tmp_path / "rig.shm", "r+b") as file:
        memory = mmap.mmap(file.fileno(), ctypes.sizeof(_Shared))
    shared = _Shared.from_buffer(memory)
    assert shared.devices[1].name == b"AIO001"
    shared.devices[1].ao.seq += 1  # a client killed between its two sequence updates
    started = time.perf_counter()
    assert rig.shared.read_ao(rig.ao, 8) is None  # the emulator gives up, after a bounded wait
    rig.publish()
    caio.single_ao(ao, 0, 3.0)  # the next writer takes the block over
    assert time.perf_counter() - started >= 2 * 0.5 and shared.devices[1].ao.seq % 2 == 0
    assert rig.valve_v() == board(3.0)
    del shared
    memory.close()
