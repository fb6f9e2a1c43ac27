"""The nidaqmx backend through NI's real `nidaqmx` package against the emulated NI-DAQmx C library.

Everything is real except the board: the package's own code paths (its library loader,
its tasks, channels, timing, stream readers and writers), ctypes calls into
libnidaqmx.so (the emulated one, compiled once per test run), the board's sample clock
kept in that library, the interlocks, the vent, the exit codes. The rig emulator
(`emulate-rig --kind nidaqmx`) runs the twin in its own process at real time, behind the
same shared file as the CAIO library's.

Rehearsal settings: this machine cannot keep a 2 ms period under load, so late ticks are
all but unlimited and the interlocks open to the twin's physical range (a stall kicks the
loop); the late-tick limit and the interlocks have tests of their own.
"""

import ctypes
import os
import re
import shlex
import signal
import subprocess
import sys
import time

import nidaqmx
import numpy as np
import pandas as pd
import pytest
import yaml
from nidaqmx.stream_readers import AnalogMultiChannelReader

from pneubend_cli.backends.factory import make_backend
from pneubend_cli.backends.sim import SimBackend
from pneubend_cli.config.loading import load_config
from pneubend_cli.control.cascade import controller_params
from pneubend_cli.core.errors import RigFault
from pneubend_cli.core.log_schema import LOG_COLUMNS
from pneubend_cli.evaluation.closed_loop import run_closed_loop
from pneubend_cli.hil.emulator import LOOPBACK_CHANNEL
from pneubend_cli.hil.library import SHM_ENV, RigSharedMemory, build_nidaqmx_library
from pneubend_cli.references.resolve import build_reference

from conftest import ROOT, Rig, ended_on_a_dead_board, only_run_dir, start_run, wait_for_log

DT = 0.002
VENT_ON_BOARD_V = ctypes.c_float(-10.0 + 32768 * 20.0 / 65535).value  # 0 V through the ±10 V output range
SINE = {"name": "sine", "kind": "sine", "offset_deg": 25, "amplitude_deg": 15, "frequency_hz": 0.3}


@pytest.fixture(scope="session")
def ni_library(tmp_path_factory):
    """The emulated libnidaqmx.so, compiled with the machine's C compiler once per test run."""
    return build_nidaqmx_library(tmp_path_factory.mktemp("nidaqmx"))


def write_config(tmp_path, duration_s=5.0, section=None, name="ni.yaml"):
    settings = {
        "max_late_ticks": 10**6,
        "input": {"angle": {"max_v": 9.9}, "valve_readback_channel": LOOPBACK_CHANNEL},
        "limits": {"pressure_max_kpa": 490.0, "angle_max_deg": 170.0},
    }
    for key, value in (section or {}).items():
        settings[key] = {**settings.get(key, {}), **value} if isinstance(value, dict) else value
    path = tmp_path / name
    reference = SINE | {"duration_s": duration_s}
    path.write_text(yaml.safe_dump({"backend": "nidaqmx", "nidaqmx": settings, "references": [reference]}))
    return path


@pytest.fixture
def start_ni_rig(tmp_path, ni_library):
    """Start `emulate-rig CONFIG --kind nidaqmx` emulators; `rig.env` reaches the emulated library."""
    rigs = []

    def start(config, *options: str) -> Rig:
        rig = Rig(config, tmp_path / f"ni{len(rigs)}.shm", ni_library.parent.parent, "--kind", "nidaqmx", *options)
        rig.env["LD_LIBRARY_PATH"] = str(ni_library.parent)
        rigs.append(rig)
        return rig

    yield start
    for rig in rigs:
        rig.stop()


def pneubend(*args, rig):
    command = [sys.executable, "-m", "pneubend_cli", *map(str, args)]
    return subprocess.run(command, cwd=ROOT, env=rig.env, capture_output=True, text=True, timeout=300)


def valve_on_the_board(rig, library) -> float:
    """What the output board last took for the valve (Dev1/ao0), seen from the emulator's side of the shared file."""
    shared = RigSharedMemory(library)
    shared.attach(rig.shm_path)
    return shared.read_ao(0, 8)[0][0]


def rehearsal_command(rig) -> str:
    """The command `emulate-rig` printed under "rehearse with:"."""
    for line in rig.process.stdout:
        if line.startswith("rehearse with:"):
            return rig.process.stdout.readline().strip()
    raise AssertionError(f"no rehearsal command printed:\n{rig.stop()}")


def test_the_printed_rehearsal_command_runs_a_loop_that_tracks_as_the_sim_does(tmp_path, start_ni_rig, ni_library):
    """`emulate-rig --kind nidaqmx` prints one command; run as printed (CONFIG filled in), it drives the twin
    through the package and the emulated library, paced by the board's sample clock, and tracks as the sim does.

    Tolerance, as for the CAIO rig (tests/test_hil.py): the emulator phase-locks its ticks half a period after
    the host's writes, so HIL and sim step the same plant in the same order and differ by the noise realisation;
    the RMSE must agree within 5 standard deviations of the sim's seed-to-seed spread (seeds 0-9) plus 0.02 deg
    for the boards' 16-bit quantisation. Ticks within 1 s after a tick the driver reported late (the host missed
    a sample clock, a kick no sim run sees) are left out on both sides; if that leaves under half the run, the
    machine cannot keep time and only the run's own figures are checked.
    """
    config = write_config(tmp_path)
    rig = start_ni_rig(config)
    command = rehearsal_command(rig)
    assert re.fullmatch(rf"LD_LIBRARY_PATH=\S+ {SHM_ENV}=\S+ pneubend run CONFIG --backend nidaqmx", command)
    words = shlex.split(command.replace("CONFIG", shlex.quote(str(config))))
    env = {**os.environ, "PATH": f"{os.path.dirname(sys.executable)}:{os.environ['PATH']}"}
    env.update(word.split("=", 1) for word in words[:2])
    done = subprocess.run([*words[2:], "--out", str(tmp_path / "out")], env=env, capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    run_dir, manifest, log = only_run_dir(tmp_path / "out")
    assert manifest["status"] == "completed" and manifest["backend"] == "nidaqmx" and manifest["vent"]["reached"]
    realtime = manifest["realtime"]
    assert realtime["pacing"] == "board sample clock" and realtime["ticks"] == len(log) == 2501
    assert list(log.columns[len(LOG_COLUMNS) :]) == ["late_ticks", "compute_us"]
    late = log["late_ticks"].to_numpy()
    assert (np.diff(late) >= 0).all() and late[-1] == realtime["late_ticks"]
    assert valve_on_the_board(rig, ni_library) == VENT_ON_BOARD_V

    loaded = load_config(config)
    reference = build_reference(loaded.references[0], DT, loaded.controller.tuner.theta_max_deg, ROOT).angle_deg
    params = controller_params(loaded.controller)
    sims = [
        pd.DataFrame(
            run_closed_loop(SimBackend(loaded.plant, DT), params, reference, seed, lambda *_: None),
            columns=LOG_COLUMNS + SimBackend.extra_columns,
        )
        for seed in range(10)
    ]
    np.testing.assert_allclose(log["ref_deg"], sims[0]["ref_deg"], atol=1e-4)
    mask = np.ones(len(log), dtype=bool)
    for k in np.flatnonzero(np.diff(late, prepend=0) > 0):
        mask[k : k + round(1.0 / DT)] = False
    if mask.mean() < 0.5:
        pytest.skip(f"this machine cannot keep time: {late[-1]} late ticks, {mask.mean():.0%} of the run undisturbed")

    def rmse(run):
        return float(np.sqrt(np.mean((run["ref_deg"] - run["angle_deg"]).to_numpy()[mask] ** 2)))

    spread = np.std([rmse(run) for run in sims])
    assert abs(rmse(log) - rmse(sims[0])) <= 5 * spread + 0.02, (rmse(log), rmse(sims[0]), spread)


def test_late_ticks_are_the_drivers_report_and_past_the_limit_a_fault_that_vents(
    tmp_path, start_ni_rig, ni_library, monkeypatch
):
    """The backend never sleeps to a deadline of its own: it waits on the board's sample clock. A host held up
    for 5 periods before a step missed clocks since its previous wait, and the driver says so (isLate): each such
    step adds one late tick at least (more only if this machine held the host up elsewhere too). Past
    `max_late_ticks` the step raises `overruns`, and the vent that follows is confirmed by the board, the valve
    line read back at the vent voltage."""
    rig = start_ni_rig(write_config(tmp_path))
    monkeypatch.setenv("LD_LIBRARY_PATH", str(ni_library.parent))
    monkeypatch.setenv(SHM_ENV, str(rig.shm_path))
    neutral_v = load_config(write_config(tmp_path)).controller.inner.valve_neutral_v

    stalls = [50, 100, 150]
    backend = make_backend(load_config(write_config(tmp_path)))
    try:
        backend.reset(0)
        late = []
        for k in range(200):
            if k in stalls:
                time.sleep(5 * DT)
            backend.step(neutral_v)
            late.append(backend.extra_values()[0])
        added = np.diff(late, prepend=0)
        assert all(added[k] >= 1 for k in stalls), added[stalls]
        assert late[-1] == backend.run_report()["realtime"]["late_ticks"] >= len(stalls)
        backend.vent()
    finally:
        backend.close()

    limit = 3
    backend = make_backend(load_config(write_config(tmp_path, section={"max_late_ticks": limit}, name="strict.yaml")))
    try:
        backend.reset(0)
        with pytest.raises(RigFault) as fault:
            for k in range(20 * (limit + 1) + 1):  # the 4th stall at the latest is one late tick too many
                if k % 20 == 0:
                    time.sleep(5 * DT)
                backend.step(neutral_v)
        assert fault.value.kind == "overruns" and "sample clocks" in str(fault.value)
        outcome = backend.vent()
        assert outcome.reached and outcome.pressure_kpa < 5.0
        assert abs(outcome.valve_readback_v - VENT_ON_BOARD_V) < 1e-3  # the valve line, read back on ai15
    finally:
        backend.close()


@pytest.mark.parametrize(
    "case, emulator_options, section, kind",
    [
        (
            "bend sensor stuck",
            ["--fault", "stuck", "--fault-sensor", "angle", "--fault-after-s", "1.5"],
            {},
            "sensor_stuck",
        ),
        ("pressure over the limit", [], {"limits": {"pressure_max_kpa": 60.0}}, "pressure_over_limit"),
    ],
)
def test_a_fault_vents_and_exits_3(tmp_path, start_ni_rig, ni_library, case, emulator_options, section, kind):
    config = write_config(tmp_path, duration_s=20, section=section)
    rig = start_ni_rig(config, *emulator_options)
    done = pneubend("run", config, "--out", tmp_path / "out", rig=rig)
    assert done.returncode == 3, (case, done.stderr)
    assert f"fault ({kind})" in done.stderr and "Traceback" not in done.stderr, done.stderr
    run_dir, manifest, log = only_run_dir(tmp_path / "out")
    assert manifest["status"] == "fault" and manifest["safety"]["fault"]["kind"] == kind
    vent = manifest["vent"]
    assert vent["reached"] and vent["pressure_kpa"] < 5.0 and "valve vented" in done.stderr
    assert abs(vent["valve_readback_v"] - VENT_ON_BOARD_V) < 0.1  # read back from the board, within tolerance
    assert valve_on_the_board(rig, ni_library) == VENT_ON_BOARD_V
    assert 0 < len(log) == manifest["ticks_logged"] < manifest["ticks_planned"]
    assert "valve at 0.000 V" in rig.stop()[0]


def test_the_emulator_dying_mid_run_freezes_the_readings_and_the_run_says_the_vent_is_unconfirmed(
    tmp_path, start_ni_rig, ni_library
):
    """The emulator killed mid-run: the board's clock (in the library) ticks on, its inputs hold their last
    voltages. The freshness watchdog (both sensors unchanged with the valve open, 0.2 s) stops the loop while the
    library still takes writes, so the vent reaches the board; nothing answers to confirm it: exit 5 (after a
    vent timeout of 2 s)."""
    config = write_config(tmp_path, duration_s=30, section={"vent": {"timeout_s": 2.0}})
    rig = start_ni_rig(config)
    run = start_run(config, tmp_path / "out", rig)
    wait_for_log(tmp_path / "out", rows=1000)
    os.kill(rig.process.pid, signal.SIGKILL)
    ended_on_a_dead_board(run, tmp_path / "out")
    assert valve_on_the_board(rig, ni_library) == VENT_ON_BOARD_V


def test_the_boards_watchdog_vents_when_the_host_dies(tmp_path, start_ni_rig, ni_library, monkeypatch):
    """The host killed mid-run: nothing vents from the host side. The emulator's output watchdog drives the valve
    at vent after 0.2 s without a write; the valve line and the pressure, read through the package, show it."""
    config = write_config(tmp_path, duration_s=30)
    rig = start_ni_rig(config)
    run = start_run(config, tmp_path / "out", rig)
    wait_for_log(tmp_path / "out", rows=1000)
    run.kill()
    run.communicate(timeout=60)
    monkeypatch.setenv("LD_LIBRARY_PATH", str(ni_library.parent))
    monkeypatch.setenv(SHM_ENV, str(rig.shm_path))
    with nidaqmx.Task() as task:
        task.ai_channels.add_ai_voltage_chan("Dev1/ai1", min_val=-10, max_val=10)
        task.ai_channels.add_ai_voltage_chan(f"Dev1/ai{LOOPBACK_CHANNEL}", min_val=-10, max_val=10)
        reader, volts = AnalogMultiChannelReader(task.in_stream), np.zeros(2)
        deadline = time.monotonic() + 20
        while True:
            reader.read_one_sample(volts)
            pressure_kpa, valve_line_v = (volts[0] - 1.0) * 250.0, volts[1]  # the PSE540's 250 kPa/V from 1 V
            if pressure_kpa < 5.0 or time.monotonic() > deadline:
                break
            time.sleep(0.05)
    assert pressure_kpa < 5.0 and abs(valve_line_v) < 1e-3, (pressure_kpa, valve_line_v)
    assert "the watchdog vented" in rig.stop()[0]


def test_sigterm_vents_and_exits_143(tmp_path, start_ni_rig, ni_library):
    config = write_config(tmp_path, duration_s=60)
    rig = start_ni_rig(config)
    run = start_run(config, tmp_path / "out", rig)
    wait_for_log(tmp_path / "out", rows=500)
    run.send_signal(signal.SIGTERM)
    _, stderr = run.communicate(timeout=60)
    assert run.returncode == 143 and "terminated by SIGTERM; valve vented" in stderr, stderr
    run_dir, manifest, log = only_run_dir(tmp_path / "out")
    assert manifest["status"] == "terminated" and manifest["vent"]["reached"] and manifest["vent"]["pressure_kpa"] < 5
    assert valve_on_the_board(rig, ni_library) == VENT_ON_BOARD_V


def test_check_backend_passes_against_the_emulator(tmp_path, start_ni_rig):
    config = write_config(tmp_path)
    rig = start_ni_rig(config)
    done = pneubend("check-backend", config, rig=rig)
    assert done.returncode == 0, done.stdout + done.stderr
    assert "verdict: nidaqmx conforms to the Backend contract" in done.stdout
    assert len(re.findall(r"^\s+PASS\s", done.stdout, re.MULTILINE)) == 8, done.stdout


def test_no_emulator_running_is_bad_input(tmp_path, ni_library):
    env = {**os.environ, "LD_LIBRARY_PATH": str(ni_library.parent), SHM_ENV: str(tmp_path / "none.shm")}
    done = subprocess.run(
        [sys.executable, "-m", "pneubend_cli", "run", str(write_config(tmp_path)), "--out", str(tmp_path / "out")],
        cwd=ROOT,
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode == 2 and "emulate-rig --kind nidaqmx" in done.stderr, done.stderr
    assert "Traceback" not in done.stderr
    assert not (tmp_path / "out").exists() or not any((tmp_path / "out").iterdir())
