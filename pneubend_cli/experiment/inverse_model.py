"""The hysteresis model of the inverse-model methods: the config's model file, or the twin identified once.

Without `controller.inverse_model.path` (or `--model`), the twin is identified as
`pneubend identify` would (on the nominal plant, the config's identify settings and
seed), and the identify run directory is cached under `<out>/model_cache/<key>/`, keyed
by a hash of everything that identification depends on: the resolved plant, identify
and inner-loop settings, the control rate, the seed and the package version. The same
config finds the same cached model; any change identifies anew.
"""

import hashlib
import json
import shutil
from collections.abc import Callable
from pathlib import Path

from pneubend_cli.config.experiment import ExperimentConfig
from pneubend_cli.core.version import package_version
from pneubend_cli.identification.inverse import configured_model
from pneubend_cli.identification.modelfile import MODEL_FILE

CACHE_DIR = "model_cache"


def ready_inverse_model(
    config: ExperimentConfig, out_dir: Path | None, tell: Callable[[str], None]
) -> ExperimentConfig:
    """`config` with a checked inverse model: its file, or (writing under `out_dir`) the twin's cached or newly
    identified model; a missing or unusable file is named before anything runs."""
    if out_dir is not None:
        config = with_inverse_model(config, out_dir, tell)
    configured_model(config)
    return config


def with_inverse_model(config: ExperimentConfig, out_dir: Path, tell: Callable[[str], None]) -> ExperimentConfig:
    """`config` with `controller.inverse_model.path` set: as given, or the cached or newly identified twin model."""
    if config.controller.inverse_model.path is not None:
        return config
    cached = out_dir / CACHE_DIR / identification_key(config)
    model_path = cached / MODEL_FILE
    if model_path.is_file():
        tell(f"inverse model: the twin's identified model, cached: {model_path}")
    else:
        tell(f"inverse model: no model file given; identifying the twin first (cached in {cached})")
        _identify_into(config, cached)
    return with_model_path(config, model_path)


def with_model_path(config: ExperimentConfig, path: Path) -> ExperimentConfig:
    """`config` with its inverse model file set to `path` (made absolute)."""
    inverse_model = config.controller.inverse_model.model_copy(update={"path": path.resolve()})
    return config.model_copy(
        update={"controller": config.controller.model_copy(update={"inverse_model": inverse_model})}
    )


def identification_key(config: ExperimentConfig) -> str:
    """Hash of what the identified model depends on (see the module docstring)."""
    inputs = {
        "plant": config.plant.model_dump(mode="json"),
        "identify": config.identify.model_dump(mode="json"),
        "inner": config.controller.inner.model_dump(mode="json"),
        "sample_rate_hz": config.controller.sample_rate_hz,
        "seed": config.seed,
        "version": package_version(),
    }
    return hashlib.sha256(json.dumps(inputs, sort_keys=True).encode()).hexdigest()[:16]


def _identify_into(config: ExperimentConfig, cached: Path) -> None:
    """Identify the twin into a scratch directory, moved to `cached` only once complete."""
    # identify's fitting and figures (about 0.6 s to load): only when the twin's model is not cached yet
    from pneubend_cli.backends.factory import make_backend
    from pneubend_cli.experiment.identify import identify_on_backend

    scratch = cached.with_name(cached.name + ".partial")
    shutil.rmtree(scratch, ignore_errors=True)
    scratch.mkdir(parents=True)
    twin = config.model_copy(update={"backend": "sim"})
    backend = make_backend(twin)
    try:
        identify_on_backend(twin, backend, scratch, show_progress=False)
    finally:
        backend.close()
    scratch.rename(cached)
