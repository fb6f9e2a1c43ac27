"""pneubend: run, compare and identify hysteresis-compensating control of pneumatic bending actuators."""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("pneubend")
except PackageNotFoundError:  # running from a source tree that was never installed
    __version__ = "0+unknown"
