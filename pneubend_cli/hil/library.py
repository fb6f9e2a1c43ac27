"""The rig emulator's driver libraries: built from the shipped C sources, and their emulator side through ctypes.

Each is compiled with the machine's C compiler (`$CC`, else `cc`) into a file named after
the sources' hash, so a build is reused until a source changes: `libcaio-emulator-*.so`
stands in for CONTEC's libcaio.so, `nidaqmx-*/libnidaqmx.so` for NI's driver (on
LD_LIBRARY_PATH). Both share `rig_shared.h`, the protocol of the shared file.

`RigSharedMemory` is the emulator's end of it. One emulator serves a shared file at a
time: it holds a claim on the lock file beside it (`<file>.lock`), so a second emulator
on the same file is refused, and a file left by a dead one is taken over.
"""

import ctypes
import hashlib
import os
import subprocess
from ctypes import POINTER, c_char_p, c_float, c_int, c_longlong, c_ulonglong
from pathlib import Path

from pneubend_cli.backends.claim import Claim, claim
from pneubend_cli.core.errors import InputError

SOURCE = Path(__file__).with_name("caio_emulator.c")
NIDAQMX_SOURCE = Path(__file__).with_name("nidaqmx_emulator.c")
_HEADER = Path(__file__).with_name("rig_shared.h")
# The name NI's package finds the driver by (`ctypes.util.find_library("nidaqmx")`).
NIDAQMX_LIBRARY_NAME = "libnidaqmx.so"
# Both ends find the shared file through this variable (the library's default below when unset).
SHM_ENV = "PNEUBEND_RIG_SHM"
DEFAULT_SHM_PATH = Path("/dev/shm/pneubend-rig")

_EMULATOR_PROTOTYPES = {
    "RigEmuCreate": ([c_char_p, c_longlong], c_int),
    "RigEmuAddDevice": ([c_char_p, c_int, c_int], c_int),
    "RigEmuStart": ([c_longlong], c_int),
    "RigEmuAttach": ([c_char_p], c_int),
    "RigEmuPublishAi": ([c_int, POINTER(c_float), c_int, c_longlong], None),
    "RigEmuReadAo": ([c_int, POINTER(c_float), c_int, POINTER(c_longlong), POINTER(c_ulonglong)], c_int),
    "RigEmuStop": ([], None),
}


def default_library_dir() -> Path:
    return Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "pneubend"


def shm_path() -> Path:
    """The shared file both ends use: $PNEUBEND_RIG_SHM, or the default."""
    return Path(os.environ.get(SHM_ENV) or DEFAULT_SHM_PATH)


def build_library(out_dir: Path) -> Path:
    """The emulator's CAIO library in `out_dir`, compiled now unless these sources were built there before."""
    return _build(SOURCE, out_dir, lambda digest: out_dir / f"libcaio-emulator-{digest}.so")


def build_nidaqmx_library(out_dir: Path) -> Path:
    """The emulator's NI-DAQmx library, `<out_dir>/nidaqmx-<hash>/libnidaqmx.so`, compiled unless built before.

    Its soname is its own absolute path: `ctypes.util.find_library` answers with the soname
    of the library it finds on LD_LIBRARY_PATH, and the package loads what it answers.
    """
    return _build(NIDAQMX_SOURCE, out_dir, lambda digest: out_dir / f"nidaqmx-{digest}" / NIDAQMX_LIBRARY_NAME)


def _build(source: Path, out_dir: Path, target_of) -> Path:
    digest = hashlib.sha256(source.read_bytes() + _HEADER.read_bytes()).hexdigest()[:12]
    target = target_of(digest).absolute()
    if target.is_file():
        return target
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(f"{out_dir}: cannot create the library directory ({exc.strerror})") from None
    compiler = os.environ.get("CC", "cc")
    staging = target.with_suffix(f".{os.getpid()}.tmp")
    command = [compiler, "-O2", "-Wall", "-shared", "-fPIC", f"-Wl,-soname,{target}", "-o", str(staging)]
    command += [str(source), "-lm"]
    try:
        done = subprocess.run(command, capture_output=True, text=True, timeout=120)
    except OSError as exc:
        raise InputError(f"cannot run the C compiler {compiler!r} ({exc.strerror}); install one or set CC") from None
    if done.returncode != 0:
        raise InputError(f"building the rig emulator library failed:\n{' '.join(command)}\n{done.stderr}")
    os.replace(staging, target)
    return target


# The shared file's first four bytes (rig_shared.h: RIG_MAGIC, little-endian).
RIG_FILE_MAGIC = b"NRIG"


def lock_path(shared_path: Path) -> Path:
    """The lock file beside a shared file, held by the emulator that serves it (`backends.claim`)."""
    return shared_path.with_name(shared_path.name + ".lock")


def is_rig_file(path: Path) -> bool:
    """Whether `path` is a regular file that starts as a rig emulator's shared file does."""
    if path.is_symlink() or not path.is_file():  # never opened otherwise: a FIFO would block
        return False
    try:
        with path.open("rb") as handle:
            return handle.read(len(RIG_FILE_MAGIC)) == RIG_FILE_MAGIC
    except OSError:
        return False


class RigSharedMemory:
    """The emulator side of either library. Methods mirror the RigEmu* functions of rig_shared.h."""

    def __init__(self, library: Path):
        self._lib = ctypes.CDLL(str(library), use_errno=True)
        for name, (argtypes, restype) in _EMULATOR_PROTOTYPES.items():
            function = getattr(self._lib, name)
            function.argtypes, function.restype = argtypes, restype
        self._stamp, self._writes = c_longlong(), c_ulonglong()
        self._buffers: dict[int, ctypes.Array] = {}
        self._path: Path | None = None
        self._claim: Claim | None = None

    def create(self, path: Path, stale_after_s: float) -> None:
        """Claim `path` and make the shared file there: it replaces one a dead emulator left there, never a
        running emulator's (its claim is held: refused, naming the process) nor any other file."""
        if os.path.lexists(path) and not is_rig_file(path):  # a symlink too, dangling or not
            raise InputError(
                f"{path}: exists and is not a rig emulator's shared file; give a new path (it is replaced, "
                "then removed at exit)"
            )
        self._claim = claim(lock_path(path), f"{path}: the rig emulator's shared file")
        self._path = path
        if self._lib.RigEmuCreate(str(path).encode(), round(stale_after_s * 1e9)) != 0:
            raise InputError(f"{path}: cannot create the rig's shared file ({os.strerror(ctypes.get_errno())})")

    def add_device(self, name: str, ai_channels: int, ao_channels: int) -> int:
        index = self._lib.RigEmuAddDevice(name.encode(), ai_channels, ao_channels)
        if index < 0:
            raise InputError(f"rig emulator: cannot add device {name!r}")
        return index

    def start(self, now_ns: int) -> None:
        if self._lib.RigEmuStart(now_ns) != 0:
            reason = os.strerror(ctypes.get_errno())
            Path(f"{self._path}.new").unlink(missing_ok=True)  # the staging copy the library made beside it
            raise InputError(f"{self._path}: cannot publish the rig's shared file there ({reason})")

    def attach(self, path: Path) -> None:
        if self._lib.RigEmuAttach(str(path).encode()) != 0:
            raise InputError(f"{path}: not a rig emulator's shared file")

    def publish_ai(self, device: int, volts: ctypes.Array, now_ns: int) -> None:
        self._lib.RigEmuPublishAi(device, volts, len(volts), now_ns)

    def read_ao(self, device: int, channels: int) -> tuple[list[float], int, int] | None:
        """(output volts, CLOCK_MONOTONIC ns of the latest write, writes so far); None if a client died mid-write."""
        buffer = self._buffer(channels)
        if self._lib.RigEmuReadAo(device, buffer, channels, ctypes.byref(self._stamp), ctypes.byref(self._writes)):
            return None
        return list(buffer), self._stamp.value, self._writes.value

    def stop(self) -> None:
        """Mark the rig stopped, remove the shared file, then drop the claim on it."""
        self._lib.RigEmuStop()
        if self._claim is not None:
            self._claim.release()
            self._claim = None

    def _buffer(self, channels: int) -> ctypes.Array:
        if channels not in self._buffers:
            self._buffers[channels] = (c_float * channels)()
        return self._buffers[channels]
