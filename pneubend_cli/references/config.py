"""Reference trajectories: a shipped or user CSV, or a generator, chosen by `kind`."""

from typing import Annotated, Literal

from pydantic import Field, model_validator

from pneubend_cli.core.models import FieldsError, FilePath, StrictModel

# Names become file and directory names (`<name>.csv`, `<reference>_<method>/`).
REFERENCE_NAME_PATTERN = r"[A-Za-z0-9_.-]+"
ReferenceName = Annotated[str, Field(min_length=1, max_length=100, pattern=f"^{REFERENCE_NAME_PATTERN}$")]


class CsvReference(StrictModel):
    """A CSV file with columns `t_s,angle_deg`; a relative path is relative to the config file."""

    kind: Literal["csv"] = Field(description="Read from a CSV file")
    name: ReferenceName = Field(description="Names the outputs (<name>.csv, <name>_<method>/)")
    path: FilePath = Field(description="The CSV file, relative to the config file")


class SineReference(StrictModel):
    kind: Literal["sine"] = Field(description="A sine")
    name: ReferenceName = Field(description="Names the outputs (<name>.csv, <name>_<method>/)")
    duration_s: float = Field(gt=0, description="Length of the reference")
    offset_deg: float = Field(30.0, description="Mean angle")
    amplitude_deg: float = Field(20.0, ge=0, description="Half the swing")
    frequency_hz: float = Field(0.2, gt=0, description="Cycles per second")
    phase_deg: float = Field(-90.0, description="-90 starts at the bottom, at rest")


class SineComponent(StrictModel):
    amplitude_deg: float = Field(ge=0, description="Half the swing")
    frequency_hz: float = Field(gt=0, description="Cycles per second")
    phase_deg: float = Field(0.0, description="Phase at t = 0")


class MultiSineReference(StrictModel):
    kind: Literal["multisine"] = Field(description="A sum of sines")
    name: ReferenceName = Field(description="Names the outputs (<name>.csv, <name>_<method>/)")
    duration_s: float = Field(gt=0, description="Length of the reference")
    offset_deg: float = Field(30.0, description="Mean angle")
    components: list[SineComponent] = Field(min_length=1)


class TriangleReference(StrictModel):
    """A triangle wave from `low_deg` up to `high_deg` and back, corners rounded by a moving average."""

    kind: Literal["triangle"] = Field(description="A triangle with rounded corners")
    name: ReferenceName = Field(description="Names the outputs (<name>.csv, <name>_<method>/)")
    duration_s: float = Field(gt=0, description="Length of the reference")
    low_deg: float = Field(5.0, description="Lowest angle")
    high_deg: float = Field(55.0, description="Highest angle")
    period_s: float = Field(10.0, gt=0, description="One cycle")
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

    kind: Literal["waypoints"] = Field(description="Seeded random U-turns, at rest at each")
    name: ReferenceName = Field(description="Names the outputs (<name>.csv, <name>_<method>/)")
    duration_s: float = Field(gt=0, description="Length of the reference")
    seed: int = Field(0, ge=0, lt=2**32, description="Seeds the U-turns")  # as the config's seed (SEED_LIMIT)
    start_deg: float = Field(0.0, description="Angle at t = 0, at rest")
    low_deg: float = Field(5.0, description="Lowest angle")
    high_deg: float = Field(55.0, description="Highest angle")
    min_swing_deg: float = Field(10.0, gt=0, description="Least change between U-turns")
    segment_min_s: float = Field(1.0, gt=0, description="Shortest time between U-turns")
    segment_max_s: float = Field(3.0, gt=0, description="Longest time between U-turns")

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
