"""Build the backend a config asks for, from the registry of installed backends (backends/plugin.py)."""

from pneubend_cli.backends.base import Backend
from pneubend_cli.backends.plugin import BackendContext, BackendPlugin
from pneubend_cli.config.experiment import ExperimentConfig
from pneubend_cli.core.errors import InputError
from pneubend_cli.core.plugins import BACKENDS_GROUP, registered


def make_backend(config: ExperimentConfig) -> Backend:
    """The config's backend, opened (InputError if its library, port or boards are missing)."""
    plugin = backend_plugin(config.backend)
    context = BackendContext(config.controller.dt_s, config.controller.inner.valve_neutral_v)
    return plugin.open(config.backend_settings(), context)


def backend_plugin(name: str) -> BackendPlugin:
    """The registered backend `name`; an InputError if what is registered under it is no BackendPlugin."""
    plugin = registered(BACKENDS_GROUP)[name]
    if not isinstance(plugin, BackendPlugin):
        raise InputError(
            f"backend {name!r}: its entry point in {BACKENDS_GROUP} gives a {type(plugin).__name__}, "
            "not a pneubend_cli.backends.plugin.BackendPlugin"
        )
    return plugin
