"""MkDocs hook: the command-line and configuration references, generated from the code at every build.

Each page holds a marker that this hook replaces, so neither page can drift from the code:

- `reference/cli.md`: every command's usage, arguments and options, from the Typer app,
  by Typer's own generator (what `typer pneubend_cli.cli utils docs` prints);
- any page holding `<!-- generated: exit codes -->`: the exit-code table every command
  exits through (`EXIT_TABLE`);
- `reference/config.md`: one table per config section (every field: its type, unit,
  default, allowed range and description), from `ExperimentConfig` and the models it
  holds. Units are read from the field names (the project's rule: the unit is in the name).
"""

import enum
import re
import types
import typing
from pathlib import Path

import annotated_types
import pydantic
import typer
from pydantic.fields import FieldInfo
from typer.cli import get_docs_for_click

from pneubend_cli.cli import app
from pneubend_cli.config.experiment import ExperimentConfig
from pneubend_cli.core.endings import exit_code_table

MARKERS = {
    "reference/cli.md": "<!-- generated: command line -->",
    "reference/config.md": "<!-- generated: config fields -->",
}
EXIT_CODES_MARKER = "<!-- generated: exit codes -->"

# A field name's unit suffix -> the unit it stands for; the longest matching suffix wins.
UNITS = {
    "_kpa_per_deg_s": "kPa/(deg s)",
    "_kpa_s_per_deg": "kPa s/deg",
    "_kpa_per_deg": "kPa/deg",
    "_v_per_kpa_s": "V/(kPa s)",
    "_v_s_per_kpa": "V s/kPa",
    "_v_per_kpa": "V/kPa",
    "_deg_per_kpa": "deg/kPa",
    "_kpa_per_v": "kPa/V",
    "_deg_per_v": "deg/V",
    "_dm3_per_s_bar": "dm³/(s bar)",
    "_per_deg_cm3": "cm³/deg",
    "_deg_s2": "deg/s²",
    "_deg_s": "deg/s",
    "_kpa_s": "kPa/s",
    "_kpa": "kPa",
    "_deg": "deg",
    "_hz": "Hz",
    "_cm3": "cm³",
    "_us": "µs",
    "_v": "V",
    "_s": "s",
    "_k": "K",
    "_bits": "bits",
}


def on_page_markdown(markdown: str, page, config, files) -> str:
    """Replace a generated page's marker by what it stands for."""
    markdown = markdown.replace(EXIT_CODES_MARKER, exit_code_table())
    marker = MARKERS.get(page.file.src_uri)
    if marker is None:
        return markdown
    if marker not in markdown:
        raise ValueError(f"{page.file.src_uri}: the marker {marker!r} is missing")
    generate = cli_reference if page.file.src_uri == "reference/cli.md" else config_reference
    return markdown.replace(marker, generate())


def cli_reference() -> str:
    """Every command of the `pneubend` app as Markdown, its headings a level below the page's title."""
    command = typer.main.get_command(app)
    text = get_docs_for_click(obj=command, ctx=typer.models.Context(command), name="pneubend")
    return re.sub(r"^(#+) ", r"#\1 ", text, flags=re.MULTILINE)


def config_reference() -> str:
    """Every section of the experiment config as a Markdown heading, its purpose and a table of its fields; a
    section of a model already shown (the training references of `tune`, say) points to where it is."""
    blocks, shown = [], {}
    for path, model in _sections(ExperimentConfig, ""):
        rows = [_row(name, field) for name, field in model.model_fields.items() if not _models_in(field.annotation)]
        if not rows:
            continue
        heading = f"### `{path}`" if path else "### Top level"
        if model in shown:
            blocks.append(f"{heading}\n\nThe keys of [`{shown[model]}`](#{_anchor(shown[model])}).\n")
            continue
        shown[model] = path
        doc = _first_paragraph(model.__doc__)
        table = ["| key | type | unit | default | range | description |", "|---|---|---|---|---|---|", *rows]
        blocks.append("\n".join([heading, "", doc, "", *table, ""]))
    return "\n".join(blocks)


def _anchor(path: str) -> str:
    """The anchor MkDocs gives the heading of `path` (the toc extension's slug)."""
    return re.sub(r"[-\s]+", "-", re.sub(r"[^\w\s-]", "", path).strip().lower())


def _sections(model: type[pydantic.BaseModel], path: str) -> typing.Iterator[tuple[str, type[pydantic.BaseModel]]]:
    """(dotted path, model) of `model` and of every model it holds, depth first in field order."""
    yield path, model
    for name, field in model.model_fields.items():
        key = field.alias or name
        for suffix, inner in _models_in(field.annotation):
            yield from _sections(inner, f"{path}.{key}{suffix}".lstrip("."))


def _models_in(annotation: typing.Any, suffix: str = "") -> list[tuple[str, type[pydantic.BaseModel]]]:
    """The models an annotation holds, with how a path reaches each: `[]` into a list, `.<key>` into a mapping, and
    ` (kind: x)` for a member of a union of models told apart by their `kind`."""
    if isinstance(annotation, type) and issubclass(annotation, pydantic.BaseModel):
        return [(suffix, annotation)]
    origin, args = typing.get_origin(annotation), typing.get_args(annotation)
    if origin in (list, tuple):
        return [found for arg in args if arg is not Ellipsis for found in _models_in(arg, suffix + "[]")]
    if origin is dict:
        key = args[0].__name__.lower() if isinstance(args[0], type) and issubclass(args[0], enum.Enum) else "key"
        return _models_in(args[1], f"{suffix}.<{key}>")
    if origin is typing.Annotated:
        return _models_in(args[0], suffix)
    if origin in (typing.Union, types.UnionType):
        members = [found for arg in args for found in _models_in(arg, suffix)]
        if len(members) > 1:
            return [(f"{s} (kind: {_kind(m)})", m) for s, m in members]
        return members
    return []


def _kind(model: type[pydantic.BaseModel]) -> str:
    (value,) = typing.get_args(model.model_fields["kind"].annotation)
    return value


def _row(name: str, field: FieldInfo) -> str:
    key = field.alias or name
    cells = [f"`{key}`", _type(field.annotation), _unit(key), _default(field), _range(field), field.description or ""]
    return "| " + " | ".join(cell.replace("|", "\\|").replace("\n", " ") for cell in cells) + " |"


def _unit(name: str) -> str:
    """The unit a field's name ends in; "–" for a field whose name carries none (a count, a ratio, a switch)."""
    for suffix in sorted(UNITS, key=len, reverse=True):
        if name.endswith(suffix):
            return UNITS[suffix]
    return "–"


def _type(annotation: typing.Any) -> str:
    origin, args = typing.get_origin(annotation), typing.get_args(annotation)
    if origin is typing.Literal:
        return " or ".join(f"`{value}`" for value in args)
    if origin is typing.Annotated:
        return _type(args[0])
    if origin in (typing.Union, types.UnionType):
        return " or ".join("null" if arg is type(None) else _type(arg) for arg in args)
    if origin is list:
        return f"list of {_type(args[0])}"
    if origin is dict:
        return f"mapping of {_type(args[0])} to {_type(args[1])}"
    if isinstance(annotation, type) and issubclass(annotation, enum.Enum):
        return " or ".join(f"`{member.value}`" for member in annotation)
    names = {float: "number", int: "whole number", bool: "true or false", str: "text", Path: "file path"}
    return names.get(annotation, getattr(annotation, "__name__", str(annotation)))


def _default(field: FieldInfo) -> str:
    if field.is_required():
        return "required"
    value = field.get_default(call_default_factory=True, validated_data={})
    if isinstance(value, enum.Enum):
        value = value.value
    if isinstance(value, pydantic.BaseModel):
        return "(section)"
    if value is None:
        return "null"
    if isinstance(value, bool):
        return str(value).lower()
    if isinstance(value, list | tuple | dict) and len(str(value)) > 60:
        return "(see `configs/paper.yaml`)"
    return f"`{value}`"


def _range(field: FieldInfo) -> str:
    bounds = []
    for item in field.metadata:
        if isinstance(item, annotated_types.Gt):
            bounds.append(f"> {item.gt}")
        elif isinstance(item, annotated_types.Ge):
            bounds.append(f"≥ {item.ge}")
        elif isinstance(item, annotated_types.Lt):
            bounds.append(f"< {item.lt}")
        elif isinstance(item, annotated_types.Le):
            bounds.append(f"≤ {item.le}")
        elif isinstance(item, annotated_types.MinLen):
            bounds.append(f"at least {item.min_length} long")
        elif isinstance(item, annotated_types.MaxLen):
            bounds.append(f"at most {item.max_length} long")
        elif getattr(item, "pattern", None):
            bounds.append(f"matches `{item.pattern}`")
    return ", ".join(bounds)


def _first_paragraph(doc: str | None) -> str:
    if not doc:
        return ""
    return " ".join(doc.strip().split("\n\n")[0].split())
