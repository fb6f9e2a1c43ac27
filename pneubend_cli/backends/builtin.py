"""The backends pneubend ships, registered through its own entry points like any plug-in (see plugin.py)."""

from pneubend_cli.backends.plugin import BackendContext, BackendPlugin
from pneubend_cli.config.daq import DaqConfig
from pneubend_cli.config.nidaqmx import NidaqmxConfig
from pneubend_cli.config.plant import PlantConfig
from pneubend_cli.config.serial import SerialConfig
from pneubend_cli.core.errors import InputError


def _open_sim(plant: PlantConfig, context: BackendContext):
    from pneubend_cli.backends.sim import SimBackend  # the compiled twin: only when a config asks for it

    return SimBackend(plant, context.dt_s)


def _open_daq(daq: DaqConfig, context: BackendContext):
    from pneubend_cli.backends.daq import DaqBackend  # ctypes and the real-time helpers: only on the rig

    return DaqBackend(daq, context.dt_s, context.valve_neutral_v)


def _open_serial(settings: SerialConfig, context: BackendContext):
    try:
        from pneubend_cli.backends.serial import SerialBackend  # pyserial: the optional extra `serial`
    except ImportError as exc:
        raise InputError(f"backend serial needs pyserial ({exc}): pip install 'pneubend[serial]'") from None
    return SerialBackend(settings, context.dt_s, context.valve_neutral_v)


def _open_nidaqmx(settings: NidaqmxConfig, context: BackendContext):
    try:
        from pneubend_cli.backends.nidaqmx import NidaqmxBackend  # NI's nidaqmx package: the optional extra `nidaqmx`
    except ImportError as exc:
        raise InputError(
            f"backend nidaqmx needs NI's nidaqmx package ({exc}): pip install 'pneubend[nidaqmx]'"
        ) from None
    return NidaqmxBackend(settings, context.dt_s, context.valve_neutral_v)


SIM = BackendPlugin(_open_sim, section="plant", simulated=True)
DAQ = BackendPlugin(_open_daq, section="daq")
SERIAL = BackendPlugin(_open_serial, settings_model=SerialConfig)
NIDAQMX = BackendPlugin(_open_nidaqmx, settings_model=NidaqmxConfig)
