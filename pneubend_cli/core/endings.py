"""How a command ended: one mapping from the way the work stopped to a status and an exit code (design §5).

Every command that writes a directory records its ending in the manifest through `recorded`; the command
line turns the same ending into one line on stderr and the exit code (`cli.app.reported`). The codes
are one table, `EXIT_TABLE`. Exit code 5 is no status of its own: the rig's vent could not be confirmed
after whatever ended the work, which its details keep (`ending.kind: vent_unconfirmed`, `ending.after`).
"""

import errno
import os
import signal
import traceback
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, NamedTuple

from pneubend_cli.core.errors import Diverged, InputError, RigFault, VentUnconfirmed
from pneubend_cli.core.log_formats import LOG_FILES
from pneubend_cli.core.stop_signals import Terminated, ending_recorded, signals_held

TRACEBACK_FILE = "traceback.txt"


class ExitCode(NamedTuple):
    """One row of the exit-code table: the code, the manifest's status, when."""

    code: int
    status: str
    when: str


# Codes of their own beside a status's: a vent not confirmed (after any ending), a SIGHUP's termination.
EXIT_VENT_UNCONFIRMED = 5
EXIT_SIGHUP = 129
# The one table of exit codes: every command exits through it, and the docs print it (`exit_code_table`).
EXIT_TABLE = (
    ExitCode(0, "completed", "the work finished and every figure reported is finite"),
    ExitCode(1, "failed", "an unexpected error (a bug): its message and the path of the saved traceback.txt"),
    ExitCode(2, "bad_input", "a config, option, file or data rejected before anything ran (nothing written); "
                             "also: the rig is in use"),
    ExitCode(3, "fault", "an interlock, an implausible sensor, frozen readings, too many overruns, a driver error"),
    ExitCode(4, "diverged", "the loop's values became non-finite or left physical bounds by orders of magnitude"),
    ExitCode(EXIT_VENT_UNCONFIRMED, "fault", "the vent after any ending could not be confirmed "
                                             "(`ending.kind: vent_unconfirmed`)"),
    ExitCode(130, "interrupted", "SIGINT (Ctrl-C)"),
    ExitCode(143, "terminated", "SIGTERM"),
    ExitCode(EXIT_SIGHUP, "terminated", "SIGHUP"),
)  # fmt: skip
# Status -> its exit code, the first row of each status (pairs reversed: in a dict the last one wins).
EXIT_CODES = dict(reversed([(row.status, row.code) for row in EXIT_TABLE]))
_SIGNAL_EXIT = {signal.SIGTERM: EXIT_CODES["terminated"], signal.SIGHUP: EXIT_SIGHUP}


def exit_code_table() -> str:
    """The exit-code table as Markdown, for the docs."""
    lines = ["| exit | status | when |", "|---|---|---|"]
    return "\n".join(lines + [f"| {row.code} | `{row.status}` | {row.when} |" for row in EXIT_TABLE])


@dataclass(frozen=True)
class Ending:
    """How the work ended: the manifest's `status`, the exit code, a one-line message and details."""

    status: str
    exit_code: int
    message: str = ""
    details: dict[str, Any] = field(default_factory=dict)

    @property
    def failed(self) -> bool:
        """An unexpected error, a bug: its traceback is saved (a full disk is no bug, and has no room for one)."""
        return self.status == "failed" and self.details.get("kind") != DISK_FULL


def ending_of(exc: BaseException | None) -> Ending:
    """The ending an exception (or None: normal completion) stands for."""
    if exc is None:
        return Ending("completed", EXIT_CODES["completed"])
    if isinstance(exc, KeyboardInterrupt):
        return Ending("interrupted", EXIT_CODES["interrupted"], "interrupted", {"signal": "SIGINT"})
    if isinstance(exc, Terminated):
        name = signal.Signals(exc.signum).name
        code = _SIGNAL_EXIT.get(exc.signum, EXIT_CODES["terminated"])
        return Ending("terminated", code, f"terminated by {name}", {"signal": name})
    if isinstance(exc, VentUnconfirmed):
        return _vent_unconfirmed(exc)
    if isinstance(exc, InputError):
        return Ending("bad_input", EXIT_CODES["bad_input"], f"error: {exc}")
    if isinstance(exc, RigFault):
        return Ending("fault", EXIT_CODES["fault"], f"fault ({exc.kind}): {exc}", {"kind": exc.kind})
    if isinstance(exc, Diverged):
        return Ending("diverged", EXIT_CODES["diverged"], f"diverged: {exc}", exc.details())
    if (full := _no_space(exc)) is not None:
        message = f"failed: no space left to write ({full}); free some space, then run it again"
        return Ending("failed", EXIT_CODES["failed"], message, {"kind": DISK_FULL})
    return Ending("failed", EXIT_CODES["failed"], f"failed: {type(exc).__name__}: {exc}")


# A full disk or quota: the work's failed ending, recorded in the space `recorded` reserved for it.
DISK_FULL = "disk_full"
_NO_SPACE = (errno.ENOSPC, errno.EDQUOT)
_SQLITE_FULL = 13  # SQLite's SQLITE_FULL; PostgreSQL's disk_full is SQLSTATE 53100


def _no_space(exc: BaseException) -> str | None:
    """What said the disk is full, if `exc` or an exception it was raised from (a study storage's) says so."""
    seen: BaseException | None = exc
    for _ in range(32):  # a chain of causes, bounded should one loop back
        if seen is None:
            break
        if isinstance(seen, OSError) and seen.errno in _NO_SPACE:
            return f"{seen.filename}: {os.strerror(seen.errno)}" if seen.filename else os.strerror(seen.errno)
        if getattr(seen, "sqlite_errorcode", None) == _SQLITE_FULL or getattr(seen, "sqlstate", None) == "53100":
            return str(seen)
        seen = seen.__cause__ or seen.__context__
    return None


def _vent_unconfirmed(exc: VentUnconfirmed) -> Ending:
    """The ending of an unconfirmed vent, after the ending it interrupted (its context; None: completed)."""
    interrupted = exc.__context__
    while isinstance(interrupted, VentUnconfirmed):  # vented again after a failed vent: the first cause
        interrupted = interrupted.__context__
    after = ending_of(interrupted)
    details = {"kind": exc.kind, "reason": exc.reason, "after": {"status": after.status, **after.details}}
    if after.message:
        details["after"]["message"] = after.message
    return Ending("fault", EXIT_VENT_UNCONFIRMED, f"fault ({exc.kind}) after {after.message or 'completion'}", details)


def record_ending(manifest: dict[str, Any], manifest_path: Path | None, exc: BaseException | None) -> Ending:
    """`manifest` with how the work ended, written to `manifest_path` (a bug's traceback beside it), if any."""
    from pneubend_cli.core.rundir import write_json

    ending = ending_of(exc)
    manifest["status"] = ending.status
    manifest["error"] = ending.message or None
    if ending.details:
        manifest["ending"] = ending.details
    if manifest_path is None:
        return ending
    if ending.failed:
        manifest["traceback_file"] = save_traceback(manifest_path.parent, exc).name
    write_json(manifest_path, manifest)
    return ending


def save_traceback(directory: Path, exc: BaseException) -> Path:
    """The exception's traceback in `directory`/traceback.txt (kept if already saved for it)."""
    path = directory / TRACEBACK_FILE
    if not path.exists():
        path.write_text("".join(traceback.format_exception(exc)))
    return path


@contextmanager
def recorded(
    manifest: dict[str, Any],
    manifest_path: Path | None,
    final: Callable[[], dict[str, Any]] | None = None,
    prune_unfinished: bool = False,
) -> Iterator[None]:
    """Context: however the block ends, record its ending in the manifest (`record_ending`); an exception
    propagates. With no `manifest_path` (work kept in memory) only the mapping is updated.

    `final()` supplies fields known only at the end (wall time, what ran), on every ending. With
    `prune_unfinished`, an ending other than completed removes the outputs only completed work has
    (`prune_unfinished_outputs`). A stop signal while the ending is recorded waits for the manifest
    (`signals_held`); once the outermost block's ending is recorded, a stop signal exits with its code
    (`stop_signals.ending_recorded`).
    """
    _open_blocks[0] += 1
    exc: BaseException | None = None
    try:
        if manifest_path is not None:
            _reserve(manifest_path)
        yield
    except BaseException as raised:
        exc = raised
        raise
    finally:
        with signals_held():
            _open_blocks[0] -= 1
            if manifest_path is not None:
                _reserved(manifest_path).unlink(missing_ok=True)  # its room is the ending's
            if final is not None:
                manifest.update(final())
            if exc is not None and prune_unfinished and manifest_path is not None:
                prune_unfinished_outputs(manifest_path.parent)
            ending = record_ending(manifest, manifest_path, exc)
            if _open_blocks[0] == 0:
                where = ending.status if manifest_path is None else f"{ending.status}, in {manifest_path}"
                ending_recorded(ending.exit_code, where)


# Room held for the ending while the work runs, so that a full disk still lets it be recorded.
RESERVE_BYTES = 256 * 1024


def _reserved(manifest_path: Path) -> Path:
    return manifest_path.with_name(f".{manifest_path.name}.reserve")


def _reserve(manifest_path: Path) -> None:
    """Hold RESERVE_BYTES beside the manifest, freed when the ending is recorded (no room: the work's ending)."""
    if manifest_path.parent.is_dir():
        descriptor = os.open(_reserved(manifest_path), os.O_WRONLY | os.O_CREAT | os.O_TRUNC | os.O_NOFOLLOW, 0o600)
        with os.fdopen(descriptor, "wb") as handle:
            handle.write(bytes(RESERVE_BYTES))


# What a directory keeps when its work did not complete: what records the ending and what ran.
UNFINISHED_KEEPS = ("*config.yaml", "manifest.json", TRACEBACK_FILE, *LOG_FILES.values(), "partial_*.csv")
# Blocks of `recorded` open now (nested: a compare's runs inside the compare).
_open_blocks = [0]


def prune_unfinished_outputs(directory: Path) -> None:
    """Remove the files of `directory` that only completed work has (all but UNFINISHED_KEEPS); the
    directories inside (a compare's completed runs) are kept."""
    for path in directory.iterdir():
        if path.is_file() and not any(path.match(pattern) for pattern in UNFINISHED_KEEPS):
            path.unlink(missing_ok=True)
