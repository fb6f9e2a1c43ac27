"""Claims on a rig (backends/claim.py): real lock files, held by a real second process."""

import os
import subprocess
import sys

import pytest

from pneubend_cli.backends.claim import board_lock_path, claim
from pneubend_cli.core.errors import InputError

HOLD = (
    "import sys, time; from pneubend_cli.backends.claim import claim; "
    "held = claim(sys.argv[1], 'x'); print(1, flush=True); time.sleep(60)"
)


@pytest.fixture
def holder(tmp_path):
    """A process holding the claim on `tmp_path/rig.lock`; killed at the end."""
    process = subprocess.Popen([sys.executable, "-c", HOLD, str(tmp_path / "rig.lock")], stdout=subprocess.PIPE)
    assert process.stdout.readline().strip() == b"1"
    yield process
    process.kill()
    process.wait()


def test_a_held_claim_is_refused_naming_its_holder_and_dies_with_it(tmp_path, holder):
    path = tmp_path / "rig.lock"
    with pytest.raises(InputError) as refused:
        claim(path, "daq.input.device 'AIO000'")
    assert "daq.input.device 'AIO000'" in str(refused.value) and f"process {holder.pid}" in str(refused.value)
    holder.kill()
    holder.wait()
    held = claim(path, "daq.input.device 'AIO000'")  # a killed holder leaves no stale claim
    assert f"process {os.getpid()}" in path.read_text()
    held.release()
    held.release()  # harmless twice
    claim(path, "again").release()


def test_a_file_that_is_no_lock_file_is_never_written(tmp_path):
    precious = tmp_path / "notes.lock"
    precious.write_text("precious")
    with pytest.raises(InputError) as refused:
        claim(precious, "--shm notes")
    assert str(precious) in str(refused.value) and precious.read_text() == "precious"
    link = tmp_path / "link.lock"
    link.symlink_to(precious)
    with pytest.raises(InputError):
        claim(link, "--shm link")  # never through a symlink
    assert precious.read_text() == "precious"


def test_board_locks_are_one_per_board_and_rig():
    assert board_lock_path("AIO000", "") == board_lock_path("AIO000", "")
    names = {board_lock_path(d, r) for d in ("AIO000", "AIO001") for r in ("", "/dev/shm/a", "/dev/shm/b")}
    assert len(names) == 6
    assert "/" not in board_lock_path("../../etc/x", "").name
