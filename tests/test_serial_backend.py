"""The serial backend: its protocol's frames, and the backend through real pyserial against the board
emulator (`emulate-rig --kind serial`, the twin at real time behind a pseudo-terminal), faults included.

Rehearsal settings: this machine cannot keep a 2 ms period, so late commands and samples lost to the host's
stalls are tolerated, and the board's watchdog waits 5 s (a stall must not trip it; a host that stops does).
"""

import json
import os
import signal
import subprocess
import sys
import threading
import time

import pytest

from pneubend_cli.backends import serial_protocol as proto
from pneubend_cli.backends.conformance import check_backend
from pneubend_cli.backends.factory import make_backend
from pneubend_cli.config.loading import load_config

from conftest import PAPER_CONFIG, ROOT, wait_for_log

REHEARSAL = [
    "serial.max_late_ticks=1000000",
    "serial.link.max_lost_samples=1000000",
    "serial.link.watchdog_ms=5000",
    "serial.link.sample_timeout_s=1.0",
    # The kick a stalled host gives the loop must not trip an interlock: the ranges open to the twin's physical
    # range, as the daq tests' rehearsal does (the interlocks have tests of their own).
    "serial.input.angle.max_v=9.9",
    "serial.limits.pressure_max_kpa=490.0",
    "serial.limits.angle_max_deg=170.0",
]
SINE = "references.0={{name: s, kind: sine, duration_s: {}, amplitude_deg: 15, offset_deg: 15}}"


# --- the protocol ------------------------------------------------------------------------------


def test_crc_is_crc16_ccitt_false():
    assert proto.crc16(b"123456789") == 0x29B1  # the catalogued check value of CRC-16/CCITT-FALSE


def test_frames_survive_a_lost_byte_and_a_corrupted_frame_around_them():
    samples = [proto.Sample(tick, 10000 + tick, 12000, 5000, 0, 0, proto.FLAG_STREAMING) for tick in range(4)]
    frames = [bytearray(proto.encode(proto.SAMPLE, i, proto.SAMPLE_PAYLOAD.pack(*s))) for i, s in enumerate(samples)]
    del frames[1][7]  # a byte lost inside the second frame's payload
    frames[2][9] ^= 0x01  # one bit flipped in the third
    reader = proto.FrameReader()
    stream = b"".join(frames)
    got = []
    for i in range(0, len(stream), 5):  # bytes arrive in arbitrary pieces
        got += reader.feed(stream[i : i + 5])
    assert [proto.sample_of(f).tick for f in got] == [0, 3]
    assert [f.seq for f in got] == [0, 3]
    assert reader.dropped >= 2


# --- the backend against the board emulator ----------------------------------------------------


class Board:
    """`pneubend emulate-rig --kind serial` in its own process; `port` is its pseudo-terminal, `lines` what it
    printed so far."""

    def __init__(self, *options: str):
        command = [sys.executable, "-m", "pneubend_cli", "emulate-rig", str(PAPER_CONFIG), "--kind", "serial"]
        self.process = subprocess.Popen(
            [*command, *options], cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
        )
        self.lines: list[str] = []
        self._reader = threading.Thread(target=lambda: self.lines.extend(self.process.stdout), daemon=True)
        self._reader.start()
        self._output: str | None = None
        line = self.wait_for("--set serial.port=", timeout_s=180)
        self.port = line.rsplit("serial.port=", 1)[1].strip()

    def wait_for(self, words: str, timeout_s: float) -> str:
        """The first line printed that holds `words`, once printed."""
        deadline = time.monotonic() + timeout_s
        while not (found := [line for line in self.lines if words in line]):
            if self.process.poll() is not None or time.monotonic() > deadline:
                raise AssertionError(f"the board emulator never printed {words!r}:\n{self.stop()}")
            time.sleep(0.05)
        return found[0]

    def stop(self) -> str:
        """Ctrl-C the emulator (if still running); returns all it printed. Harmless twice."""
        if self._output is None:
            if self.process.poll() is None:
                self.process.send_signal(signal.SIGINT)
            self.process.wait(timeout=60)
            self._reader.join()
            self._output = "".join(self.lines) + self.process.stderr.read()
        return self._output


@pytest.fixture(scope="module")
def compiled(tmp_path_factory):
    """A short run on the twin first, so the compiled code (the loop's, the log writer's) is in the cache.

    The log writer loads its compiled formatter beside the loop's first ticks; compiling it holds the
    interpreter for seconds after a change of the source, a silence the board's watchdog would rightly vent.
    """
    out = tmp_path_factory.mktemp("warm")
    done = subprocess.run(
        [sys.executable, "-m", "pneubend_cli", "run", str(PAPER_CONFIG), "--method", "pid", "--out", str(out),
         "--set", SINE.format(1)],
        cwd=ROOT, capture_output=True, text=True, timeout=600,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr


@pytest.fixture
def board(compiled):
    boards = []

    def start(*options: str) -> Board:
        boards.append(Board(*options))
        return boards[-1]

    yield start
    for made in boards:
        made.stop()


def run_against(board: Board, out, *options: str, duration_s: float = 6) -> subprocess.Popen:
    sets = [f"serial.port={board.port}", *REHEARSAL, SINE.format(duration_s)]
    command = ["run", str(PAPER_CONFIG), "--backend", "serial", "--method", "pid", "--out", str(out)]
    command += [arg for value in sets for arg in ("--set", value)]
    return subprocess.Popen(
        [sys.executable, "-m", "pneubend_cli", *command, *options],
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def manifest_of(out) -> dict:
    (manifest,) = out.glob("*/manifest.json")
    return json.loads(manifest.read_text())


def test_the_serial_backend_conforms(board):
    made = board()
    config = load_config(PAPER_CONFIG, ["backend=serial", f"serial.port={made.port}", *REHEARSAL])
    report = check_backend(make_backend(config), config.controller.dt_s, config.controller.inner.valve_neutral_v)
    assert report.passed, report.checks
    assert report.timing["paced"]


def test_no_board_on_the_port_is_bad_input(tmp_path):
    master, slave = os.openpty()  # a terminal that nobody answers on
    try:
        done = subprocess.run(
            [sys.executable, "-m", "pneubend_cli", "check-backend", str(PAPER_CONFIG), "--backend", "serial",
             "--set", f"serial.port={os.ttyname(slave)}", "--set", "serial.link.open_timeout_s=0.3"],
            cwd=ROOT, capture_output=True, text=True, timeout=120,
        )  # fmt: skip
    finally:
        os.close(master)
        os.close(slave)
    assert done.returncode == 2 and "serial.port" in done.stderr and "Traceback" not in done.stderr


@pytest.mark.parametrize("fault", ["drop-byte", "corrupt-frame"])
def test_a_damaged_frame_costs_one_sample_and_the_run_goes_on(board, tmp_path, fault):
    made = board("--fault", fault, "--fault-after-s", "1")
    run = run_against(made, tmp_path, duration_s=2)
    out, err = run.communicate(timeout=300)
    assert run.returncode == 0, err + made.stop()
    serial = manifest_of(tmp_path)["serial"]
    assert serial["host_rx_dropped"] >= 1  # the damaged frame was refused, not read
    assert f"fault: {fault}" in made.stop()


def test_a_board_reset_mid_run_is_a_fault_and_the_host_sees_the_vent(board, tmp_path):
    made = board("--fault", "board-reset", "--fault-after-s", "1")
    run = run_against(made, tmp_path)
    _, err = run.communicate(timeout=300)
    assert run.returncode == 3, err
    manifest = manifest_of(tmp_path)
    assert manifest["status"] == "fault" and manifest["safety"]["fault"]["kind"] == "board_reset"
    assert manifest["vent"]["reached"] is True


def test_a_frozen_sensor_is_a_fault_and_vented(board, tmp_path):
    made = board("--fault", "stuck", "--fault-sensor", "angle", "--fault-after-s", "1")
    run = run_against(made, tmp_path)
    _, err = run.communicate(timeout=300)
    assert run.returncode == 3, err
    manifest = manifest_of(tmp_path)
    assert manifest["safety"]["fault"]["kind"] == "sensor_stuck"
    assert manifest["vent"]["reached"] is True


def test_sigterm_vents_and_ends_terminated(board, tmp_path):
    made = board()
    run = run_against(made, tmp_path)
    wait_for_log(tmp_path, 500)
    run.send_signal(signal.SIGTERM)
    _, err = run.communicate(timeout=120)
    assert run.returncode == 143, err
    manifest = manifest_of(tmp_path)
    assert manifest["status"] == "terminated" and manifest["vent"]["reached"] is True


def test_a_host_that_stops_mid_run_is_vented_by_the_board(board, tmp_path):
    made = board()
    run = run_against(made, tmp_path)
    log = wait_for_log(tmp_path, 1000)  # two seconds in, the valve has left vent
    run.kill()  # SIGKILL: the host says nothing more, vents nothing
    run.communicate(timeout=60)
    made.wait_for("watchdog: no frame from the host", timeout_s=30)  # the watchdog's 5 s
    made.wait_for("watchdog: chamber below 5 kPa", timeout_s=30)  # then the exhaust
    lines = made.stop()
    assert "chamber at" in lines.splitlines()[-1] and log.exists()


def test_a_second_run_on_a_board_in_use_is_refused_and_leaves_the_first_alone(board, tmp_path):
    made = board()
    first = run_against(made, tmp_path / "first")
    wait_for_log(tmp_path / "first", 500)
    second = run_against(made, tmp_path / "second")
    _, err = second.communicate(timeout=120)
    assert second.returncode == 2, err
    assert f"serial.port '{made.port}'" in err and f"process {first.pid}" in err
    assert not (tmp_path / "second").exists() or not any((tmp_path / "second").iterdir())
    _, err = first.communicate(timeout=300)
    assert first.returncode == 0, err + made.stop()
    assert manifest_of(tmp_path / "first")["status"] == "completed"


def test_a_vent_the_board_cannot_confirm_ends_the_run_with_exit_code_5(board, tmp_path):
    # The exhaust all but shut: the chamber fills at rest, so neither the vent before the run nor the one after
    # it brings the pressure below the threshold.
    made = board("--set", "plant.valve.exhaust_conductance_dm3_per_s_bar=0.0001")
    run = run_against(made, tmp_path, "--set", "serial.vent.timeout_s=1")
    _, err = run.communicate(timeout=300)
    assert run.returncode == 5 and "warning:" in err and "Traceback" not in err, err
    manifest = manifest_of(tmp_path)
    vent = manifest["vent"]
    assert not vent["reached"] and vent["reason"] == "pressure_above_threshold" and vent["pressure_kpa"] > 5.0, vent
    assert manifest["status"] == "fault" and manifest["ending"]["kind"] == "vent_unconfirmed"
    assert manifest["ending"]["after"]["kind"] == "not_at_rest", manifest["ending"]
