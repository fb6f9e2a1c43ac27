"""Run directories (one per run, never overwritten) and the provenance every manifest carries."""

import json
import math
import os
import platform
import subprocess
import sys
from datetime import UTC, datetime
from pathlib import Path
from typing import Any, Literal

import yaml
from pydantic import BaseModel, ConfigDict, ValidationError

from pneubend_cli.core.errors import InputError
from pneubend_cli.core.output_dirs import output_directory, replace_output
from pneubend_cli.core.text_files import read_json_object
from pneubend_cli.core.version import package_version

_SOURCE_DIR = Path(__file__).resolve().parents[2]


def timestamp() -> str:
    return datetime.now().strftime("%Y%m%d-%H%M%S")


def new_run_dir(parent: Path, stem: str) -> Path:
    """Create parent/stem, or parent/stem-2, -3, ... if taken; never reuses a directory."""
    output_directory(parent)
    for attempt in range(1, 10_000):
        candidate = parent / (stem if attempt == 1 else f"{stem}-{attempt}")
        try:
            candidate.mkdir()
        except FileExistsError:
            continue
        except OSError as exc:
            raise InputError(f"{parent}: cannot create a run directory in it ({exc.strerror})") from None
        return candidate
    raise InputError(f"{parent}: no free run directory name for {stem}")


def provenance() -> dict[str, Any]:
    """Package version, git revision and dirty flag of the source, Python, platform, start time."""
    return {
        "package": "pneubend",
        "version": package_version(),
        **_git_state(),
        "python": sys.version.split()[0],
        "platform": platform.platform(),
        "started_at": datetime.now(UTC).isoformat(timespec="seconds"),
    }


def _git_state() -> dict[str, Any]:
    def git(*args: str) -> str | None:
        try:
            done = subprocess.run(
                ["git", "-C", str(_SOURCE_DIR), *args], capture_output=True, text=True, timeout=5, check=True
            )
        except (OSError, subprocess.SubprocessError):
            return None
        return done.stdout.strip()

    revision = git("rev-parse", "HEAD")
    if revision is None:
        return {"git_revision": None, "git_dirty": None}
    status = git("status", "--porcelain", "--untracked-files=no")
    return {"git_revision": revision, "git_dirty": bool(status)}


def read_manifest(directory: Path, expected: str) -> dict[str, Any]:
    """The manifest of a saved directory `plot`, `report` or `load_run` reads; `expected` names what it should be."""
    if directory.is_file():
        raise InputError(f"{directory}: is a file; expected {expected}")
    if not directory.is_dir():
        raise InputError(f"{directory}: no such directory")
    path = directory / "manifest.json"
    if not path.exists():
        raise InputError(f"{path}: not found; expected {expected}")
    manifest = read_json_object(path, "manifest")
    try:
        kind = manifest.get("kind")
        (_MANIFESTS.get(kind, SavedManifest) if isinstance(kind, str) else SavedManifest).model_validate(manifest)
    except ValidationError as exc:
        error = exc.errors()[0]
        field = ".".join(str(part) for part in error["loc"])
        raise InputError(f"{path}: {field}: {error['msg']} (got {error['input']!r})") from None
    return manifest


class SavedManifest(BaseModel):
    """The fields every manifest has (`provenance`, the ending), checked by every reader of a saved directory."""

    model_config = ConfigDict(extra="allow", strict=True)
    kind: str | None = None
    status: str
    error: str | None = None
    package: str | None = None
    version: str | None = None
    git_revision: str | None = None
    git_dirty: bool | None = None
    python: str | None = None
    platform: str | None = None
    started_at: str | None = None


class _Budget(BaseModel):
    model_config = ConfigDict(extra="allow", strict=True)
    trials: int | None = None
    seconds: float | int | None = None


class TuneManifest(SavedManifest):
    """A tune directory's own fields, as `report` and `load_tune` read them."""

    methods: list[str] = []
    budget: _Budget | None = None
    train: list[str] = []
    test: list[str] = []
    ranking: list[str] = []
    ranked_on: Literal["test", "train"] = "test"
    summary_lines: list[str] = []
    warnings: list[str] = []
    notes: list[str] = []
    worse_than_config: list[str] = []
    trials: dict[str, int] = {}
    objective: str | None = None


class RobustManifest(SavedManifest):
    """A robust directory's own fields, as `report` reads them."""

    methods: list[str] = []
    references: list[str] = []
    samples: int | None = None
    variations: dict[str, str | float | int | dict[str, Any] | list[Any]] = {}


class SweepManifest(SavedManifest):
    """A sweep directory's own fields, as `report` reads them."""

    methods: list[str] = []
    axes: dict[str, list[Any]] = {}
    fixed: list[Any] = []


_MANIFESTS: dict[Any, type[SavedManifest]] = {"tune": TuneManifest, "robust": RobustManifest, "sweep": SweepManifest}


def write_json(path: Path, data: dict[str, Any]) -> None:
    """Write strict JSON atomically: a non-finite number becomes null, its key listed under "undefined" (unless
    the data gives a reason there). With no room for a new file (a full disk) the file is rewritten in place, so
    a manifest never stays "running" for want of room for a temporary copy."""
    undefined: dict[str, str] = {}
    strict = _finite_or_null(data, "", undefined)
    if undefined:
        strict["undefined"] = {**undefined, **strict.get("undefined", {})}
    text = json.dumps(strict, indent=2, default=str, allow_nan=False) + "\n"
    data = text.encode()
    try:
        replace_output(path, data)
    except OSError:
        if not path.exists():
            raise
        # Reuses the file's blocks: fits where the old version did. Never through a link (O_NOFOLLOW).
        descriptor = os.open(path, os.O_WRONLY | os.O_NOFOLLOW)
        with os.fdopen(descriptor, "wb") as handle:
            handle.write(data)
            handle.truncate()


def _finite_or_null(value: Any, key: str, undefined: dict[str, str]) -> Any:
    if isinstance(value, float) and not math.isfinite(value):
        undefined[key] = f"not finite ({value!r})"
        return None
    if isinstance(value, dict):
        return {k: _finite_or_null(v, f"{key}.{k}" if key else str(k), undefined) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_finite_or_null(v, f"{key}[{i}]", undefined) for i, v in enumerate(value)]
    return value


def write_resolved_config(path: Path, config: BaseModel) -> None:
    """The config with every default filled in; `pneubend run` accepts it as is."""
    data = config.model_dump(mode="json", by_alias=True)
    path.write_text(yaml.safe_dump(data, sort_keys=False))


def is_run_name(name: object) -> bool:
    """Whether `name` (a compare manifest's entry) is one plain path component, never `.`, `..` or a path."""
    return isinstance(name, str) and bool(name) and "/" not in name and "\\" not in name and name not in (".", "..")
