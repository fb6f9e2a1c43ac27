"""`load_config`: a validated experiment config from a file, a mapping, a model, or the built-in defaults."""

from collections.abc import Sequence
from os import PathLike
from pathlib import Path
from typing import NamedTuple

from pneubend_cli.api.arguments import checked
from pneubend_cli.config.controller import Method
from pneubend_cli.config.experiment import ExperimentConfig
from pneubend_cli.config.loading import config_from_mapping
from pneubend_cli.config.loading import load_config as load_config_file
from pneubend_cli.errors import InputError
from pneubend_cli.references.shipped import SHIPPED_REFERENCES

ConfigSource = str | PathLike | dict | ExperimentConfig | None
PlantSource = str | PathLike | Sequence[str | PathLike] | None


class LoadedConfig(NamedTuple):
    config: ExperimentConfig
    anchor: Path  # the config file, or a name in the working directory for a config not read from a file

    @property
    def base_dir(self) -> Path:
        """The directory relative CSV paths in the config are relative to."""
        return self.anchor.resolve().parent


@checked
def load_config(
    config: ConfigSource = None, *, overrides: Sequence[str] = (), plant: PlantSource = None
) -> ExperimentConfig:
    """The validated experiment config, every default filled in.

    Parameters
    ----------
    config : str, path, dict, ExperimentConfig or None
        A YAML file (as `pneubend run` reads it), a mapping of the same sections, an
        already validated config, or None for the built-in defaults (the paper's Tables I
        and II, the twin of its rig) with the two shipped references, ``short_30s`` and
        ``long_120s``. Relative CSV paths are relative to the config file, or to the
        working directory for a config not read from a file.
    overrides : sequence of str
        ``PATH=VALUE`` settings applied before validation, as ``--set`` applies them,
        e.g. ``"plant.mechanics.damping_ratio=0.6"``.
    plant : path or list of paths, optional
        YAML files with a top-level ``plant:`` section (such as the ``plant_fit.yaml`` that
        identification writes), merged over the config's plant, as ``--plant`` does.

    Returns
    -------
    ExperimentConfig
        The strict, frozen-in-shape pydantic model every command runs on.

    Raises
    ------
    InputError
        The config is invalid; the message names the file (and line) or the override,
        the field and what was expected.

    Examples
    --------
    >>> import pneubend_cli as pb
    >>> config = pb.load_config(overrides=["controller.method=pid", "seed=3"])
    >>> config.controller.method.value, config.seed, [r.name for r in config.references]
    ('pid', 3, ['short_30s', 'long_120s'])
    >>> pb.load_config({"references": []})
    Traceback (most recent call last):
    ...
    pneubend_cli.errors.InputError: invalid config:
      config mapping: references: List should have at least 1 item after validation, not 0
    """
    return loaded_config(config, overrides, plant).config


def loaded_config(config: ConfigSource, overrides: Sequence[str] = (), plant: PlantSource = None) -> LoadedConfig:
    """`load_config`, with the directory that relative CSV paths in it are relative to."""
    fragments = _paths(plant)
    overrides = _strings(overrides)
    if config is None:
        shipped = [r.model_dump(mode="json") for r in SHIPPED_REFERENCES]
        raw, source = {"references": shipped}, "built-in defaults"
    elif isinstance(config, ExperimentConfig):
        if not overrides and not fragments:
            return LoadedConfig(config, Path.cwd() / "config model")
        raw, source = config.model_dump(mode="json", by_alias=True), "config model"
    elif isinstance(config, dict):
        raw, source = config, "config mapping"
    elif isinstance(config, str | PathLike):
        path = Path(config)
        return LoadedConfig(load_config_file(path, overrides, fragments), path)
    else:
        raise InputError(f"config: expected a path, a mapping or an ExperimentConfig, got {type(config).__name__}")
    return LoadedConfig(config_from_mapping(raw, overrides, fragments, source), Path.cwd() / source)


def _paths(plant: PlantSource) -> list[Path]:
    if plant is None:
        return []
    if isinstance(plant, str | PathLike):
        return [Path(plant)]
    return [Path(p) for p in plant]


def _strings(overrides: Sequence[str] | None) -> list[str]:
    return [] if overrides is None else list(overrides)


def method_of(method: Method | str) -> Method:
    """A method given by value (``"two_dof"``) or as a Method; an InputError listing the methods otherwise."""
    try:
        return Method(method)
    except ValueError:
        raise InputError(f"method {method!r}: expected one of {', '.join(m.value for m in Method)}") from None
