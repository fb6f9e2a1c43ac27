"""pneubend: run, compare and identify hysteresis-compensating control of pneumatic bending actuators.

The Python API::

    import pneubend_cli as pb
    run = pb.simulate(method="two_dof")          # the twin, in memory
    run.table, run.log, run.plot("tracking")     # metrics, the log as a DataFrame, a figure
    run.save("results/my_run")                   # the run directory `pneubend run` writes

Every public name is imported in the ``TYPE_CHECKING`` block below, which IDEs and type
checkers read, and loads on first use at run time, so that `import pneubend_cli` (and the
command line, which never imports the API) stays cheap: no numba, pandas or matplotlib
until a name needs them.
"""

import importlib

# Not typing.TYPE_CHECKING: importing typing would cost `import pneubend_cli` a few milliseconds; type
# checkers take any name TYPE_CHECKING for true.
TYPE_CHECKING = False
if TYPE_CHECKING:
    from pneubend_cli.analysis.metrics import TrackingMetrics as TrackingMetrics
    from pneubend_cli.api.configs import load_config as load_config
    from pneubend_cli.api.controller import Controller as Controller
    from pneubend_cli.api.logs import import_logs as import_logs
    from pneubend_cli.api.logs import load_log as load_log
    from pneubend_cli.api.results import Comparison as Comparison
    from pneubend_cli.api.results import RunResult as RunResult
    from pneubend_cli.api.results import load_run as load_run
    from pneubend_cli.api.simulation import compare as compare
    from pneubend_cli.api.simulation import simulate as simulate
    from pneubend_cli.api.studies import identify as identify
    from pneubend_cli.api.studies import robust as robust
    from pneubend_cli.api.studies import tune as tune
    from pneubend_cli.api.study_results import IdentifyResult as IdentifyResult
    from pneubend_cli.api.study_results import RobustResult as RobustResult
    from pneubend_cli.api.study_results import TuneResult as TuneResult
    from pneubend_cli.config.controller import Method as Method
    from pneubend_cli.config.experiment import ExperimentConfig as ExperimentConfig
    from pneubend_cli.core.errors import Diverged as Diverged
    from pneubend_cli.core.errors import InputError as InputError
    from pneubend_cli.core.errors import RigFault as RigFault

    __version__: str

# Public name -> the module that defines it: the block above, at run time (tests/test_api.py keeps them equal).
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
    "IdentifyResult": "pneubend_cli.api.study_results",
    "TuneResult": "pneubend_cli.api.study_results",
    "RobustResult": "pneubend_cli.api.study_results",
    "Controller": "pneubend_cli.api.controller",
    "TrackingMetrics": "pneubend_cli.analysis.metrics",
    "Method": "pneubend_cli.config.controller",
    "ExperimentConfig": "pneubend_cli.config.experiment",
    "InputError": "pneubend_cli.core.errors",
    "RigFault": "pneubend_cli.core.errors",
    "Diverged": "pneubend_cli.core.errors",
}
__all__ = [
    "Comparison",
    "Controller",
    "Diverged",
    "ExperimentConfig",
    "IdentifyResult",
    "InputError",
    "Method",
    "RigFault",
    "RobustResult",
    "RunResult",
    "TrackingMetrics",
    "TuneResult",
    "compare",
    "identify",
    "import_logs",
    "load_config",
    "load_log",
    "load_run",
    "robust",
    "simulate",
    "tune",
]


def __getattr__(name: str) -> object:
    if name == "__version__":
        from pneubend_cli.core.version import package_version

        return package_version()
    if name not in _SOURCES:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(_SOURCES[name]), name)
    globals()[name] = value  # looked up once
    return value


def __dir__() -> list[str]:
    return sorted([*globals(), *__all__, "__version__"])
