"""Figures from saved data (log DataFrames and tables), never from live objects; nothing here calls show().

`style` fixes the look, `tracking` and `hysteresis` build the figures, `kinds` names
them and writes them, `saved` redraws them from run, compare and identify directories.
"""

from pneubend_cli.plots.kinds import Identification, write_identify_figures, write_trace_figures
from pneubend_cli.plots.style import AxisLabels, Trace

__all__ = ["AxisLabels", "Identification", "Trace", "write_identify_figures", "write_trace_figures"]
