"""Build the backend a config asks for."""

from pneubend_cli.backends.base import Backend
from pneubend_cli.backends.sim import SimBackend
from pneubend_cli.config.experiment import ExperimentConfig
from pneubend_cli.errors import InputError


def make_backend(config: ExperimentConfig) -> Backend:
    if config.backend == "sim":
        return SimBackend(config.plant, config.controller.dt_s)
    raise InputError(
        "backend 'daq' is not available yet in this version: the Contec driver and the real-time loop "
        "are still to come; use backend: sim"
    )
