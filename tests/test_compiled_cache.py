"""The compiled-kernel cache is keyed to the kernels' sources, so an edited checkout never runs stale code and an
edit elsewhere keeps the cache; a compilation says so once."""

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pneubend_cli
from pneubend_cli.core import compiled_cache

PACKAGE_DIR = Path(pneubend_cli.__file__).parent
# One control tick of the cascade (which calls the tuner in control/tuner.py): K_P after it, and where things live.
PROBE = """
import os
import pneubend_cli
from pneubend_cli.config.controller import ControllerConfig
from pneubend_cli.control.cascade import controller_params, controller_step, initial_controller_state

params = controller_params(ControllerConfig())
state, out = controller_step(params, initial_controller_state(params, 10.0), 10.0, 9.0, 0.0)
print(out.kp_fb, pneubend_cli.__file__, os.environ.get("NUMBA_CACHE_DIR"))
"""
FLOOR = "return max(gain_initial, gain_previous + change)"
EDITED_FLOOR = "return max(gain_initial, gain_previous + change) + 1.0"


def test_an_edit_to_a_called_module_is_compiled_not_served_stale(tmp_path):
    """Edit the tuner in a copy of the package, run a tick of the cascade before and after.

    numba checks a cached function against its own file only: `controller_step` lives in
    control/cascade.py and has the tuner compiled into it, so after an edit of
    control/tuner.py numba alone serves the old tuner from cascade's cache. The second
    copy shows that, with the keying removed from its compiled.py: its K_P does not change.
    With the keying, the edit gives a new cache directory and the new K_P.
    """
    keyed = _copy_package(tmp_path / "keyed")
    unkeyed = _copy_package(tmp_path / "unkeyed")
    compiled = unkeyed / "pneubend_cli" / "core" / "compiled.py"
    keying = "\nannounce_compilation(use_keyed_cache())\n"
    assert keying in compiled.read_text()
    compiled.write_text(compiled.read_text().replace(keying, "\n"))
    cache_dir = tmp_path / "user_cache"

    kp_before, where, keyed_dir_before = _probe(keyed, cache_dir)
    assert Path(where).is_relative_to(keyed)  # the copy ran, not the checkout
    assert Path(keyed_dir_before).parent == cache_dir  # a user's NUMBA_CACHE_DIR gets a keyed subdirectory
    assert any(Path(keyed_dir_before).rglob("*.nbi"))  # numba cached there
    stale_before, _, _ = _probe(unkeyed, cache_dir)
    assert float(kp_before) == float(stale_before) == 0.1

    for copy in (keyed, unkeyed):
        tuner = copy / "pneubend_cli" / "control" / "tuner.py"
        tuner.write_text(tuner.read_text().replace(FLOOR, EDITED_FLOOR))

    kp_after, _, keyed_dir_after = _probe(keyed, cache_dir)
    stale_after, _, _ = _probe(unkeyed, cache_dir)
    assert keyed_dir_after != keyed_dir_before
    assert float(kp_after) == 1.1  # the edited tuner ran
    assert float(stale_after) == 0.1  # numba alone: the old tuner, from cascade's cache


def test_the_key_follows_the_kernel_sources_only_and_a_keyed_directory_is_not_keyed_again(tmp_path, monkeypatch):
    copy = _copy_package(tmp_path / "copy") / "pneubend_cli"
    monkeypatch.setattr(compiled_cache, "PACKAGE_DIR", copy)
    key = compiled_cache.source_key()
    assert key == compiled_cache.source_key()
    sources = {path.relative_to(copy).as_posix() for path in compiled_cache.kernel_sources()}
    assert {"plant/valve.py", "control/tuner.py", "backends/twin_ticks.py"} <= sources  # they define kernels
    assert "core/limits.py" in sources  # its bounds are constants frozen into the evaluation kernel
    assert not {"report/page.py", "config/controller.py", "cli/experiment.py", "core/compiled.py"} & sources
    for edited in ("report/page.py", "config/controller.py", "cli/experiment.py"):  # no kernel: the cache stays
        _append(copy / edited, "\n# edited\n")
        assert compiled_cache.source_key() == key, edited
    for edited in ("plant/valve.py", "core/limits.py"):  # compiled in: a new cache
        _append(copy / edited, "\n# edited\n")
        assert compiled_cache.source_key() != key, edited
        key = compiled_cache.source_key()
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path / "mine"))
    assert compiled_cache.cache_base() == tmp_path / "mine"
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path / "mine" / f"pneubend-{key}"))  # as a child process sees it
    assert compiled_cache.cache_base() == tmp_path / "mine"


def _append(path: Path, text: str) -> None:
    path.write_text(path.read_text() + text)


def test_a_compilation_is_announced_once_and_a_cache_load_is_not(tmp_path):
    """Two kernels compiled in one process: one notice on stderr. Loaded from the cache: none."""
    probe = (
        "from pneubend_cli.plant.sensors import quantise, write_valve_v\n"
        "from pneubend_cli.config.plant import SensorsConfig\n"
        "from pneubend_cli.plant.sensors import sensor_params\n"
        "print(quantise(1.26, 0.0, 10.0, 0.5), write_valve_v(sensor_params(SensorsConfig()), 5.0))\n"
    )
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "cache")}
    runs = [subprocess.run([sys.executable, "-c", probe], env=env, capture_output=True, text=True, timeout=300)
            for _ in range(2)]  # fmt: skip
    assert [done.returncode for done in runs] == [0, 0], runs[0].stderr
    assert runs[0].stdout == runs[1].stdout and runs[0].stdout.startswith("1.5 ")
    (notice,) = runs[0].stderr.splitlines()  # one line, however many kernels compiled
    assert notice.startswith(compiled_cache.COMPILE_NOTICE)
    assert runs[1].stderr == ""
    recorded = float((tmp_path / "cache" / compiled_cache.COMPILE_RECORD).read_text())
    assert recorded > 0  # the next cold compilation's estimate


def test_old_keyed_directories_are_pruned_when_a_new_key_is_used(tmp_path):
    base = tmp_path / "cache"
    old = [base / f"pneubend-{i:016x}" for i in range(compiled_cache.KEEP_OTHERS + 2)]
    for age, path in enumerate(old):
        path.mkdir(parents=True)
        os.utime(path, (1e9 - age, 1e9 - age))  # old[0] the most recently used
    mine = base / "not-ours"
    mine.mkdir()
    probe = "import os, pneubend_cli.core.compiled; print(os.environ['NUMBA_CACHE_DIR'])"
    env = {**os.environ, "NUMBA_CACHE_DIR": str(base)}
    done = subprocess.run([sys.executable, "-c", probe], env=env, capture_output=True, text=True, timeout=60)
    keyed = Path(done.stdout.strip())
    assert keyed.parent == base and keyed.is_dir() and keyed.name == f"pneubend-{compiled_cache.source_key()}"
    assert [p.exists() for p in old] == [True] * compiled_cache.KEEP_OTHERS + [False, False]
    assert mine.is_dir()  # only keyed directories are ever removed


def _copy_package(parent: Path) -> Path:
    ignore = shutil.ignore_patterns("__pycache__", "*.nbi", "*.nbc")
    shutil.copytree(PACKAGE_DIR, parent / "pneubend_cli", ignore=ignore)
    return parent


def _probe(source_root: Path, cache_dir: Path) -> list[str]:
    env = {**os.environ, "PYTHONPATH": str(source_root), "NUMBA_CACHE_DIR": str(cache_dir)}
    done = subprocess.run(
        [sys.executable, "-c", PROBE], cwd=source_root, env=env, capture_output=True, text=True, timeout=300
    )
    assert done.returncode == 0, done.stderr
    return done.stdout.split()


def test_every_kernel_module_takes_njit_from_the_keyed_compiler():
    """A module decorating kernels with numba's own njit would be cached unkeyed, and could run stale code."""
    direct = [
        path.relative_to(PACKAGE_DIR).as_posix()
        for path in PACKAGE_DIR.rglob("*.py")
        if path.name != "compiled.py" and "from numba import njit" in path.read_text()
    ]
    assert direct == []
