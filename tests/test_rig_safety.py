"""A rig is never left unsafe: stalls and deaths of the board, the board's own watchdog, one run per rig.

Real processes throughout: `pneubend emulate-rig` behind the emulator's CAIO library,
`pneubend run --backend daq` against it, stalls made with SIGSTOP/SIGCONT and deaths
with SIGKILL. What the board holds afterwards is read from the board's side: the valve
command from the shared file, the voltage the valve is driven with (looped back onto
input 15) and the chamber pressure through the input board.
"""

import ctypes
import os
import signal
import time

import pytest
from test_hil import VENT_ON_BOARD_V, only_run_dir, pneubend, write_config

from pneubend_cli.backends.caio import Caio, CaioError
from pneubend_cli.hil.emulator import LOOPBACK_CHANNEL
from pneubend_cli.hil.library import SHM_ENV, RigSharedMemory

from conftest import PAPER_CONFIG, Rig, start_run, wait_for_log

VENT_TIMEOUT_S = 5.0  # daq.vent.timeout_s by default
READ_BACK = {"input": {"valve_readback_channel": LOOPBACK_CHANNEL}}  # the vent confirmed by the valve line too
PRESSURE_CHANNEL, KPA_PER_V, ZERO_V = 1, 250.0, 1.0  # the paper's pressure sensor: 1-5 V for 0-1 MPa
VENTED_KPA = 5.0  # a chamber below this reads as vented
INPUTS = 16


def valve_command(rig, library) -> tuple[float, int]:
    """(the valve command the output board holds, writes so far), from the emulator's side of the shared file."""
    shared = RigSharedMemory(library)
    shared.attach(rig.shm_path)
    outputs, _, writes = shared.read_ao(1, 8)
    return outputs[0], writes


def board_after(rig, library, within_s: float = 20.0) -> dict:
    """The board once it answers again (a resumed emulator catches up with the clock first), polled until the
    chamber reads below VENTED_KPA or `within_s` has passed: the valve command, the valve's driven voltage (looped
    back onto an input) and the pressure. CaioError if the board never answers in that time."""
    with pytest.MonkeyPatch.context() as patch:  # the emulated library finds its shared file by SHM_ENV
        patch.setenv(SHM_ENV, str(rig.shm_path))
        caio = Caio(str(library))
        volts = (ctypes.c_float * INPUTS)()
        deadline = time.monotonic() + within_s
        while True:
            try:
                board = caio.init("AIO000")
                break
            except CaioError:
                if time.monotonic() > deadline:
                    raise
                time.sleep(0.05)
        try:
            while True:
                caio.multi_ai(board, INPUTS, volts)
                pressure_kpa = (volts[PRESSURE_CHANNEL] - ZERO_V) * KPA_PER_V
                if pressure_kpa < VENTED_KPA or time.monotonic() > deadline:
                    break
                time.sleep(0.05)
        finally:
            caio.exit(board)
    driven_v = float(volts[LOOPBACK_CHANNEL])
    return {"valve_command_v": valve_command(rig, library)[0], "valve_driven_v": driven_v, "pressure_kpa": pressure_kpa}


def stall(pid: int, seconds: float) -> None:
    os.kill(pid, signal.SIGSTOP)
    time.sleep(seconds)
    os.kill(pid, signal.SIGCONT)


def wait_for_vent(rig, library, timeout_s=60.0) -> None:
    """Until the output board is told the vent after a valve command that filled (the loop's ending began)."""
    filled, deadline = False, time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        command_v, _ = valve_command(rig, library)
        filled = filled or command_v > 2.0  # driving: the loop fills near the valve's neutral, 5 V
        if filled and command_v == VENT_ON_BOARD_V:
            return
        time.sleep(0.001)
    raise AssertionError("the loop never vented after filling")


@pytest.mark.parametrize("stall_s", [0.5, 2.0, 10.0])
def test_a_board_stalled_during_a_run_is_left_vented(tmp_path, start_rig, emulator_library, stall_s):
    """The board (the emulator's process) stops mid-run with the valve open. The loop sees its readings frozen
    and vents; the vent is rewritten until the board answers and the pressure confirms it. Past the vent's
    timeout (5 s) the run ends unconfirmed (exit 5) -- and the board vents once it answers again all the same."""
    rig = start_rig()
    config = write_config(tmp_path, emulator_library, duration_s=30, daq=READ_BACK)
    run = start_run(config, tmp_path / "out", rig)
    wait_for_log(tmp_path / "out", rows=1000)
    stall(rig.process.pid, stall_s)
    _, stderr = run.communicate(timeout=120)
    run_dir, manifest, log = only_run_dir(tmp_path / "out")
    vent = manifest["vent"]
    assert manifest["status"] == "fault" and "Traceback" not in stderr, stderr
    if stall_s < VENT_TIMEOUT_S:
        assert run.returncode == 3 and vent["reached"] and vent["pressure_kpa"] < 5.0, stderr
        assert abs(vent["valve_readback_v"]) < 0.01  # the valve line read back at the vent's 0 V
    else:
        assert run.returncode == 5 and not vent["reached"] and vent["reason"] == "board_not_answering", stderr
        assert manifest["ending"]["kind"] == "vent_unconfirmed" and "warning:" in stderr
    assert manifest["safety"]["fault"]["kind"] in ("readings_frozen", "driver_error"), manifest["safety"]
    after = board_after(rig, emulator_library)
    assert after["valve_command_v"] == VENT_ON_BOARD_V and after["valve_driven_v"] == VENT_ON_BOARD_V, after
    assert after["pressure_kpa"] < 5.0, after


@pytest.mark.parametrize("stall_s", [0.5, 2.0])
def test_a_board_stalled_during_the_vent_is_vented_once_it_answers(tmp_path, start_rig, emulator_library, stall_s):
    """The pressure interlock ends the run; the board stops the moment it is told the vent. The vent is
    confirmed only once the board answers again, by a fresh reading below 5 kPa. The emulated valve exhausts at a
    tenth of the paper's conductance, so that the vent takes longer than the test takes to stop the board."""
    rig = start_rig(PAPER_CONFIG, "--set", "plant.valve.exhaust_conductance_dm3_per_s_bar=0.04")
    config = write_config(
        tmp_path, emulator_library, duration_s=30, daq={**READ_BACK, "limits": {"pressure_max_kpa": 60.0}}
    )
    run = start_run(config, tmp_path / "out", rig)
    wait_for_vent(rig, emulator_library)
    stall(rig.process.pid, stall_s)
    _, stderr = run.communicate(timeout=120)
    assert run.returncode == 3 and "fault (pressure_over_limit)" in stderr and "valve vented" in stderr, stderr
    run_dir, manifest, log = only_run_dir(tmp_path / "out")
    vent = manifest["vent"]
    assert vent["reached"] and vent["pressure_kpa"] < 5.0 and vent["waited_s"] >= stall_s - 0.2, vent
    after = board_after(rig, emulator_library)
    assert after["valve_command_v"] == VENT_ON_BOARD_V and after["valve_driven_v"] == VENT_ON_BOARD_V, after
    assert after["pressure_kpa"] < 5.0, after


def test_a_board_killed_during_the_vent_is_recorded_unconfirmed(tmp_path, start_rig, emulator_library):
    rig = start_rig()
    config = write_config(
        tmp_path, emulator_library, duration_s=30, daq={**READ_BACK, "limits": {"pressure_max_kpa": 60.0}}
    )
    run = start_run(config, tmp_path / "out", rig)
    wait_for_vent(rig, emulator_library)
    os.kill(rig.process.pid, signal.SIGKILL)
    _, stderr = run.communicate(timeout=120)
    assert run.returncode == 5 and "fault (pressure_over_limit)" in stderr and "warning:" in stderr, stderr
    run_dir, manifest, log = only_run_dir(tmp_path / "out")
    vent = manifest["vent"]
    assert not vent["reached"] and vent["reason"] == "board_not_answering" and vent["waited_s"] >= 5.0, vent
    assert manifest["ending"] == {
        "kind": "vent_unconfirmed",
        "reason": "board_not_answering",
        "after": {"status": "fault", "kind": "pressure_over_limit", "message": manifest["ending"]["after"]["message"]},
    }
    assert valve_command(rig, emulator_library)[0] == VENT_ON_BOARD_V  # what the dead board was last told


def test_the_boards_watchdog_vents_when_the_host_dies(tmp_path, start_rig, emulator_library):
    """The host killed mid-run with the valve open: nothing vents from the host side, and the valve command
    stays the loop's last. The output board's watchdog drives the valve at vent after 0.2 s without a write."""
    rig = start_rig()
    config = write_config(tmp_path, emulator_library, duration_s=30)
    run = start_run(config, tmp_path / "out", rig)
    wait_for_log(tmp_path / "out", rows=1000)
    deadline = time.monotonic() + 20.0
    while valve_command(rig, emulator_library)[0] < 5.2:  # filling: the valve open past its neutral
        assert time.monotonic() < deadline, "the loop never opened the valve to fill"
        time.sleep(0.001)
    run.kill()
    run.communicate(timeout=60)
    after = board_after(rig, emulator_library)
    assert after["valve_command_v"] > 5.0 and after["valve_driven_v"] == VENT_ON_BOARD_V, after
    assert after["pressure_kpa"] < 5.0, after
    assert "the watchdog vented" in rig.stop()[0]  # once at least: a loaded machine may stall the host too


def test_one_rig_one_run(tmp_path, start_rig, emulator_library):
    """While a run holds the boards (frozen by SIGSTOP, so it writes nothing meanwhile), a second run and a
    check-daq are refused before they write anything, naming the holder; once the holder is killed its claim
    is gone with it, and the boards open again."""
    rig = start_rig()
    config = write_config(tmp_path, emulator_library, duration_s=60)
    holder = start_run(config, tmp_path / "out", rig)
    wait_for_log(tmp_path / "out", rows=500)
    os.kill(holder.pid, signal.SIGSTOP)
    try:
        _, writes = valve_command(rig, emulator_library)
        second = pneubend("run", config, "--out", tmp_path / "second", rig=rig)
        check = pneubend("check-daq", config, rig=rig)
        for refused in (second, check):
            assert refused.returncode == 2 and "Traceback" not in refused.stderr, refused.stderr
            assert "daq.input.device" in refused.stderr and f"process {holder.pid}" in refused.stderr
        assert not (tmp_path / "second").exists() or not any((tmp_path / "second").iterdir())
        assert valve_command(rig, emulator_library)[1] == writes  # nothing reached the board
    finally:
        holder.kill()
        holder.communicate(timeout=60)
    again = pneubend("check-daq", config, rig=rig)
    assert again.returncode == 0, again.stderr


def test_one_emulator_per_shared_file(tmp_path, start_rig, emulator_library):
    """A second emulator on a live emulator's file is refused and leaves it serving; the file of a killed one
    is taken over by the next."""
    rig = start_rig()
    second = pneubend(
        "emulate-rig", PAPER_CONFIG, "--shm", rig.shm_path, "--library-dir", emulator_library.parent, rig=rig
    )
    assert second.returncode == 2 and f"process {rig.process.pid}" in second.stderr, second.stderr
    config = write_config(tmp_path, emulator_library)
    assert pneubend("check-daq", config, rig=rig).returncode == 0  # the first still serves its file
    rig.process.kill()
    rig.process.communicate(timeout=30)
    assert rig.shm_path.exists()  # left behind by the dead emulator
    successor = Rig(PAPER_CONFIG, rig.shm_path, emulator_library.parent)
    try:
        assert "rig emulator running" in successor.process.stdout.readline()
        done = pneubend("check-daq", config, rig=rig)
        assert done.returncode == 0, done.stderr
    finally:
        successor.stop()


@pytest.mark.parametrize("watchdog_s", ["0", "-1", "nan", "61"])
def test_a_watchdog_time_that_is_not_a_time_is_refused(tmp_path, emulator_library, watchdog_s):
    class AnyEnvironment:
        env = dict(os.environ)

    shm = tmp_path / "rig.shm"
    done = pneubend("emulate-rig", PAPER_CONFIG, "--shm", shm, "--watchdog-s", watchdog_s,
                    "--library-dir", emulator_library.parent, rig=AnyEnvironment)  # fmt: skip
    assert done.returncode == 2 and "--watchdog-s" in done.stderr and "Traceback" not in done.stderr, done.stderr
    assert not any(tmp_path.iterdir())
