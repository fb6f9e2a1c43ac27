"""A trial's parameters as config: apply them to a validated config, write them as a fragment `run` accepts."""

from pathlib import Path
from typing import Any

import yaml
from pydantic import ValidationError

from pneubend_cli.config.controller import ControllerConfig
from pneubend_cli.config.experiment import ExperimentConfig
from pneubend_cli.config.tune import SearchParameter
from pneubend_cli.core.errors import InputError


def check_paths(config: ExperimentConfig, parameters: list[SearchParameter], where: str) -> None:
    """Every search path names a numeric controller setting (so a typo fails before any trial)."""
    raw = config.controller.model_dump(by_alias=True)
    for parameter in parameters:
        node: Any = raw
        for key in parameter.path.split(".")[1:]:
            node = node.get(key) if isinstance(node, dict) else None
        if not isinstance(node, (int, float)) or isinstance(node, bool):
            raise InputError(f"{where}: {parameter.path} is not a numeric controller setting")


def config_values(config: ExperimentConfig, parameters: list[SearchParameter]) -> dict[str, float]:
    """The config's value of every search path (its gains as a trial: the paper's by default)."""
    raw = config.controller.model_dump(by_alias=True)
    values = {}
    for parameter in parameters:
        node: Any = raw
        for key in parameter.path.split(".")[1:]:
            node = node[key]
        values[parameter.path] = float(node)
    return values


def with_parameters(config: ExperimentConfig, values: dict[str, float]) -> ExperimentConfig:
    """`config` with its controller settings at `values` (dotted paths), validated like the file."""
    raw = config.controller.model_dump(by_alias=True)  # a fresh mapping, changed in place
    for path, value in values.items():
        *sections, key = path.split(".")[1:]
        node = raw
        for section in sections:
            node = node[section]
        node[key] = value
    try:
        controller = ControllerConfig.model_validate(raw)
    except ValidationError as exc:
        first = exc.errors()[0]
        raise InputError(f"controller.{'.'.join(map(str, first['loc']))}: {first['msg']}") from None
    return config.model_copy(update={"controller": controller})


def write_fragment(path: Path, values: dict[str, float], comment: str) -> None:
    """The values as a nested YAML fragment (`controller: outer: kp_kpa_per_deg: ...`), for `--params`."""
    nested: dict = {}
    for dotted, value in sorted(values.items()):
        *sections, key = dotted.split(".")
        node = nested
        for section in sections:
            node = node.setdefault(section, {})
        node[key] = float(value)
    path.write_text(f"# {comment}\n" + yaml.safe_dump(nested, sort_keys=False))
