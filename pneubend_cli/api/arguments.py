"""The API's boundary: every public function's arguments validated against its annotations by pydantic.

`validated` is `validate_call` in strict mode (a bool is no number, a text no number nor a sequence of its
letters); its ValidationError becomes an InputError naming the function and each argument refused. numpy
scalars are taken as the Python numbers they hold.
"""

import functools
import inspect
import sys
from collections.abc import Callable
from typing import Any, TypeVar, cast

from pydantic import ConfigDict, ValidationError, validate_call

from pneubend_cli.core.errors import InputError

F = TypeVar("F", bound=Callable[..., Any])

_STRICT = ConfigDict(strict=True, arbitrary_types_allowed=True)


def validated(function: F) -> F:
    """`function`, its arguments validated when it is called (see the module)."""
    call = validate_call(config=_STRICT)(function)
    name = function.__qualname__.replace(".__init__", "")
    parameters = list(inspect.signature(function).parameters)

    @functools.wraps(function)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        args, kwargs = tuple(_python(a) for a in args), {k: _python(v) for k, v in kwargs.items()}
        try:
            return call(*args, **kwargs)
        except ValidationError as exc:
            if exc.title != function.__qualname__:  # raised by the function's own work, not by its arguments
                raise
            given = {**dict(zip(parameters, args)), **kwargs}
            raise InputError(f"{name}: {_problems(exc, parameters, given)}") from None

    return cast(F, wrapper)


def _python(value: Any) -> Any:
    """A numpy scalar as the Python number it holds (numpy looked up, not imported: the command line starts
    without it)."""
    np = sys.modules.get("numpy")
    return value.item() if np is not None and isinstance(value, np.generic) else value


def _problems(exc: ValidationError, parameters: list[str], given: dict[str, Any]) -> str:
    """Each refused argument once (by name, also when given by position), its value, and pydantic's reasons."""
    by_argument: dict[str, list[str]] = {}
    for error in exc.errors(include_url=False):
        where = error["loc"][0] if error["loc"] else "arguments"
        argument = parameters[where] if isinstance(where, int) and where < len(parameters) else str(where)
        by_argument.setdefault(argument, []).append(error["msg"])
    return "; ".join(
        f"{argument}{f'={_shown(given[argument])}' if argument in given else ''}: {' or '.join(dict.fromkeys(why))}"
        for argument, why in by_argument.items()
    )


def _shown(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 60 else f"{text[:57]}..."
