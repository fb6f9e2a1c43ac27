"""`load_config`: a validated experiment config from a file, a mapping, a model, or the built-in defaults."""

from collections.abc import Sequence
from os import PathLike
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any, NamedTuple

from pydantic import Field

from pneubend_cli.api.arguments import validated
from pneubend_cli.config.controller import Method
from pneubend_cli.config.experiment import SEED_LIMIT, ExperimentConfig
from pneubend_cli.config.loading import OptionValue
from pneubend_cli.config.loading import load_config as load_config_file
from pneubend_cli.config.shipped import config_file
from pneubend_cli.core.errors import InputError
from pneubend_cli.core.rundir import new_run_dir, timestamp
from pneubend_cli.references.shipped import SHIPPED_REFERENCES

if TYPE_CHECKING:
    from pneubend_cli.backends.base import Backend
    from pneubend_cli.core.progress import Progress

PlantSource = str | PathLike[str] | Sequence[str | PathLike[str]] | None
# A ``seed`` argument, as the config's `seed` takes it (`--seed`).
Seed = Annotated[int, Field(ge=0, lt=SEED_LIMIT)]


class LoadedConfig(NamedTuple):
    """A validated config and where it came from; the command line passes its configs to the API so."""

    config: ExperimentConfig
    anchor: Path  # the config file, or a name in the working directory for a config not read from a file

    @property
    def base_dir(self) -> Path:
        """The directory relative CSV paths in the config are relative to."""
        return self.anchor.resolve().parent


ConfigSource = str | PathLike[str] | dict[str, Any] | ExperimentConfig | LoadedConfig | None


@validated
def load_config(
    config: ConfigSource = None,
    *,
    overrides: Sequence[str] = (),
    plant: PlantSource = None,
    params: PlantSource = None,
    backend: str | None = None,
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
    params : path or list of paths, optional
        YAML files of settings (nested sections, or dotted paths as keys, such as the
        ``best_<method>.yaml`` that tuning writes), applied after the plant files and
        before the overrides, as ``--params`` does.
    backend : str, optional
        ``"sim"`` (the twin) or ``"daq"`` (the rig), over the config's, as ``--backend``.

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
    pneubend_cli.core.errors.InputError: invalid config:
      config mapping: references: List should have at least 1 item after validation, not 0
    """
    return configured(config, overrides, plant, params, backend).config


def loaded_config(
    config: ConfigSource,
    overrides: Sequence[str] = (),
    plant: PlantSource = None,
    params: PlantSource = None,
    options: Sequence[OptionValue] = (),
) -> LoadedConfig:
    """`load_config`, with the directory that relative CSV paths in it are relative to; `options` are the
    command line's options that set a config field (`--seed 3`), applied last and named in errors."""
    fragments, params_files, overrides = _paths(plant), _paths(params), list(overrides or ())
    layered = bool(overrides or fragments or params_files or options)
    anchor = None
    if isinstance(config, LoadedConfig):  # layered further as a config model, still anchored where it was read
        if not layered:
            return config
        config, anchor = config
    if config is None:
        raw, source = {"references": [r.model_dump(mode="json") for r in SHIPPED_REFERENCES]}, "built-in defaults"
    elif isinstance(config, ExperimentConfig):
        if not layered:
            return LoadedConfig(config, Path.cwd() / "config model")
        raw, source = config.model_dump(mode="json", by_alias=True), "config model"
    elif isinstance(config, dict):
        raw, source = config, "config mapping"
    else:
        path = config_file(config)
        return LoadedConfig(load_config_file(path, overrides, fragments, options, params_files), path)
    loaded = load_config_file(raw, overrides, fragments, options, params_files, source)
    return LoadedConfig(loaded, anchor or Path.cwd() / source)


def configured(
    config: ConfigSource,
    overrides: Sequence[str],
    plant: PlantSource,
    params: PlantSource,
    backend: str | None,
    seed: int | None = None,
) -> LoadedConfig:
    """The API functions' config: `loaded_config` with their ``backend`` argument as an option, and their
    ``seed`` argument (a `Seed`, validated) over the config's, if given."""
    options = [] if backend is None else [OptionValue("backend", "backend", backend)]
    loaded = loaded_config(config, overrides, plant, params, options)
    return loaded if seed is None else loaded._replace(config=loaded.config.model_copy(update={"seed": seed}))


def new_work_dir(out_dir: Path, stem: str, progress: "Progress", backend: "Backend | None" = None) -> Path:
    """A new directory `<timestamp>_<stem>` under `out_dir` for an API function's work, told to `progress`
    (`Progress.started`)."""
    directory = new_run_dir(out_dir, f"{timestamp()}_{stem}")
    progress.started(directory, backend)
    return directory


def _paths(files: PlantSource) -> list[Path]:
    return [] if files is None else [Path(files)] if isinstance(files, str | PathLike) else [Path(p) for p in files]


def method_of(method: Method | str) -> Method:
    """A method given by value (``"two_dof"``) or as a Method; an InputError listing the methods otherwise."""
    try:
        return Method(method)
    except ValueError:
        raise InputError(f"method {method!r}: expected one of {', '.join(m.value for m in Method)}") from None
