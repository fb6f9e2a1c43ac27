"""Load a YAML config into the strict models; every problem becomes one InputError naming its source.

A config is built in layers, applied to the raw mapping before validation so each is checked as the file
is: the file, each plant fragment (`--plant`), each settings file (`--params`), the `--set` overrides, then
the options that stand for a config field (`--seed`, `--backend`). An error names the layer that gave the
value (file and line, or option). Within a layer a path is set once, as a YAML key is.
"""

import copy
import itertools
from collections import Counter
from collections.abc import Sequence
from pathlib import Path
from typing import Any, NamedTuple

from pydantic import ValidationError

from pneubend_cli.config.experiment import ExperimentConfig
from pneubend_cli.config.yaml_files import YamlDocument, YamlReader, parse_yaml, read_yaml
from pneubend_cli.core.errors import InputError, printable
from pneubend_cli.core.models import FieldsError

ConfigPath = tuple[str, ...]


class OptionValue(NamedTuple):
    """A command-line option that sets one config field, e.g. `--seed 3` sets `seed`."""

    flag: str  # "--seed"
    field: str  # dotted config path, "seed"
    value: Any
    sets: bool = True  # False: the option stands in for the field (`-m` for controller.method) without setting it


# The key under which `identify` records the units a plant fragment was identified in, and what they must be.
FRAGMENT_UNITS_KEY = "identified_from"
FRAGMENT_UNITS = {"input": "kPa", "output": "deg"}


def load_config(
    config: Path | dict[str, Any],
    overrides: Sequence[str] = (),
    plant_fragments: Sequence[Path] = (),
    options: Sequence[OptionValue] = (),
    params_files: Sequence[Path] = (),
    source: str = "config mapping",
    read: YamlReader = read_yaml,
) -> ExperimentConfig:
    """Read (a file) or take (a mapping, as a YAML file reads, named `source` in errors), layer and validate a config.

    Each plant fragment (a YAML file with a top-level `plant:` section, such as the
    `plant_fit.yaml` that `identify` writes) is merged over the config's plant section,
    key by key; then each settings file (`--params`, such as the `best_<method>.yaml` that
    `tune` writes: nested sections, or dotted paths as keys), then the `--set` overrides and
    the options are applied, in that order. A mapping given is not modified. `read` reads the YAML files
    (`yaml_files.read_once` for a study that loads many points over the same files).
    """
    if isinstance(config, dict):
        raw, path, layers = copy.deepcopy(config), Path(source), [_Layer(source, {})]
    else:
        path = Path(config)
        document = read(path, "config")
        raw, layers = _mapping(document.data, path, _TOP), [_Layer(str(path), document.key_lines)]
    for fragment_path in plant_fragments:
        fragment_doc = read(fragment_path, "plant fragment")
        fragment = _mapping(fragment_doc.data, fragment_path, _TOP)
        unexpected = sorted(set(fragment) - {"plant", FRAGMENT_UNITS_KEY})
        if unexpected or "plant" not in fragment:
            raise InputError(f"{fragment_path}: expected a single top-level 'plant:' section, found {sorted(fragment)}")
        _check_fragment_units(fragment_path, fragment_doc.key_lines, fragment.get(FRAGMENT_UNITS_KEY))
        base = _mapping(raw.get("plant"), f"{path}:{layers[0].key_lines.get(('plant',), '')}".rstrip(":"), _PLANT)
        update = _mapping(fragment["plant"], f"{fragment_path}:{fragment_doc.key_lines.get(('plant',), 1)}", _PLANT)
        raw["plant"] = _merged(base, update)
        layers.append(_Layer(str(fragment_path), fragment_doc.key_lines))
    params_leaves = []
    for params_path in params_files:
        params_doc = read(params_path, "--params file")
        params = _mapping(params_doc.data, params_path, _TOP)
        if not params:
            raise InputError(f"{params_path}: no settings in the --params file")
        leaves = _checked_leaves(params_path, params_doc, params)
        params_leaves.append((params_path, leaves))
        for keys, value in leaves:
            _set_path(raw, keys, value, f"{params_path}: {'.'.join(keys)}")
        layers.append(_Layer(str(params_path), _dotted_key_lines(params_doc.key_lines)))
    paths = [override_path(override) for override in overrides]
    # An option's field set by a --params file or a --set too: refused, as the option would win silently.
    set_by = [(str(p), keys) for p, leaves in params_leaves for keys, _ in leaves]
    set_by += [(f"--set {override}", tuple(path_of.split("."))) for override, path_of in zip(overrides, paths)]
    for option in options:
        for source, keys in set_by:
            if _overlap(keys, tuple(option.field.split("."))):
                raise InputError(
                    f"{option.field} is set by both {source} and {option.flag} {option.value}; set it once"
                )
    for path_text, count in Counter(paths).items():
        if count > 1:
            given = [override for override, path_of in zip(overrides, paths) if path_of == path_text]
            raise InputError(f"{path_text} is set {count} times by the options ({', '.join(given)}); set it once")
    for override in overrides:
        layers.append(apply_override(raw, override))
    for option in (option for option in options if option.sets):
        keys = tuple(option.field.split("."))
        _set_path(raw, keys, option.value, f"{option.flag} {option.value}")
        layers.append(_Layer(f"{option.flag} {option.value}", _option_paths(keys, {})))
    return _validated(raw, path, layers)


def override_path(override: str) -> str:
    """The dotted PATH of a `PATH=VALUE` override; an InputError if it has no `=` or no path."""
    path, sep, _ = override.partition("=")
    if not sep or not path:
        raise InputError(f"override {override!r}: expected PATH=VALUE, e.g. controller.method=pid")
    return path


def apply_override(raw: dict, override: str) -> "_Layer":
    """Set one dotted path (`a.b.0.c=value`) in the raw mapping; the value is read as YAML.

    Returns the layer the override forms, for error messages.
    """
    path = override_path(override)
    label = f"--set {override}"
    value = parse_yaml(override[len(path) + 1 :], label)
    if value.data == {}:  # would replace the whole section by its defaults
        raise InputError(f"{label}: an empty section sets nothing; give its settings (PATH.KEY=VALUE)")
    keys = tuple(path.split("."))
    _set_path(raw, keys, value.data, f"override {override!r}")
    return _Layer(label, _option_paths(keys, value.key_lines))


class _Layer(NamedTuple):
    source: str  # a file, or an option as typed
    key_lines: dict[ConfigPath, int]  # the paths it sets; 0: no line (an option)


_TOP, _PLANT = "expected a mapping of sections at the top level", "plant: expected a mapping of plant sections"


def _mapping(value: Any, where: Path | str, problem: str) -> dict:
    """`value`, a mapping (None: empty); an InputError naming `where` and the `problem` if it is not one."""
    if value is None:
        return {}
    if not isinstance(value, dict):
        raise InputError(f"{where}: {problem}, got {type(value).__name__}")
    return value


def _check_fragment_units(path: Path, key_lines: dict, units: Any) -> None:
    """A fragment that records what it was identified from (`identified_from:`, as `identify` writes it) must
    map a pressure in kPa to an angle in deg, the plant's own quantities: a fit of other data is refused."""
    if units is None:
        return
    for side, unit in FRAGMENT_UNITS.items():
        entry = units.get(side) if isinstance(units, dict) else None
        recorded = entry.get("unit") if isinstance(entry, dict) else None
        if recorded != unit:
            raise InputError(
                f"{path}:{key_lines.get((FRAGMENT_UNITS_KEY,), 1)}: {FRAGMENT_UNITS_KEY}.{side}.unit is {recorded!r}; "
                "a plant fragment maps a pressure in kPa to an angle in deg (this one was identified from other data)"
            )


def _merged(base: dict, update: dict) -> dict:
    """`update` over `base`, recursing into sections both have (lists are replaced whole)."""
    result = dict(base)
    for key, value in update.items():
        if isinstance(value, dict) and isinstance(result.get(key), dict):
            result[key] = _merged(result[key], value)
        else:
            result[key] = value
    return result


def _checked_leaves(path: Path, document: YamlDocument, params: dict) -> list[tuple[ConfigPath, Any]]:
    """The settings a --params file makes, refused if one is made twice (`a.b: 1` beside `a: {b: 2}`, which
    YAML sees as no duplicate, or beside `a: {...}`, which replaces all of `a`) or is an empty section."""

    def lines_of(keys: ConfigPath) -> list[int]:
        return sorted(line for raw_keys, line in document.key_lines.items() if _dotted(raw_keys) == keys)

    leaves = _leaves(params)
    for (keys, _), (other, _) in itertools.combinations(leaves, 2):
        if _overlap(keys, other):
            shorter, longer = sorted((keys, other), key=len)
            where = "twice" if keys == other else f"twice ({'.'.join(shorter)} holds {'.'.join(longer)})"
            lines = sorted({*lines_of(keys), *lines_of(other)})
            raise InputError(
                f"{path}: {'.'.join(longer)} is set {where} (lines {' and '.join(map(str, lines))}); set it once"
            )
    for keys, value in leaves:
        if value == {}:  # would replace the whole section by its defaults
            raise InputError(
                f"{path}:{(lines_of(keys) or [''])[0]}: {'.'.join(keys)}: an empty section sets nothing; "
                "remove it, or give its settings"
            )
    return leaves


def _overlap(keys: ConfigPath, other: ConfigPath) -> bool:
    """Whether setting one path touches the other: the same path, or one inside the other."""
    return keys[: len(other)] == other or other[: len(keys)] == keys


def _leaves(node: dict, prefix: ConfigPath = ()) -> list[tuple[ConfigPath, Any]]:
    """Every (path, value) a settings mapping sets; a dotted key stands for its nested path."""
    leaves = []
    for key, value in node.items():
        keys = prefix + tuple(str(key).split("."))
        if isinstance(value, dict) and value:
            leaves += _leaves(value, keys)
        else:
            leaves.append((keys, value))
    return leaves


def _set_path(raw: dict, keys: ConfigPath, value: Any, label: str) -> None:
    node: Any = raw
    for depth, key in enumerate(keys):
        last = depth == len(keys) - 1
        if isinstance(node, list):
            if not (key.isascii() and key.isdigit()) or int(key) >= len(node):  # as a number: ASCII digits
                raise InputError(f"{label}: {'.'.join(keys[: depth + 1])} is not an index of the list")
            key = int(key)
        elif not isinstance(node, dict):
            raise InputError(f"{label}: {'.'.join(keys[:depth])} is not a section")
        if last:
            node[key] = value
        else:
            if isinstance(node, dict) and node.get(key) is None:
                node[key] = {}
            node = node[key]


def _dotted(keys: ConfigPath) -> ConfigPath:
    """A settings file's key path as the config path it sets: a dotted key stands for its nested path."""
    return tuple(part for key in keys for part in key.split("."))


def _dotted_key_lines(key_lines: dict[ConfigPath, int]) -> dict[ConfigPath, int]:
    """The lines of a settings file by the config paths they set: a dotted key stands for its nested path."""
    lines: dict[ConfigPath, int] = {}
    for keys, line in key_lines.items():
        path = _dotted(keys)
        for depth in range(1, len(path) + 1):
            lines.setdefault(path[:depth], line)
    return lines


def _option_paths(keys: ConfigPath, value_lines: dict[ConfigPath, int]) -> dict[ConfigPath, int]:
    """Every path an option sets: its own, its parents and whatever its value holds (no lines)."""
    paths = {keys[:depth]: 0 for depth in range(1, len(keys) + 1)}
    paths.update({keys + sub: 0 for sub in value_lines})
    return paths


def _validated(raw: dict, path: Path, layers: list[_Layer]) -> ExperimentConfig:
    """The validated config; file paths in it relative to the config file's directory made absolute (a resolved
    config.yaml written into a run directory names the same files)."""
    try:
        return ExperimentConfig.model_validate(raw, context={"base_dir": path.resolve().parent})
    except ValidationError as exc:
        messages = []
        for error in exc.errors():
            loc = tuple(str(part) for part in error["loc"] if part not in _REFERENCE_KINDS)
            cause = error.get("ctx", {}).get("error")
            if isinstance(cause, FieldsError):  # a rule across fields: the layer that set one of them last
                loc = max((loc + field for field in cause.fields), key=lambda field: _where(layers, field)[0])
            shown = error["type"] not in ("missing", "extra_forbidden") and not isinstance(error["input"], dict | list)
            got = f" (got {error['input']!r})" if shown and not isinstance(cause, FieldsError) else ""
            message = str(cause) if error["type"] == "value_error" else error["msg"]
            field = ".".join(printable(part) for part in loc) or "(top level)"  # a key may hold control characters
            messages.append(f"{_where(layers, loc, path)[1]}: {field}: {message}{got}")
        raise InputError("invalid config:\n  " + "\n  ".join(messages)) from None


# Pydantic puts the discriminator's value (e.g. 'waypoints') in the location of a union member's errors.
_REFERENCE_KINDS = ("csv", "sine", "multisine", "triangle", "waypoints")


def _where(layers: list[_Layer], loc: ConfigPath, path: Path | None = None) -> tuple[int, str]:
    """(order, `source:line`) of the layer that set the deepest part of `loc` (the later layer on a tie);
    order -1 and the config's path when no layer sets any part of it."""
    best: tuple[int, int, int] | None = None  # depth, layer index, line
    for index, layer in enumerate(layers):
        for depth in range(len(loc), 0, -1):
            if loc[:depth] in layer.key_lines:
                if best is None or depth >= best[0]:
                    best = (depth, index, layer.key_lines[loc[:depth]])
                break
    if best is None:
        return -1, str(path)
    _, index, line = best
    source = layers[index].source
    return index, f"{source}:{line}" if line else source
