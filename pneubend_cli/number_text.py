"""Numbers written as text (CSV cells, options, YAML scalars, config strings): the one rule for all of them.

Python's `float` and `int` accept `_` between digits (`"1_0"` reads as 10), and YAML 1.1
reads `1_0` as 10 and `1:30` as 90 (base 60); a typo then passes as a different
number. A number here is written with digits, a sign, a point and an exponent only.
"""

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


def parse_float(text: str) -> float:
    """`text` as a float; ValueError if it is not a number as the project writes them (see `number_problem`)."""
    problem = number_problem(text)
    if problem:
        raise ValueError(problem)
    return float(text)


def parse_int(text: str) -> int:
    """`text` as a whole number; ValueError if it is not one, or is written with `_` separators."""
    problem = number_problem(text)
    if problem:
        raise ValueError(problem)
    return int(text)


def number_problem(text: str) -> str | None:
    """Why `text`, which reads as a number in Python or YAML 1.1, must not be taken as one; None if it may."""
    if "_" in text and _reads_as_number(text.replace(":", "")):
        return f"{text!r}: '_' is not allowed in a number (write {text.replace('_', '')!r})"
    if ":" in text and _reads_as_number(text.replace(":", "")):
        return f"{text!r}: a base-60 number (h:m:s) is not accepted; write the value in its unit"
    return None


def _reads_as_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True
