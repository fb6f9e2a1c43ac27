"""The two shipped references (paper Sec. IV) as the generators they were written from.

trajectories/shipped.yaml holds the same two configs, and the CSVs beside it were
written from them; a test checks that this module and that file agree. The Python API
tracks these when no config is given, so it needs no file outside the package.
"""

from pneubend_cli.references.config import WaypointsReference


def _waypoints(name: str, seconds: float, seed: int, segment_min_s: float, segment_max_s: float) -> WaypointsReference:
    return WaypointsReference(
        kind="waypoints", name=name, duration_s=seconds, seed=seed, start_deg=0.0, low_deg=5.0, high_deg=55.0,
        min_swing_deg=10.0, segment_min_s=segment_min_s, segment_max_s=segment_max_s,
    )  # fmt: skip


# A 30 s reference with rapid changes and a 120 s one with gradual changes.
SHIPPED_REFERENCES = (
    _waypoints("short_30s", 30.0, 1, 1.0, 2.5),
    _waypoints("long_120s", 120.0, 2, 1.5, 4.0),
)
