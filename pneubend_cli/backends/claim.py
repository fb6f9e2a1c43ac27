"""An exclusive claim on a rig: one process at a time opens its boards, and one emulator serves a shared file.

A claim is an OS lock (`flock`, exclusive, never waited for) on a lock file named for
what it guards. The kernel drops it when the process ends, however it ends (an
exception, kill -9, a power cut of the host), so a crashed run never leaves a stale
claim behind. The file itself stays: removing a lock file would race with a process
about to lock it. The holder writes its process id and command line into the file, so
a refused process can say which process holds the rig.

Board locks live in /run/lock (shared by every user and service of the host; /tmp, where
a service may have a private one, only if /run/lock is not writable).
"""

import ctypes
import fcntl
import hashlib
import os
import re
import sys
import tempfile
from pathlib import Path

from pneubend_cli.core.errors import InputError

# Every lock file a claim writes starts so; an existing file that does not is never written to.
LOCK_FILE_HEADER = b"pneubend claim"
_SHARED_LOCK_DIR = Path("/run/lock")
_HOLDER_BYTES = 4096


class Claim:
    """A held claim; `release` (or the end of the process) drops it."""

    def __init__(self, path: Path, fd: int):
        self.path = path
        self._fd: int | None = fd

    def release(self) -> None:
        """Drop the claim; harmless twice."""
        if self._fd is not None:
            os.close(self._fd)  # closing the file releases its lock
            self._fd = None


def claim(path: Path, what: str) -> Claim:
    """Hold `path`'s lock, or raise InputError naming `what` and the process that holds it.

    Nothing else is touched before the lock is held, so a refusal changes nothing.
    """
    try:
        fd = os.open(path, os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW, 0o666)
    except OSError as exc:
        raise InputError(f"{what}: cannot open its lock file {path} ({exc.strerror})") from None
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        holder = os.pread(fd, _HOLDER_BYTES, 0).decode(errors="replace").strip()
        os.close(fd)
        holder = holder.removeprefix(LOCK_FILE_HEADER.decode()).strip(": ") or "another process"
        raise InputError(f"{what}: in use by {holder} (lock file {path}); wait until it ends, or stop it") from None
    previous = os.pread(fd, len(LOCK_FILE_HEADER), 0)
    if previous and previous != LOCK_FILE_HEADER:
        os.close(fd)
        raise InputError(f"{what}: {path} exists and is not a pneubend lock file; remove it or give another path")
    os.ftruncate(fd, 0)
    program = os.path.basename(sys.argv[0]) if sys.argv and sys.argv[0] else "python"
    command = " ".join(["pneubend" if program == "__main__.py" else program, *sys.argv[1:]])  # -m pneubend_cli
    os.pwrite(fd, LOCK_FILE_HEADER + f": process {os.getpid()} ({command})\n".encode(errors="replace"), 0)
    return Claim(path, fd)


def board_lock_path(device: str, rig: str) -> Path:
    """The lock file of board `device` of rig `rig` ("" for the boards of this host, see `emulated_rig_name`)."""
    lock_dir = _SHARED_LOCK_DIR if os.access(_SHARED_LOCK_DIR, os.W_OK | os.X_OK) else Path(tempfile.gettempdir())
    readable = re.sub(r"[^A-Za-z0-9_.-]", "_", device)
    digest = hashlib.sha256(f"{rig}\0{device}".encode()).hexdigest()[:12]
    return lock_dir / f"pneubend-daq-{readable}-{digest}.lock"


# The rig emulator's driver libraries name the rig they serve through this function (no driver's own).
RIG_NAME_FUNCTION = "RigEmuClientPath"
_RIG_NAME_BYTES = 4096


def emulated_rig_name(function) -> str:
    """The rig an emulated driver library serves, by its `RigEmuClientPath` (a ctypes function): its shared file.

    A vendor's driver serves the boards of its host, whose device names are unique there
    (rig ""). The rig emulator may serve several emulated rigs on one host, all with the
    same device names, so their boards are claimed by device name and shared file.
    """
    function.argtypes, function.restype = [ctypes.c_char_p, ctypes.c_long], ctypes.c_long
    buffer = ctypes.create_string_buffer(_RIG_NAME_BYTES)
    if function(buffer, _RIG_NAME_BYTES) != 0:
        raise OSError(f"{RIG_NAME_FUNCTION} failed (a path longer than {_RIG_NAME_BYTES} bytes?)")
    return os.path.realpath(buffer.value.decode(errors="surrogateescape"))
