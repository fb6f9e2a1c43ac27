"""Where numba keeps the compiled kernels: a directory keyed to the source the kernels are built from.

numba checks a cached kernel against its own source file only, never against the modules it calls into, so
an edit to control/tuner.py would leave control/cascade.py's cached step running the old tuner. The cache
therefore lives in `pneubend-<key>`, keyed by a hash of the kernel sources (`kernel_sources`): every module
that takes its `njit` from `pneubend_cli.core.compiled`, and every package module such a module imports a
constant (an UPPER_CASE name) or a whole module from. It sits in `$NUMBA_CACHE_DIR` if set, else in
`$XDG_CACHE_HOME/pneubend/numba` (`~/.cache/...`); a new key prunes all but the few most recently used
others. The first compilation in a process says so once on stderr (`CompileNotice`).
"""

import atexit
import hashlib
import os
import re
import shutil
import sys
import tempfile
import threading
import time
import warnings
from pathlib import Path

from numba.core import event

PACKAGE_DIR = Path(__file__).resolve().parent.parent
KEYED_NAME = re.compile(r"pneubend-[0-9a-f]{16}")
# Keyed directories kept besides the one in use (other checkouts, recent versions).
KEEP_OTHERS = 4
# Beside the keyed directories: the seconds the last process that compiled spent compiling.
COMPILE_RECORD = "last_compile_s.txt"
# Said when no compilation was recorded yet: a cold `pneubend compare` on two cores.
DEFAULT_COMPILE_S = "10-40"
# How the notice of a compilation starts (a line of its own on stderr).
COMPILE_NOTICE = "compiling the control and plant kernels for this source"


def use_keyed_cache() -> Path | None:
    """Point numba's cache at the directory keyed to this source; returns it (None if none can be made)."""
    keyed = cache_base() / f"pneubend-{source_key()}"
    try:
        _claim(keyed)
    except OSError:  # an unwritable cache directory: one per user in the temporary directory instead
        keyed = Path(tempfile.gettempdir()) / f"pneubend-numba-{os.getuid()}" / keyed.name
        try:
            _claim(keyed)
        except OSError as exc:
            warnings.warn(f"no directory for compiled code ({exc}); numba caches beside the source", stacklevel=2)
            return None
    os.environ["NUMBA_CACHE_DIR"] = str(keyed)  # read by numba on import, and by the processes this one starts
    if "numba" in sys.modules:  # already imported: make it read the variable again
        from numba.core.config import reload_config

        reload_config()
    return keyed


def source_key() -> str:
    """The first 16 hex digits of a SHA-256 over the kernel sources (`kernel_sources`), by relative path."""
    digest = hashlib.sha256()
    for path in kernel_sources():
        digest.update(path.relative_to(PACKAGE_DIR).as_posix().encode())
        digest.update(b"\0")
        digest.update(path.read_bytes())
        digest.update(b"\0")
    return digest.hexdigest()[:16]


def kernel_sources() -> list[Path]:
    """The package's modules that compiled code is built from, sorted (see the module)."""
    modules = {_module_name(path): path for path in PACKAGE_DIR.rglob("*.py")}
    sources = set()
    for name, path in modules.items():
        text = path.read_text()
        if COMPILER_MODULE in text:
            found = _package_imports(text, modules)
            if COMPILER_MODULE in found["modules"]:
                sources |= {name} | found["constants"] | (found["modules"] - {COMPILER_MODULE})
    return sorted(modules[name] for name in sources)


# The module kernel modules take `njit` from.
COMPILER_MODULE = "pneubend_cli.core.compiled"


def _module_name(path: Path) -> str:
    parts = path.relative_to(PACKAGE_DIR.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


# Top-level imports of package modules (an indented one is inside a function, run by Python only).
_FROM_IMPORT = re.compile(r"^from (pneubend_cli(?:\.\w+)*) import (\([^)]*\)|[^\n]*)", re.MULTILINE)
_IMPORT = re.compile(r"^import (pneubend_cli(?:\.\w+)*)", re.MULTILINE)


def _package_imports(text: str, modules: dict[str, Path]) -> dict[str, set[str]]:
    """The package modules `text` imports at its top level: those it takes UPPER_CASE names from ("constants"),
    and those it imports whole ("modules")."""
    found: dict[str, set[str]] = {"constants": set(), "modules": set(_IMPORT.findall(text)) & set(modules)}
    for module, names in _FROM_IMPORT.findall(text):
        if module == COMPILER_MODULE:
            found["modules"].add(module)
        for name in re.sub(r"#[^\n]*", "", names).strip("()").split(","):
            name = name.split(" as ")[0].strip()
            if f"{module}.{name}" in modules:
                found["modules"].add(f"{module}.{name}")
            elif name.isupper() and module in modules:
                found["constants"].add(module)
    return found


def cache_base() -> Path:
    """The user's NUMBA_CACHE_DIR (or its parent, if it already names a keyed directory), else the user cache."""
    given = os.environ.get("NUMBA_CACHE_DIR")
    if given:
        path = Path(given)
        return path.parent if KEYED_NAME.fullmatch(path.name) else path
    xdg = os.environ.get("XDG_CACHE_HOME")
    return (Path(xdg) if xdg else Path.home() / ".cache") / "pneubend" / "numba"


def _claim(keyed: Path) -> None:
    """Create `keyed` (pruning old siblings when it is new) and mark it as just used."""
    if not keyed.is_dir():
        keyed.mkdir(parents=True, exist_ok=True)
        _prune(keyed)
    os.utime(keyed)


def _prune(keyed: Path) -> None:
    others = [p for p in keyed.parent.iterdir() if p != keyed and p.is_dir() and KEYED_NAME.fullmatch(p.name)]
    others.sort(key=lambda p: p.stat().st_mtime, reverse=True)
    for old in others[KEEP_OTHERS:]:
        shutil.rmtree(old, ignore_errors=True)


class CompileNotice(event.Listener):
    """At the first compilation in this process (numba announces "numba:compile" only on a cache miss), says on
    stderr about how long it takes (the last one's seconds, in `record`); records this process's at its exit.
    Compilations nest (a kernel compiles its callees); only the outermost count."""

    def __init__(self, record: Path) -> None:
        self.record = record
        self.compiled_s = 0.0
        self._depth = 0
        self._started = 0.0
        self._lock = threading.Lock()

    def on_start(self, event) -> None:
        with self._lock:
            if self._depth == 0:
                if self.compiled_s == 0.0:
                    sys.stderr.write(
                        f"{COMPILE_NOTICE} (once; about {self._estimate()} s on this machine); "
                        "later runs load them from the cache\n"
                    )
                    sys.stderr.flush()
                    atexit.register(self._save)
                self._started = time.perf_counter()
            self._depth += 1

    def on_end(self, event) -> None:
        with self._lock:
            self._depth -= 1
            if self._depth == 0:
                self.compiled_s += time.perf_counter() - self._started

    def _estimate(self) -> str:
        try:
            return f"{float(self.record.read_text()):.0f}"
        except (OSError, ValueError):
            return DEFAULT_COMPILE_S

    def _save(self) -> None:
        try:
            self.record.write_text(f"{self.compiled_s:.1f}\n")
        except OSError:  # a read-only cache: the next estimate is the default
            pass


def announce_compilation(keyed: Path | None) -> None:
    """Install the `CompileNotice` for this process, its record beside `keyed` (the cache directory)."""
    base = keyed.parent if keyed is not None else Path(tempfile.gettempdir())
    event.register("numba:compile", CompileNotice(base / COMPILE_RECORD))
