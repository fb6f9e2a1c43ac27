"""One rule for a stop signal at or after a command's ending, for every kind of command: once the ending is
recorded (the manifest written), the process exits with that ending's code, without a traceback; a signal that
arrives while the manifest is written waits for it."""

import json
import subprocess
import sys

import pytest

from conftest import only_dir

MINI_CONFIG = """\
seed: 3
references:
  - {name: s2, kind: sine, duration_s: 2.0, frequency_hz: 0.5}
  - {name: s3, kind: sine, duration_s: 2.0, frequency_hz: 0.25}
"""

# Sends SIGTERM to itself at a moment of the command's ending, then runs the command line.
HARNESS = """
import os, signal, sys
import pneubend_cli.core.endings as endings
import pneubend_cli.core.rundir as rundir

when = sys.argv[1]
sent = []
write_json, recorded_ending = rundir.write_json, endings.ending_recorded

def manifest_written(path, data):
    top = endings._open_blocks[0] == 0 and path.name == "manifest.json" and data.get("status") == "completed"
    if when == "while-recorded" and top and not sent:
        sent.append(os.kill(os.getpid(), signal.SIGTERM))
    write_json(path, data)

def after_ending(exit_code, ending):  # told once the outermost ending is recorded
    recorded_ending(exit_code, ending)
    if when == "after" and ", in " in ending and not sent:  # the ending's manifest is written
        sent.append(os.kill(os.getpid(), signal.SIGTERM))

rundir.write_json, endings.ending_recorded = manifest_written, after_ending
sys.argv = ["pneubend", *sys.argv[2:]]
from pneubend_cli.__main__ import main
main()
"""

COMMANDS = {
    "run": ["run", "{config}", "-m", "pid", "-t", "s2"],
    "compare": ["compare", "{config}", "-m", "pid", "-m", "two_dof"],
    "sweep": ["sweep", "{config}", "--set", "seed=1,2", "-m", "pid", "--jobs", "1"],
    "robust": ["robust", "{config}", "-n", "2", "-m", "pid", "--jobs", "1"],
    "tune": ["tune", "{config}", "-m", "pid", "--trials", "2", "--train", "s2", "--test", "s3"],
    "identify": ["identify", "{config}", "--set", "identify.cycles=1", "--set", "identify.rate_kpa_s=40",
                 "--set", "identify.reversal_curves.rates_kpa_s=[40]"],
}  # fmt: skip


@pytest.mark.parametrize("when", ["while-recorded", "after"])
@pytest.mark.parametrize("command", list(COMMANDS))
def test_a_signal_at_or_after_the_ending_exits_with_the_recorded_code(tmp_path, command, when):
    config = tmp_path / "mini.yaml"
    config.write_text(MINI_CONFIG)
    args = [a.format(config=config) for a in COMMANDS[command]]
    done = subprocess.run(
        [sys.executable, "-c", HARNESS, when, *args, "--out", str(tmp_path / "out")],
        capture_output=True, text=True, timeout=600,
    )  # fmt: skip
    manifest = json.loads((only_dir(tmp_path / "out") / "manifest.json").read_text())
    assert (done.returncode, manifest["status"]) == (0, "completed"), done.stderr
    assert "Traceback" not in done.stderr
    assert "SIGTERM after the ending was recorded (completed" in done.stderr
