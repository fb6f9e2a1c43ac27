"""What a package registers to provide a backend: its name, its settings model and how to open it.

A package offers a backend by declaring an entry point in the group `pneubend.backends`
whose object is a `BackendPlugin`:

    [project.entry-points."pneubend.backends"]
    myrig = "my_package:PLUGIN"

and `backend: myrig` in a config then selects it. Its settings are the config's top-level
section of the same name (`myrig:`), validated by `settings_model` when the config is
loaded, like every other section (an error names the file and line). The built-in
backends (`sim`, `daq`) are registered the same way, in pneubend's own metadata.
"""

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, NamedTuple

from pydantic import BaseModel

from pneubend_cli.backends.base import Backend


class BackendContext(NamedTuple):
    """What pneubend's loop fixes for every backend: the tick and the controller's valve neutral."""

    dt_s: float  # the control period; a backend paces (or simulates) one tick per `step` at it
    valve_neutral_v: float  # the valve voltage that holds the pressure, as the controller sees it


@dataclass(frozen=True)
class BackendPlugin:
    """A backend as registered.

    Parameters
    ----------
    open : callable
        ``open(settings, context) -> Backend``: the backend opened and ready (hardware
        connected, valve at vent). It raises `InputError` when the hardware or its driver
        cannot be reached, naming the setting to check.
    settings_model : pydantic model class, optional
        The model of the backend's config section; ``None`` when it takes no settings.
        Make it strict (``extra="forbid"``) so that a typo is an error, not a default.
    section : str, optional
        The config section holding the settings, by default the backend's entry-point name.
        Only built-ins whose settings predate the registry (`sim` reads `plant:`) set it.
    simulated : bool
        True for a backend that keeps no real time and drives no hardware (the twin): tuning and
        studies run on it freely, while a hardware backend needs the commands' rig options.
    """

    open: Callable[[Any, BackendContext], Backend]
    settings_model: type[BaseModel] | None = None
    section: str | None = None
    simulated: bool = False
