"""Figures from saved data (log DataFrames and tables), never from live objects; nothing here calls show().

`style` fixes the look, `tracking` and `hysteresis` build the figures, `kinds` names
them and writes them, `saved` regenerates them from run, compare and identify directories.
"""

from pneubend_cli.plots.kinds import (
    ALL_KINDS,
    IDENTIFY_RUN_KINDS,
    TRACKING_RUN_KINDS,
    Identification,
    write_identify_figures,
    write_trace_figures,
)
from pneubend_cli.plots.style import FORMATS, METHOD_COLORS, AxisLabels, Trace, save_figure

__all__ = [
    "ALL_KINDS",
    "FORMATS",
    "IDENTIFY_RUN_KINDS",
    "METHOD_COLORS",
    "TRACKING_RUN_KINDS",
    "AxisLabels",
    "Identification",
    "Trace",
    "save_figure",
    "write_identify_figures",
    "write_trace_figures",
]
