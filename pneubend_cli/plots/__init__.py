"""Figures from saved data (log DataFrames and tables), never from live objects; nothing here calls show().

`style` fixes the look, `tracking` and `hysteresis` build the figures, `kinds` names
them and writes them, `saved` redraws them from run, compare and identify directories;
`names` lists the kinds without loading matplotlib. The names below load matplotlib on
first use, not on import of the package, so naming a kind stays cheap.
"""

import importlib

_SOURCES = {
    "AxisLabels": "style",
    "Trace": "style",
    "figure_title": "tracking",
    "compare_figure_name": "tracking",
    "save_figure": "style",
    "Identification": "kinds",
    "write_identify_figures": "kinds",
    "trace_figure": "kinds",
    "write_trace_figures": "kinds",
}
__all__ = sorted(_SOURCES)


def __getattr__(name: str):
    if name not in _SOURCES:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    return getattr(importlib.import_module(f"{__name__}.{_SOURCES[name]}"), name)
