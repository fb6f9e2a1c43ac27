"""Objects that installed packages register under an entry-point group, by name (`importlib.metadata`).

Low in the package so that the config (a backend's settings model) and the backend factory see one registry.
"""

from functools import cache
from importlib.metadata import entry_points
from typing import Any

from pneubend_cli.core.errors import InputError

BACKENDS_GROUP = "pneubend.backends"


@cache
def registered(group: str) -> dict[str, Any]:
    """Every object registered under `group`, loaded, by entry-point name (sorted); one that cannot be loaded is
    an InputError naming it and its target."""
    found = {}
    for point in sorted(entry_points(group=group), key=lambda p: p.name):
        if point.name in found:
            continue  # one distribution installed twice (an editable and a built copy): the first wins
        try:
            found[point.name] = point.load()
        except Exception as exc:  # an installed plug-in's import error, whatever it is
            raise InputError(
                f"entry point {point.name!r} of group {group} ({point.value}) cannot be loaded: "
                f"{type(exc).__name__}: {exc}"
            ) from None
    return found
