"""Numbers written as text (CSV cells, options, YAML scalars, config strings): the one rule for all of them.

Python reads `"1_0"` as 10 and digits of any script; YAML 1.1 reads `1_0` as 10, `1:30` as 90, `010` as 8
and `yes`/`on` as booleans. So a number here has ASCII digits, a sign, a point and an exponent only, a whole
number no leading zero, and a boolean is never a number.
"""

import re
import types
import typing
from typing import Any


def holds_numbers(annotation: Any) -> bool:
    """Whether a type annotation takes ints or floats (alone, in a union, as list items, annotated)."""
    if annotation in (int, float):
        return True
    origin = typing.get_origin(annotation)
    if origin in (typing.Union, types.UnionType, list, typing.Annotated):
        return any(holds_numbers(arg) for arg in typing.get_args(annotation))
    return False


_PREFIXED = re.compile(r"[-+]?0([xXoObB])[0-9a-fA-F_]+")
_LEADING_ZERO = re.compile(r"[-+]?0[0-9_]+")
_BASES = {"x": "hexadecimal (0x)", "o": "octal (0o)", "b": "binary (0b)"}


def number_problem(text: str) -> str | None:
    """Why `text`, which reads as a number in Python or YAML 1.1, must not be taken as one; None if it may."""
    text = text.strip()
    prefixed = _PREFIXED.fullmatch(text)
    if prefixed:
        return f"{text!r}: {_BASES[prefixed.group(1).lower()]} notation is not accepted; write the value in decimal"
    if _LEADING_ZERO.fullmatch(text):
        sign, digits = ("-" if text.startswith("-") else ""), text.replace("_", "").lstrip("+-").lstrip("0")
        return (
            f"{text!r}: a whole number with a leading zero is not accepted (YAML reads it as octal, Python as "
            f"decimal); write {sign}{digits or '0'}"
        )
    if not text.isascii() and _reads_as_number(text):
        return f"{text!r}: digits other than ASCII 0-9 are not accepted in a number"
    if "_" in text and _reads_as_number(text.replace(":", "")):
        return f"{text!r}: '_' is not allowed in a number (write {text.replace('_', '')!r})"
    if ":" in text and _reads_as_number(text.replace(":", "")):
        return f"{text!r}: a base-60 number (h:m:s) is not accepted; write the value in its unit"
    return None


def boolean_problem(value: object) -> str | None:
    """Why `value`, given for a number, must not be taken as one (a boolean: YAML's yes/no/on/off/true/false)."""
    if isinstance(value, bool):
        return f"{value} is a boolean, not a number (YAML reads yes, no, on, off, true, false as booleans)"
    return None


def _reads_as_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True
