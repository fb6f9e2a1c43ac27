"""Reference trajectories: a shipped or user CSV, or a generator, chosen by `kind`."""

from typing import Annotated, Literal

from pydantic import Field, model_validator

from pneubend_cli.config.base import FieldsError, FilePath, StrictModel

# Names become file and directory names (`<name>.csv`, `<reference>_<method>/`).
REFERENCE_NAME_PATTERN = r"[A-Za-z0-9_.-]+"
ReferenceName = Annotated[str, Field(min_length=1, max_length=100, pattern=f"^{REFERENCE_NAME_PATTERN}$")]


class CsvReference(StrictModel):
    """A CSV file with columns `t_s,angle_deg`; a relative path is relative to the config file."""

    kind: Literal["csv"]
    name: ReferenceName
    path: FilePath


class SineReference(StrictModel):
    kind: Literal["sine"]
    name: ReferenceName
    duration_s: float = Field(gt=0)
    offset_deg: float = 30.0
    amplitude_deg: float = Field(20.0, ge=0)
    frequency_hz: float = Field(0.2, gt=0)
    phase_deg: float = Field(-90.0, description="-90 starts at the bottom, at rest")


class SineComponent(StrictModel):
    amplitude_deg: float = Field(ge=0)
    frequency_hz: float = Field(gt=0)
    phase_deg: float = 0.0


class MultiSineReference(StrictModel):
    kind: Literal["multisine"]
    name: ReferenceName
    duration_s: float = Field(gt=0)
    offset_deg: float = 30.0
    components: list[SineComponent] = Field(min_length=1)


class TriangleReference(StrictModel):
    """A triangle wave from `low_deg` up to `high_deg` and back, corners rounded by a moving average."""

    kind: Literal["triangle"]
    name: ReferenceName
    duration_s: float = Field(gt=0)
    low_deg: float = 5.0
    high_deg: float = 55.0
    period_s: float = Field(10.0, gt=0)
    smoothing_s: float = Field(0.5, ge=0, description="Width of the moving average that rounds the corners")

    @model_validator(mode="after")
    def _ordered(self) -> "TriangleReference":
        if not self.low_deg < self.high_deg:
            raise FieldsError("expected low_deg < high_deg", "low_deg", "high_deg")
        return self


class WaypointsReference(StrictModel):
    """Seeded random U-turn points joined by half-cosine segments (zero velocity at each U-turn).

    Starts at `start_deg` and alternates up and down; each swing is at least
    `min_swing_deg`. Segment durations are drawn in [segment_min_s, segment_max_s]
    and scaled together so the last U-turn lands exactly at `duration_s`.
    """

    kind: Literal["waypoints"]
    name: ReferenceName
    duration_s: float = Field(gt=0)
    seed: int = Field(0, ge=0, lt=2**32)  # as the config's seed (SEED_LIMIT)
    start_deg: float = 0.0
    low_deg: float = 5.0
    high_deg: float = 55.0
    min_swing_deg: float = Field(10.0, gt=0)
    segment_min_s: float = Field(1.0, gt=0)
    segment_max_s: float = Field(3.0, gt=0)

    @model_validator(mode="after")
    def _feasible(self) -> "WaypointsReference":
        if not self.low_deg + self.min_swing_deg <= self.high_deg:
            raise FieldsError("expected low_deg + min_swing_deg <= high_deg", "low_deg", "min_swing_deg", "high_deg")
        if not self.start_deg + self.min_swing_deg <= self.high_deg:
            raise FieldsError(
                "expected start_deg + min_swing_deg <= high_deg", "start_deg", "min_swing_deg", "high_deg"
            )
        if not self.segment_min_s <= self.segment_max_s:
            raise FieldsError("expected segment_min_s <= segment_max_s", "segment_min_s", "segment_max_s")
        if self.segment_min_s > self.duration_s:
            raise FieldsError("expected segment_min_s <= duration_s", "segment_min_s", "duration_s")
        return self


ReferenceConfig = Annotated[
    CsvReference | SineReference | MultiSineReference | TriangleReference | WaypointsReference,
    Field(discriminator="kind"),
]
