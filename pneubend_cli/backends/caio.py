"""CONTEC's CAIO analog I/O driver (`libcaio.so`) through ctypes.

One method per CAIO function the daq backend uses, with CAIO's C prototypes (every
function returns a `long` error code, 0 for success). Every non-zero return is raised
as a CaioError carrying CONTEC's own message (AioGetErrorString), so nothing fails
silently. Voltages travel as C floats (the `...Ex` functions).
"""

import ctypes
from ctypes import POINTER, c_char_p, c_float, c_long, c_short

from pneubend_cli.core.errors import RigFault

# CAIO range constants (caio.h), by the config's names.
RANGE_CODES = {"pm10": 0, "pm5": 1, "pm25": 2, "p10": 50, "p5": 51}
# AioGetErrorString writes at most this many bytes, terminator included.
ERROR_STRING_BYTES = 256

_PROTOTYPES = {
    "AioInit": [c_char_p, POINTER(c_short)],
    "AioExit": [c_short],
    "AioResetDevice": [c_short],
    "AioSetAiRangeAll": [c_short, c_short],
    "AioSetAoRangeAll": [c_short, c_short],
    "AioSingleAiEx": [c_short, c_short, POINTER(c_float)],
    "AioMultiAiEx": [c_short, c_short, POINTER(c_float)],
    "AioSingleAoEx": [c_short, c_short, c_float],
    "AioGetErrorString": [c_long, ctypes.c_char_p],
}


class CaioError(RigFault):
    """A CAIO function returned non-zero. During a run this is a fault; at open, the backend reports bad input."""

    def __init__(self, function: str, code: int, message: str):
        super().__init__("driver_error", f"{function} failed with CONTEC error {code}: {message}")
        self.function = function
        self.code = code
        self.message = message


class Caio:
    """The loaded library. Raises OSError if it cannot be loaded or lacks a CAIO function."""

    def __init__(self, library_path: str):
        self.path = library_path
        self._lib = ctypes.CDLL(library_path)
        for name, argtypes in _PROTOTYPES.items():
            function = getattr(self._lib, name)  # AttributeError -> not a CAIO library
            function.argtypes = argtypes
            function.restype = c_long
        self._message = ctypes.create_string_buffer(ERROR_STRING_BYTES)
        self._value = c_float()

    def init(self, device_name: str) -> int:
        """Open a device by its CAIO name; returns its id."""
        device_id = c_short()
        self._check("AioInit", self._lib.AioInit(device_name.encode(), ctypes.byref(device_id)))
        return device_id.value

    def exit(self, device_id: int) -> None:
        self._check("AioExit", self._lib.AioExit(device_id))

    def reset_device(self, device_id: int) -> None:
        self._check("AioResetDevice", self._lib.AioResetDevice(device_id))

    def set_ai_range_all(self, device_id: int, range_name: str) -> None:
        self._check("AioSetAiRangeAll", self._lib.AioSetAiRangeAll(device_id, RANGE_CODES[range_name]))

    def set_ao_range_all(self, device_id: int, range_name: str) -> None:
        self._check("AioSetAoRangeAll", self._lib.AioSetAoRangeAll(device_id, RANGE_CODES[range_name]))

    def single_ai(self, device_id: int, channel: int) -> float:
        """Volts on one input channel."""
        self._check("AioSingleAiEx", self._lib.AioSingleAiEx(device_id, channel, ctypes.byref(self._value)))
        return self._value.value

    def multi_ai(self, device_id: int, channels: int, volts: ctypes.Array) -> None:
        """Volts on channels 0 .. channels-1, into `volts` (a c_float array, reused tick after tick)."""
        self._check("AioMultiAiEx", self._lib.AioMultiAiEx(device_id, channels, volts))

    def single_ao(self, device_id: int, channel: int, volts: float) -> None:
        self._check("AioSingleAoEx", self._lib.AioSingleAoEx(device_id, channel, volts))

    def error_string(self, code: int) -> str:
        if self._lib.AioGetErrorString(code, self._message) != 0:
            return f"(no message: AioGetErrorString failed for code {code})"
        return self._message.value.decode(errors="replace")

    def _check(self, function: str, code: int) -> None:
        if code != 0:
            raise CaioError(function, code, self.error_string(code))
