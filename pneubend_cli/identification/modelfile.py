"""hysteresis_model.json: one fitted model, loadable by a controller or `pneubend plot` from the file alone.

    {"family": "gpi", "description": ..., "parameters": {...},
     "input": {"name": ..., "unit": ...}, "output": {"name": ..., "unit": ...},
     "fit": {"validation": "held-out" | "cross-validation", "rmse_fitted": ..., "rmse_fitted_percent": ...,
             "rmse_held_out": ..., "rmse_held_out_percent": ..., "max_error_held_out": ..., "output_range": ...},
     "data": {"file": ..., "sha256": ..., "rows": ...}, "warnings": [...], "families": [table rows]}

Percentages are of the output's range over the whole record. The file is strict JSON:
an undefined figure is null.
"""

import hashlib
import re
from pathlib import Path
from typing import Annotated, Any

from pydantic import BaseModel, ConfigDict, Field, ValidationError

from pneubend_cli.core.errors import InputError
from pneubend_cli.core.rundir import write_json
from pneubend_cli.core.text_files import read_json_object
from pneubend_cli.identification.models import FAMILIES, HysteresisModel

MODEL_FILE = "hysteresis_model.json"
# Units recognised at the end of a column name ("angle_deg", "voltage [V]", "disp (um)"), as printed.
UNITS = {
    unit.lower(): unit
    for unit in ("kPa", "Pa", "MPa", "bar", "psi", "deg", "rad", "V", "mV", "A", "mA", "m", "mm", "um", "nm",
                 "N", "mN", "s", "ms", "us", "K", "C", "percent")
}  # fmt: skip


def name_and_unit(column: str) -> tuple[str, str | None]:
    """A column's quantity and unit, from "name [unit]", "name (unit)" or "name_unit"; unit None if none is given."""
    bracketed = re.fullmatch(r"\s*(.*?)\s*[\[(]\s*([^\])]+?)\s*[\])]\s*", column)
    if bracketed and bracketed.group(1):
        return bracketed.group(1), bracketed.group(2)
    stem, _, suffix = column.rpartition("_")
    if stem and suffix.lower() in UNITS:
        return stem, UNITS[suffix.lower()]
    return column, None


def file_sha256(path: Path) -> str:
    with path.open("rb") as handle:
        return hashlib.file_digest(handle, "sha256").hexdigest()


def write_model_file(path: Path, model: HysteresisModel, content: dict) -> None:
    """`content`: input, output, fit, data, warnings, families (see the module docstring)."""
    write_json(
        path,
        {"family": model.family, "description": model.description, "has_inverse": model.has_inverse,
         "parameters": model.parameters(), **content},
    )  # fmt: skip


# A model file holds parameters and fit figures: kilobytes, or a few MiB for a fine Preisach grid.
MAX_MODEL_FILE_BYTES = 16 * 2**20
# Every number of a model's parameters is within this magnitude (kPa, deg and their ratios: a fit gives far
# less); beyond it the compiled feedforward could overflow and the loop run silently without it.
MAX_PARAMETER_MAGNITUDE = 1e6
# Preisach levels: a fit takes tens; the relay grid grows as levels^2.
MAX_PREISACH_LEVELS = 1000

Number = Annotated[
    float, Field(strict=True, allow_inf_nan=False, ge=-MAX_PARAMETER_MAGNITUDE, le=MAX_PARAMETER_MAGNITUDE)
]
Numbers = Annotated[list[Number], Field(min_length=1)]


class _Parameters(BaseModel):
    model_config = ConfigDict(extra="forbid", strict=True)


class LinearParameters(_Parameters):
    gain: Number
    offset: Number


class PIParameters(_Parameters):
    radii: Numbers
    weights: Numbers
    offset: Number


class GeneralisedPIParameters(PIParameters):
    threshold: Number
    saturation: Number


class PreisachParameters(_Parameters):
    input_min: Number
    input_max: Number
    levels: Annotated[int, Field(ge=1, le=MAX_PREISACH_LEVELS)]
    relay_weights: Numbers
    linear_weight: Number
    offset: Number
    relay_order: str | None = None


class TwinParameters(_Parameters):
    hysteresis: dict[str, Number | Numbers]  # then validated as the plant's HysteresisConfig
    pressure_offset: Number
    natural_frequency_hz: Number | None = None
    damping_ratio: Number | None = None


class _Quantity(BaseModel):
    name: str | None = None
    unit: str | None = None


class ModelFile(BaseModel):
    """A model file's own fields (the parameters are the family's: `PARAMETERS`); the rest is what the fit said."""

    model_config = ConfigDict(extra="allow", strict=True)
    family: str
    description: str | None = None
    has_inverse: bool | None = None
    parameters: dict[str, Any]
    input: _Quantity | None = None
    output: _Quantity | None = None


# What each family's parameters are in a model file: the one reader of them (`load_model`).
PARAMETERS: dict[str, type[_Parameters]] = {
    "linear": LinearParameters, "pi": PIParameters, "gpi": GeneralisedPIParameters, "preisach": PreisachParameters,
    "twin": TwinParameters,
}  # fmt: skip


def load_model(path: Path) -> tuple[HysteresisModel, dict]:
    """The model in a hysteresis_model.json, and the whole file's content; InputError if it is not one.

    Its parameters are validated by the family's model (`PARAMETERS`: types, names, finite numbers within
    MAX_PARAMETER_MAGNITUDE), then by the family's own rules; an error names the file and the field."""
    content = read_json_object(path, "model file", MAX_MODEL_FILE_BYTES)
    if "family" not in content or "parameters" not in content:
        raise InputError(f"{path}: not a hysteresis model file (expected keys 'family' and 'parameters')")
    try:
        ModelFile.model_validate(content)
    except ValidationError as exc:
        raise _field_error(path, exc, content, "", "a model file's fields") from None
    family = FAMILIES.get(content["family"])
    if family is None:
        raise InputError(f"{path}: family {content['family']!r} unknown; expected one of {', '.join(FAMILIES)}")
    parameters = content["parameters"]
    try:
        checked = PARAMETERS[family.family].model_validate(parameters).model_dump()
    except ValidationError as exc:
        raise _field_error(path, exc, parameters, "parameters", f"the {family.family} family's parameters") from None
    try:
        model = family.from_parameters(checked)
    except ValidationError as exc:  # the twin's hysteresis: the plant's own model, as a config's plant section takes it
        raise _field_error(
            path, exc, parameters["hysteresis"], "parameters.hysteresis", "the twin's hysteresis"
        ) from None
    except (TypeError, ValueError) as exc:
        raise InputError(f"{path}: parameters of the {family.family} family are not valid ({exc})") from None
    if content.get("has_inverse", model.has_inverse) != model.has_inverse:
        raise InputError(
            f"{path}: has_inverse is {content['has_inverse']!r}, but the {family.family} family "
            f"{'has' if model.has_inverse else 'has no'} inverse"
        )
    return model, content


def _field_error(path: Path, exc: ValidationError, data: dict, where: str, what: str) -> InputError:
    """The first problem of a model file's fields, at its place (`where`.key.index...) in `data`."""
    first = exc.errors()[0]["loc"][:1]  # of the first field in error, the deepest place (a union tries several)
    error = max((e for e in exc.errors() if e["loc"][:1] == first), key=lambda e: len(_keys_in(data, e["loc"])))
    keys = _keys_in(data, error["loc"])
    if error["type"] == "missing":
        keys.append(error["loc"][-1])
    problem = error["msg"].removeprefix("Value error, ")
    got = "" if error["type"] == "missing" else f" (got {error['input']!r})"
    field = ".".join(str(part) for part in (where, *keys) if part != "")
    return InputError(f"{path}: {field}: {problem}{got}; as {what}")


def _keys_in(data: object, loc: tuple) -> list:
    """The parts of a validation error's location that are keys or indices of `data` (not a union's branch)."""
    keys = []
    for part in loc:
        if isinstance(data, dict) and part in data:
            keys.append(part)
            data = data[part]
        elif isinstance(data, list) and isinstance(part, int) and part < len(data):
            keys.append(part)
            data = data[part]
    return keys
