"""A disk that fills mid-work: the ending is still recorded (in the room reserved for it), and a count
that is printed is what was stored. A real small filesystem (tmpfs, mounted as root) filled by a real file."""

import json
import os
import shutil
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import pytest

from conftest import PAPER_CONFIG, ROOT, wait_for_log

pytestmark = pytest.mark.skipif(
    os.geteuid() != 0 or shutil.which("mount") is None, reason="mounting a small filesystem needs root"
)


@pytest.fixture
def small_disk(tmp_path):
    """A 140 MiB filesystem: above the 100 MiB a run keeps free, so the work starts, then is filled."""
    mount = tmp_path / "disk"
    mount.mkdir()
    subprocess.run(["mount", "-t", "tmpfs", "-o", "size=140m", "tmpfs", str(mount)], check=True)
    yield mount
    subprocess.run(["umount", "-l", str(mount)], check=False)


def fill(disk: Path) -> None:
    with open(disk / "filler", "wb") as handle:
        try:
            while True:
                handle.write(bytes(1 << 20))
                handle.flush()
        except OSError:
            pass


def pneubend(*args) -> subprocess.Popen:
    command = [sys.executable, "-m", "pneubend_cli", *map(str, args)]
    return subprocess.Popen(command, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def test_a_run_whose_disk_fills_records_its_ending_without_a_traceback(small_disk):
    run = pneubend("run", PAPER_CONFIG, "-m", "pid", "-t", "long_120s", "--out", small_disk / "out")
    wait_for_log(small_disk / "out", 1000)
    fill(small_disk)
    _, err = run.communicate(timeout=300)
    assert run.returncode == 1, err
    (directory,) = (small_disk / "out").iterdir()
    manifest = json.loads((directory / "manifest.json").read_text())
    assert manifest["status"] == "failed" and manifest["ending"] == {"kind": "disk_full"}
    assert "Traceback" not in err and str(directory) in err
    assert sorted(p.name for p in directory.iterdir()) == ["config.yaml", "log.csv", "manifest.json"]


def test_a_tune_whose_disk_fills_says_how_many_trials_its_study_kept(small_disk):
    tune = pneubend("tune", PAPER_CONFIG, "-m", "pid", "--trials", "100000", "--out", small_disk / "out")
    deadline = time.monotonic() + 300
    while not list((small_disk / "out").glob("*/study.db")) or _stored(small_disk) < 20:
        assert time.monotonic() < deadline and tune.poll() is None, "the tune stored no trials"
        time.sleep(0.2)
    fill(small_disk)
    _, err = tune.communicate(timeout=300)
    assert tune.returncode == 1, err
    (directory,) = (small_disk / "out").iterdir()
    manifest = json.loads((directory / "manifest.json").read_text())
    assert manifest["status"] == "failed" and manifest["ending"] == {"kind": "disk_full"}
    assert f"{_stored(small_disk)} trials are kept in the study" in err


def _stored(disk: Path) -> int:
    (study,) = disk.glob("out/*/study.db")
    try:
        with sqlite3.connect(f"file:{study}?mode=ro", uri=True) as db:
            return db.execute("SELECT count(*) FROM trials").fetchone()[0]
    except sqlite3.OperationalError:  # the study's tables are being created
        return 0
