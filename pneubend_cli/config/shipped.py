"""The configs and references shipped with the package: addressable by name from any directory.

The repository's `configs/` and `trajectories/` are their one source: the package's `shipped/` links to
them in an editable install, and a wheel carries copies in the same layout, so the relative CSV paths in
`paper.yaml` hold in both.
"""

import os
import shutil
from os import PathLike
from pathlib import Path

from pneubend_cli.core.errors import InputError

SHIPPED_DIR = Path(__file__).resolve().parents[1] / "shipped"
DEFAULT_CONFIG_NAME = "paper"

# What `init` copies, by the directory it keeps them in (the layout the relative paths in the configs assume).
_STARTER_FILES = {"configs": ("*.yaml",), "trajectories": ("*.csv", "*.yaml")}


def shipped_config_names() -> list[str]:
    """The names of the shipped configs (``paper``, ``rig_example``): their file names without ``.yaml``."""
    return sorted(path.stem for path in (SHIPPED_DIR / "configs").glob("*.yaml"))


def config_file(config: str | PathLike) -> Path:
    """The file a config argument names: a path as given (its reader reports it if missing), or, for a bare name
    (no directory, no suffix) that is no file here, the shipped config of that name (``pneubend run paper``
    anywhere); an InputError listing the shipped names for a bare name that is neither."""
    path = Path(config)
    bare = str(path) == path.name and not path.suffix and str(path) not in ("", ".", "..")
    if not bare or path.exists():
        return path
    if path.name in shipped_config_names():
        return SHIPPED_DIR / "configs" / f"{path.name}.yaml"
    names = ", ".join(shipped_config_names())
    raise InputError(f"config {path}: no such file, and no shipped config of that name (shipped: {names})")


def write_starter(directory: Path) -> list[Path]:
    """Copy the shipped configs and references into `directory` (``configs/``, ``trajectories/``, so the configs'
    relative CSV paths hold) and return the files written; if any exists already, or a path on the way is a
    file, nothing is written (an InputError naming it)."""
    copies = [
        (source, directory / folder / source.name)
        for folder, patterns in _STARTER_FILES.items()
        for pattern in patterns
        for source in sorted((SHIPPED_DIR / folder).glob(pattern))
    ]
    for _, target in copies:
        for existing in (target, *target.parents):
            if existing.exists() or existing.is_symlink():
                if existing == target:
                    raise InputError(f"{target}: exists already; init replaces nothing (choose an empty directory)")
                if not existing.is_dir():
                    raise InputError(f"{directory}: cannot be a directory ({existing} is a file)")
                if not os.access(existing, os.W_OK | os.X_OK):
                    raise InputError(f"{existing}: not writable")
                break
    written = []
    for source, target in copies:
        try:
            target.parent.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(source, target)
        except OSError as exc:
            raise InputError(f"{target}: cannot write ({exc.strerror})") from None
        written.append(target)
    return written
