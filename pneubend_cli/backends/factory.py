"""Build the backend a config asks for."""

from pneubend_cli.backends.base import Backend
from pneubend_cli.backends.daq import DaqBackend
from pneubend_cli.backends.sim import SimBackend
from pneubend_cli.config.experiment import ExperimentConfig


def make_backend(config: ExperimentConfig) -> Backend:
    """The twin (`sim`) or the rig (`daq`, opened now: InputError if its library or boards are missing)."""
    if config.backend == "sim":
        return SimBackend(config.plant, config.controller.dt_s)
    return DaqBackend(config.daq, config.controller.dt_s, config.controller.inner.valve_neutral_v)
