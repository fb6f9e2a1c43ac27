"""The paper's published results (Tables III and IV), measured on its hardware rig.

Kept as data so every comparison can print them beside the twin's, labelled
"paper (hardware)". Keyed by the name of the shipped reference they correspond to.
"""

from pneubend_cli.analysis.metrics import TrackingMetrics
from pneubend_cli.config.controller import Method

PAPER_LABEL = "paper (hardware)"

PAPER_TABLES: dict[str, dict[Method, TrackingMetrics]] = {
    # Table III: the 30 s reference with rapid changes.
    "short_30s": {
        Method.PID: TrackingMetrics(5.55, -8.12, 7.15, 2.59, 6.69),
        Method.FF_STATIC: TrackingMetrics(3.49, -5.19, 3.74, 1.46, 2.12),
        Method.FF_ADAPTIVE: TrackingMetrics(3.11, -3.49, 3.17, 1.12, 1.23),
        Method.FB_ADAPTIVE: TrackingMetrics(2.94, -4.11, 2.87, 1.09, 1.18),
        Method.TWO_DOF: TrackingMetrics(2.83, -2.70, 2.56, 0.846, 0.706),
    },
    # Table IV: the 120 s reference with gradual changes.
    "long_120s": {
        Method.PID: TrackingMetrics(4.47, -5.58, 5.67, 1.85, 3.43),
        Method.FF_STATIC: TrackingMetrics(4.33, -5.36, 2.83, 1.02, 1.03),
        Method.FF_ADAPTIVE: TrackingMetrics(2.85, -3.57, 2.72, 0.861, 0.741),
        Method.FB_ADAPTIVE: TrackingMetrics(3.16, -3.37, 2.36, 0.824, 0.679),
        Method.TWO_DOF: TrackingMetrics(2.61, -2.43, 2.15, 0.691, 0.476),
    },
}
