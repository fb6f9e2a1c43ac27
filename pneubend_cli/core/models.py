"""Shared base for every config model: strict, immutable, unknown keys rejected, every float finite."""

from pathlib import Path
from typing import Annotated, Any

from pydantic import AfterValidator, BaseModel, ConfigDict, model_validator

from pneubend_cli.core.number_text import boolean_problem, holds_numbers, number_problem


class StrictModel(BaseModel):
    """A config section. Unknown keys are errors so that a typo never silently uses a default; NaN and
    infinities are errors too (`kp_kpa_per_deg: .inf` would pass `gt=0` and reach the loop); a number
    given as text is read as the YAML reader and the CSV readers read one (no `"1_0"` for 10), and a
    boolean (YAML's `yes`, `on`) is never taken for a number (see number_text)."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)

    @model_validator(mode="before")
    @classmethod
    def _numbers_written_plainly(cls, data: Any) -> Any:
        if isinstance(data, dict):
            for name, field in cls.model_fields.items():
                value = data.get(field.alias or name)
                if holds_numbers(field.annotation):
                    for item in value if isinstance(value, list) else [value]:
                        problem = number_problem(item) if isinstance(item, str) else boolean_problem(item)
                        if problem:
                            raise FieldsError(problem, name)
        return data


class FieldsError(ValueError):
    """A rule across fields of one section broken: raised by its validator, naming the fields involved.

    `fields` are dotted paths inside the section. An error then names the layer (the config's
    line, a `--plant` or `--params` file's line, a `--set` option) that set one of them last.
    """

    def __init__(self, message: str, *fields: str):
        super().__init__(message)
        self.fields = tuple(tuple(field.split(".")) for field in fields)


def _without_nul(name: Any) -> Any:
    """A file name as given, refused if it holds a NUL character (no system opens such a name)."""
    if "\x00" in str(name):
        raise ValueError("a file name cannot hold a NUL character")
    return name


# A file path in a config (a reference CSV, a model file, a library).
FilePath = Annotated[Path, AfterValidator(_without_nul)]
FileName = Annotated[str, AfterValidator(_without_nul)]
