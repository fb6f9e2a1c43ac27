"""The one place that reads a text file the user gives: config, plant fragment, CSV, saved log or manifest.

Every input is UTF-8 (a UTF-8 byte-order mark is dropped). A file in another encoding, binary data, a file
that is not a regular file (refused before it is opened, so reading never blocks) or one over the caller's
limit is an InputError naming the file, line and byte offset. `read_json_object` reads strict JSON: an
object at the top, no `NaN` or `Infinity`, no key given twice in one object.
"""

import codecs
import json
import re
import stat
from pathlib import Path
from typing import Any

from pneubend_cli.core.errors import InputError, a_or_an, file_noun

_BOMS_OF_OTHER_ENCODINGS = {
    codecs.BOM_UTF32_LE: "UTF-32",  # before UTF-16 LE: it starts with the same two bytes
    codecs.BOM_UTF32_BE: "UTF-32",
    codecs.BOM_UTF16_LE: "UTF-16",
    codecs.BOM_UTF16_BE: "UTF-16",
}


def read_text(path: Path, what: str, max_bytes: int | None = None) -> str:
    """The decoded text of `path`, a `what` ("config", "reference CSV", ...), without a UTF-8 BOM.

    Raises InputError when the file is missing, not a regular file, larger than
    `max_bytes`, or not UTF-8 text.
    """
    size = regular_file_size(path, what)
    if max_bytes is not None and size > max_bytes:
        raise InputError(f"{path}: {what} is {_mib(size)}, over the limit of {_mib(max_bytes)} for {a_or_an(what)}")
    try:
        with path.open("rb") as handle:
            data = handle.read() if max_bytes is None else handle.read(max_bytes + 1)
    except OSError as exc:
        raise InputError(f"{path}: cannot read {what} ({exc.strerror})") from None
    if max_bytes is not None and len(data) > max_bytes:  # it grew since the size was checked
        raise InputError(f"{path}: {what} is over the limit of {_mib(max_bytes)} for {a_or_an(what)}")
    return decode_utf8(path, what, data)


def read_json_object(path: Path, what: str, max_bytes: int | None = None) -> dict[str, Any]:
    """The JSON object in `path`, a `what` ("manifest", "model file"), read strictly (see the module).

    Raises InputError as `read_text` does, and when the text is not strict JSON or not an object.
    """
    text = read_text(path, what, max_bytes)
    try:
        data = json.loads(text, parse_constant=_refuse_constant, object_pairs_hook=_unique_keys)
    except json.JSONDecodeError as exc:
        raise InputError(f"{path}:{exc.lineno}:{exc.colno}: {what} is not valid JSON ({exc.msg})") from None
    except _ConstantError as exc:  # where the first one starts a value (the parser stops there)
        first = re.search(rf"[\[:,]\s*({re.escape(str(exc))})", text)
        line, column = line_and_column(text, first.start(1) if first else 0)
        raise InputError(
            f"{path}:{line}:{column}: {what} is not strict JSON: {exc} is not a number (an undefined figure is null)"
        ) from None
    except _DuplicateKeyError as exc:
        raise InputError(f"{path}: {what} is not strict JSON: key {str(exc)!r} given twice in one object") from None
    except RecursionError:
        raise InputError(f"{path}: {what} nests its objects or lists too deep to be read") from None
    except ValueError:  # a whole number of more than 4300 digits, which Python refuses to convert
        raise InputError(f"{path}: {what} holds a whole number too long to be read (over 4300 digits)") from None
    if not isinstance(data, dict):
        raise InputError(f"{path}: {what} is not a JSON object (got {type(data).__name__})")
    return data


class _ConstantError(ValueError):
    """`NaN`, `Infinity` or `-Infinity` met (its name is the message)."""


class _DuplicateKeyError(ValueError):
    """A key met twice in one object (the key is the message)."""


def _refuse_constant(name: str) -> float:
    raise _ConstantError(name)


def _unique_keys(pairs: list[tuple[str, object]]) -> dict:
    data: dict[str, object] = {}
    for key, value in pairs:
        if key in data:
            raise _DuplicateKeyError(key)
        data[key] = value
    return data


def regular_file_size(path: Path, what: str) -> int:
    """Size in bytes of `path`, checked to be a regular file without opening it."""
    if not str(path):
        raise InputError(f"empty path given for the {what}")
    try:
        info = path.stat()
    except FileNotFoundError:
        raise InputError(f"{path}: {file_noun(what)} not found") from None
    except OSError as exc:
        raise InputError(f"{path}: cannot read {what} ({exc.strerror})") from None
    except ValueError:  # a NUL character in the name
        raise InputError(f"{str(path)!r}: a file name cannot hold a NUL character") from None
    if stat.S_ISDIR(info.st_mode):
        raise InputError(f"{path}: is a directory; expected {a_or_an(file_noun(what))}")
    if not stat.S_ISREG(info.st_mode):
        raise InputError(f"{path}: not a regular file (a device, FIFO or socket); expected {a_or_an(file_noun(what))}")
    return info.st_size


def decode_utf8(path: Path, what: str, data: bytes) -> str:
    """`data` as text; a UTF-8 BOM is dropped, other encodings and binary data are errors."""
    if data.startswith(codecs.BOM_UTF8):
        data = data[len(codecs.BOM_UTF8) :]
    for bom, encoding in _BOMS_OF_OTHER_ENCODINGS.items():
        if data.startswith(bom):
            raise InputError(f"{path}:1: {what} is {encoding} text (byte-order mark at offset 0); save it as UTF-8")
    nul = data.find(b"\0")
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        offset = exc.start if nul < 0 else min(exc.start, nul)
    else:
        if nul < 0:
            return text
        offset = nul
    line, column = line_and_column(data, offset)
    kind = "a NUL byte (binary data)" if offset == nul else f"byte 0x{data[offset]:02x}, not valid UTF-8"
    raise InputError(
        f"{path}:{line}:{column}: {what} is not UTF-8 text: {kind} at byte offset {offset}; save it as UTF-8"
    )


def line_and_column(data: str | bytes, offset: int) -> tuple[int, int]:
    """1-based line and column of an offset into text (in characters) or data (in bytes)."""
    newline = b"\n" if isinstance(data, bytes) else "\n"
    return data.count(newline, 0, offset) + 1, offset - (data.rfind(newline, 0, offset) + 1) + 1


def _mib(size_bytes: int) -> str:
    return f"{size_bytes / 2**20:.1f} MiB"
