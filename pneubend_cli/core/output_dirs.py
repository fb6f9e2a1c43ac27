"""Directories that outputs go to, made and checked before anything is computed or written."""

import errno
import os
from os import PathLike
from pathlib import Path
from typing import BinaryIO

from pneubend_cli.core.errors import InputError

# The longest file or directory name most file systems take; the outputs' own names stay well inside it.
MAX_NAME_BYTES = 255


def output_parent(text: str | PathLike[str], what: str | None = None) -> Path:
    """`text`, a directory that output goes to (`--out`, an API's `out`), as a path; an InputError naming `what`
    if it cannot be one: empty (which `Path` reads as the working directory), a file, or a path through one."""
    named = f"{what} " if what else ""
    if not str(text).strip():
        raise InputError(f"{named}{text!r}: empty path; give a directory (use . for the working directory)")
    try:
        path = Path(text).expanduser()  # as pandas would expand it when it writes a table there: one place for all
    except RuntimeError:  # `~user` of no such user
        raise InputError(f"{named}{text}: no home directory for {Path(text).parts[0]!r}") from None
    try:
        for existing in (path, *path.parents):
            if existing.exists():
                if not existing.is_dir():
                    where = "" if existing == path else f" ({existing} is a file)"
                    raise InputError(f"{named}{text}: not a directory{where}")
                break
    except OSError as exc:  # a name too long, a NUL in it
        raise InputError(f"{named}{text}: cannot be a directory ({exc.strerror})") from None
    except ValueError:
        raise InputError(f"{named}{text!r}: a directory name cannot hold a NUL character") from None
    if any(len(os.fsencode(part)) > MAX_NAME_BYTES for part in path.parts):
        raise InputError(f"{named}{text}: a name in it is longer than {MAX_NAME_BYTES} bytes")
    return path


def output_directory(path: Path) -> Path:
    """Make `path` (and its parents) if needed and check it can be written; an InputError if not."""
    try:
        path.mkdir(parents=True, exist_ok=True)
    except FileExistsError:
        raise InputError(f"{path}: is a file, not a directory") from None
    except OSError as exc:
        raise InputError(f"{path}: cannot create the output directory ({exc.strerror})") from None
    if not os.access(path, os.W_OK | os.X_OK):
        raise InputError(f"{path}: output directory is not writable")
    return path


# A file in a result directory may have been replaced by a link elsewhere: writers open through `create_output`
# or `replace_output`, readers that copy a file into a page check it with `own_file`.
_NO_FOLLOW_CREATE = os.O_WRONLY | os.O_CREAT | os.O_TRUNC | os.O_NOFOLLOW | getattr(os, "O_CLOEXEC", 0)


def create_output(path: Path) -> BinaryIO:
    """`path` opened for writing (made or emptied), never through a symbolic link: a link there (to a file
    outside, say) is an InputError naming it, and nothing is written."""
    try:
        descriptor = os.open(path, _NO_FOLLOW_CREATE, 0o666)
    except OSError as exc:
        if exc.errno == errno.ELOOP:
            raise InputError(f"{path}: a symbolic link; an output is never written through one") from None
        raise
    return os.fdopen(descriptor, "wb")


def replace_output(path: Path, data: bytes) -> None:
    """`data` as the whole of `path`, atomically: a temporary file beside it (never through a link) renamed over it."""
    tmp = path.with_name(path.name + ".tmp")
    tmp.unlink(missing_ok=True)
    try:
        descriptor = os.open(tmp, _NO_FOLLOW_CREATE | os.O_EXCL, 0o666)
        with os.fdopen(descriptor, "wb") as handle:
            handle.write(data)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def own_file(directory: Path, name: str, what: str) -> Path:
    """`directory/name`, checked to be the directory's own file: no symbolic link, not resolving elsewhere."""
    path = directory / name
    if path.is_symlink():
        raise InputError(f"{path}: the {what} is a symbolic link; a result directory's files are read only as its own")
    if path.exists() and path.resolve().parent != directory.resolve():
        raise InputError(f"{path}: the {what} resolves outside {directory}")
    return path
