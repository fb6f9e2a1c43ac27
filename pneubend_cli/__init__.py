"""pneubend: run, compare and identify hysteresis-compensating control of pneumatic bending actuators.

The Python API (README, "Use from Python")::

    import pneubend_cli as pb
    run = pb.simulate(method="two_dof")          # the twin, in memory
    run.metrics, run.log, run.plot("tracking")   # metrics, the log as a DataFrame, a figure
    run.save("results/my_run")                   # the run directory `pneubend run` writes

Every name below loads on first use, so `import pneubend_cli` stays cheap (no numba,
pandas or matplotlib until a name needs them).
"""

import importlib

# Public name -> the module that defines it.
_SOURCES = {
    "simulate": "pneubend_cli.api.simulation",
    "compare": "pneubend_cli.api.simulation",
    "identify": "pneubend_cli.api.studies",
    "tune": "pneubend_cli.api.studies",
    "robust": "pneubend_cli.api.studies",
    "load_config": "pneubend_cli.api.configs",
    "load_run": "pneubend_cli.api.results",
    "load_log": "pneubend_cli.api.logs",
    "import_logs": "pneubend_cli.api.logs",
    "RunResult": "pneubend_cli.api.results",
    "Comparison": "pneubend_cli.api.results",
    "Controller": "pneubend_cli.api.controller",
    "Method": "pneubend_cli.config.controller",
    "ExperimentConfig": "pneubend_cli.config.experiment",
    "InputError": "pneubend_cli.errors",
}
__all__ = sorted(_SOURCES)


def __getattr__(name: str):
    if name == "__version__":
        return _version()
    if name not in _SOURCES:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(_SOURCES[name]), name)
    globals()[name] = value  # looked up once
    return value


def __dir__() -> list[str]:
    return sorted([*globals(), *__all__, "__version__"])


def _version() -> str:
    # Looked up on first use: importlib.metadata costs a noticeable share of start-up.
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("pneubend")
    except PackageNotFoundError:  # running from a source tree that was never installed
        return "0+unknown"
