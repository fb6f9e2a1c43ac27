"""Shared base for every config model: strict, immutable, unknown keys rejected."""

from pydantic import BaseModel, ConfigDict


class StrictModel(BaseModel):
    """A config section. Unknown keys are errors so that a typo never silently uses a default."""

    model_config = ConfigDict(extra="forbid", frozen=True)
