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
import math
import re
from pathlib import Path

from pydantic import ValidationError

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
    digest = hashlib.sha256()
    with path.open("rb") as handle:
        for block in iter(lambda: handle.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def write_model_file(path: Path, model: HysteresisModel, content: dict) -> None:
    """`content`: input, output, fit, data, warnings, families (see the module docstring)."""
    write_json(
        path,
        {"family": model.family, "description": model.description, "has_inverse": model.has_inverse,
         "parameters": model.parameters(), **content},
    )  # fmt: skip


# A model file holds parameters and fit figures: kilobytes, or a few MiB for a fine Preisach grid.
MAX_MODEL_FILE_BYTES = 16 * 2**20


def load_model(path: Path) -> tuple[HysteresisModel, dict]:
    """The model in a hysteresis_model.json, and the whole file's content; InputError if it is not one."""
    content = read_json_object(path, "model file", MAX_MODEL_FILE_BYTES)
    if "family" not in content or "parameters" not in content:
        raise InputError(f"{path}: not a hysteresis model file (expected keys 'family' and 'parameters')")
    family = FAMILIES.get(content["family"])
    if family is None:
        raise InputError(f"{path}: family {content['family']!r} unknown; expected one of {', '.join(FAMILIES)}")
    parameters = content["parameters"]
    if not isinstance(parameters, dict):
        raise InputError(f"{path}: parameters: expected an object (got {type(parameters).__name__})")
    values = {k: v for k, v in parameters.items() if not (k in family.descriptive_parameters and isinstance(v, str))}
    problem = _first_non_number(values, "parameters")
    if problem:
        raise InputError(f"{path}: {problem}")
    try:
        model = family.from_parameters(parameters)
    except ValidationError as exc:
        error = exc.errors()[0]
        where = "".join(f"{part}: " for part in (".".join(str(p) for p in error["loc"]),) if part)
        problem = error["msg"].removeprefix("Value error, ")
        raise InputError(f"{path}: parameters of the {content['family']} family: {where}{problem}") from None
    except KeyError as exc:
        raise InputError(
            f"{path}: parameters: no {exc.args[0]!r}, which the {content['family']} family needs"
        ) from None
    except (TypeError, ValueError) as exc:
        raise InputError(f"{path}: parameters of the {content['family']} family are not valid ({exc})") from None
    unknown = sorted(set(parameters) - set(model.parameters()))
    if unknown:
        raise InputError(f"{path}: parameters: {', '.join(unknown)} unknown to the {content['family']} family")
    if content.get("has_inverse", model.has_inverse) != model.has_inverse:
        raise InputError(
            f"{path}: has_inverse is {content['has_inverse']!r}, but the {content['family']} family "
            f"{'has' if model.has_inverse else 'has no'} inverse"
        )
    return model, content


def _first_non_number(value, where: str) -> str | None:
    """Where the first leaf of a model's parameters is not a finite number (or null), and what it is; None if none."""
    if isinstance(value, dict):
        return next((p for k, v in value.items() if (p := _first_non_number(v, f"{where}.{k}"))), None)
    if isinstance(value, list):
        return next((p for i, v in enumerate(value) if (p := _first_non_number(v, f"{where}.{i}"))), None)
    if value is None or (isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)):
        return None
    return f"{where}: expected a finite number (got {value!r})"
