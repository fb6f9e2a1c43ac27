"""Directories that outputs go to, made and checked before anything is computed or written."""

import os
from os import PathLike
from pathlib import Path

from pneubend_cli.errors import InputError

# The longest file or directory name most file systems take; the outputs' own names stay well inside it.
MAX_NAME_BYTES = 255


def output_parent(text: str | PathLike[str], what: str | None = None) -> Path:
    """`text`, a directory that output goes to (`--out`, an API's `out`), as a path: refused at once if it cannot
    be a directory. An empty value (which `Path` would read as the working directory) and an existing file, or
    a path through one, are InputErrors (naming `what`, the option or parameter, if given), before anything runs.
    """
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
