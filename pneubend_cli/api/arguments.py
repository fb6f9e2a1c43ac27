"""The API's boundary: every public function's arguments checked against its annotations, in one place.

`checked` wraps a function so that an argument of the wrong kind (a string where a list
of strings is expected, a mapping where a list of ``PATH=VALUE`` strings is, a number
given as text) is an InputError naming the function, the parameter, what it got and
what it takes, before anything runs; never a TypeError from deep inside. A bool is not
taken for a number, an array of booleans or complex numbers not for an array of numbers,
and a string is never a sequence (of its letters).
"""

import functools
import inspect
import numbers
import sys
import types
import typing
from collections.abc import Callable, Sequence
from typing import Any, TypeVar

from pneubend_cli.core.errors import InputError, a_or_an

F = TypeVar("F", bound=Callable[..., Any])


def checked(function: F) -> F:
    """`function`, its arguments checked against its annotations when it is called (see the module)."""
    signature = inspect.signature(function)
    hints = {key: value for key, value in function.__annotations__.items() if key != "return"}
    name = function.__qualname__.replace(".__init__", "")

    @functools.wraps(function)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        try:
            bound = signature.bind(*args, **kwargs)
        except TypeError as exc:
            raise InputError(f"{name}: {exc}") from None
        for parameter, value in bound.arguments.items():
            expected = hints.get(parameter)
            if expected is not None and not _matches(value, expected):
                raise InputError(
                    f"{name}: {parameter}={_shown(value)} is {_kind(value)}; expected {_described(expected)}"
                )
        return function(*args, **kwargs)

    return typing.cast(F, wrapper)


def _matches(value: Any, expected: Any) -> bool:
    origin, args = typing.get_origin(expected), typing.get_args(expected)
    if expected is Any or isinstance(expected, str | typing.ForwardRef):  # a name only type checkers resolve
        return True
    if expected is None or expected is type(None):
        return value is None
    if origin in (typing.Union, types.UnionType):
        return any(_matches(value, arg) for arg in args)
    if origin is typing.Literal:
        return value in args
    if origin is typing.Annotated:
        return _matches(value, args[0])
    if origin in (Sequence, list, tuple):
        if isinstance(value, str | bytes) or not isinstance(value, Sequence):  # an array is named as such
            return False
        items = typing.cast(Sequence[object], value)
        return not args or all(_matches(item, args[0]) for item in items)
    # numpy is looked up, not imported: if it is not loaded, no argument is a numpy object (and the
    # command line, which checks its configs here, starts without it).
    np = sys.modules.get("numpy")
    booleans = (bool, np.bool_) if np else (bool,)
    if expected is bool:
        return isinstance(value, booleans)
    if expected is int:
        return isinstance(value, numbers.Integral) and not isinstance(value, booleans)
    if expected is float:
        return isinstance(value, numbers.Real) and not isinstance(value, booleans) and not _too_large(value)
    if np is not None and expected is np.ndarray:  # an array of numbers: not of booleans, complex, text, objects
        return isinstance(value, np.ndarray) and value.dtype.kind in "iuf"
    return isinstance(value, origin or expected)


def _described(expected: Any, article: bool = True) -> str:
    """What `expected` takes, in words: "a str or a path", "a list of str"."""
    origin, args = typing.get_origin(expected), typing.get_args(expected)
    if expected is None or expected is type(None):
        return "None"
    if origin in (typing.Union, types.UnionType):
        return " or ".join(dict.fromkeys(_described(arg, article) for arg in args))
    if origin is typing.Literal:
        return " or ".join(repr(arg) for arg in args)
    if origin is typing.Annotated:
        return _described(args[0], article)
    if origin in (Sequence, list, tuple):
        name = f"list of {_described(args[0], article=False)}" if args else "list"
    else:
        qualname = getattr(expected, "__qualname__", None)
        fallback = str(getattr(expected, "__name__", expected))
        name = _NAMES.get(qualname, fallback) if isinstance(qualname, str) else fallback
    return a_or_an(name) if article and name != "True or False" else name


_NAMES = {  # by qualified name, so that numpy need not be imported to name its arrays
    "int": "whole number",
    "float": "number",
    "bool": "True or False",
    "dict": "mapping",
    "PathLike": "path",
    "ndarray": "array of real numbers",
}


def _too_large(value: numbers.Real) -> bool:
    """Whether `value` is a whole number beyond every float (Python's ints have no bound; float() raises)."""
    return isinstance(value, numbers.Integral) and abs(int(value)) > sys.float_info.max


def _kind(value: Any) -> str:
    if value is None:
        return "None"
    if isinstance(value, numbers.Integral) and _too_large(value):
        return f"{a_or_an(type(value).__name__)} too large for a float (beyond {sys.float_info.max:.2g})"
    return a_or_an(type(value).__name__)


def _shown(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 60 else f"{text[:57]}..."
