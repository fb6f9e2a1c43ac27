"""Hardware in the loop without hardware: `pneubend run --backend daq` against the rig emulator.

Everything is real except the rig: the CAIO library (compiled once per test run), ctypes
calls, the real-time pacing on this machine's clock, the interlocks, the vent, the
exit codes. The emulator runs the twin in its own process at real time.
"""

import ctypes
import json
import os
import re
import signal
import subprocess
import sys
import time

import numpy as np
import optuna
import pandas as pd
import pytest
import yaml

from pneubend_cli.analysis.metrics import tracking_metrics
from pneubend_cli.backends.caio import Caio
from pneubend_cli.backends.daq import DaqBackend
from pneubend_cli.backends.safety import SafetyMonitor
from pneubend_cli.backends.sim import SimBackend
from pneubend_cli.config.controller import Method
from pneubend_cli.config.loading import load_config
from pneubend_cli.control.cascade import controller_params, controller_step, initial_controller_state
from pneubend_cli.core.log_schema import LOG_COLUMNS, PRESSURE_LOG_COLUMNS
from pneubend_cli.evaluation import evaluate, evaluation_task
from pneubend_cli.evaluation.closed_loop import run_closed_loop
from pneubend_cli.evaluation.pressure_loop import run_pressure_loop
from pneubend_cli.hil.emulator import FaultPlan, RigEmulator
from pneubend_cli.hil.library import SHM_ENV, RigSharedMemory
from pneubend_cli.identification.waveforms import ramps_through
from pneubend_cli.references.resolve import build_reference
from pneubend_cli.tuning.space import with_parameters

import conftest
from conftest import PAPER_CONFIG, ROOT, ended_on_a_dead_board, logged_rows, only_run_dir, start_run, wait_for_log

DT = 0.002
VENT_TIMEOUT_S = 2.0  # daq.vent.timeout_s where a test waits for a vent that nothing confirms (5 s by default)
VENT_ON_BOARD_V = ctypes.c_float(-10.0 + 32768 * 20.0 / 65535).value  # 0 V through the ±10 V output board
SINE = {
    "name": "sine",
    "kind": "sine",
    "duration_s": 5,
    "offset_deg": 25,
    "amplitude_deg": 15,
    "frequency_hz": 0.3,
}


def write_config(tmp_path, library, duration_s=5.0, daq=None, name="rig.yaml"):
    """A daq config on the paper's defaults, made to survive a machine that cannot keep time.

    Such a machine (a loaded or oversubscribed VM) stalls the loop for tens of ms: missed
    deadlines must not stop the run, and the kick a stall gives the loop must not trip an
    interlock, so the limits open to the twin's physical range (supply pressure, a fully
    bent actuator). The interlocks have tests of their own, and `daq` overrides these.
    """
    section = {
        "library_path": str(library),
        "pacing": {"max_overruns": 10**6},
        "input": {"angle": {"max_v": 9.9}},
        "limits": {"pressure_max_kpa": 490.0, "angle_max_deg": 170.0},
    }
    for key, value in (daq or {}).items():
        section[key] = {**section.get(key, {}), **value}
    reference = SINE | {"duration_s": duration_s}
    path = tmp_path / name
    path.write_text(yaml.safe_dump({"backend": "daq", "daq": section, "references": [reference]}))
    return path


def pneubend(*args, rig, **popen):
    command = [sys.executable, "-m", "pneubend_cli", *map(str, args)]
    return subprocess.run(command, cwd=ROOT, env=rig.env, capture_output=True, text=True, timeout=300, **popen)


def valve_on_the_rig(rig, library) -> float:
    """What the output board last drove, seen from the emulator's side of the shared file."""
    shared = RigSharedMemory(library)
    shared.attach(rig.shm_path)
    return shared.read_ao(1, 8)[0][0]


def undisturbed(log: pd.DataFrame, recovery_s: float = 1.0) -> np.ndarray:
    """Ticks not within `recovery_s` after a timing disturbance: a tick later than half a period (the
    emulator's phase margin), or a reading identical in both sensors to the one before (the emulator
    itself was held up; live sensors always show noise)."""
    late = log["lateness_us"].to_numpy() > 0.5 * DT * 1e6
    stale = (log["angle_deg"].diff() == 0).to_numpy() & (log["pressure_kpa"].diff() == 0).to_numpy()
    mask = np.ones(len(log), dtype=bool)
    for k in np.flatnonzero(late | stale):
        mask[k : k + round(recovery_s / DT)] = False
    return mask


@pytest.fixture(scope="module")
def sim_runs(tmp_path_factory, emulator_library):
    """The HIL test's config on the sim backend, seeds 0-9: seed 0 to compare with, all for the noise spread."""
    config = load_config(write_config(tmp_path_factory.mktemp("sim"), emulator_library))
    reference = build_reference(config.references[0], DT, config.controller.tuner.theta_max_deg, ROOT).angle_deg
    params = controller_params(config.controller)
    logs = [
        run_closed_loop(SimBackend(config.plant, DT), params, reference, seed, lambda *_: None) for seed in range(10)
    ]
    return [pd.DataFrame(log, columns=LOG_COLUMNS + SimBackend.extra_columns) for log in logs]


def test_hil_run_tracks_as_the_sim_does(tmp_path, start_rig, emulator_library, sim_runs):
    """A 5 s real-time run of the paper's config (2DoF) against the emulator, then the same config and seed on sim.

    Tolerance: with the emulator phase-locked to the loop, HIL and sim step the same plant
    in the same order (the lock-step test below shows the signal path itself adds only
    0.0003 deg); in real time they differ by the noise realisation (the emulator's stream
    is not the sim's seed-0 stream). So the RMSE must agree within 5 standard deviations
    of the sim's seed-to-seed spread plus 0.02 deg for the boards. A stall of the machine
    (a tick later than half a period, or the emulator itself held up) kicks the loop in
    a way no sim run sees, so ticks within 1 s after one are left out on both sides; if
    stalls leave under half the run, the machine cannot keep time and the comparison is
    skipped (the run must still complete, vent and report its timing).
    """
    rig = start_rig()
    done = pneubend("run", write_config(tmp_path, emulator_library), "--out", tmp_path / "out", rig=rig)
    assert done.returncode == 0, done.stderr
    run_dir, manifest, log = only_run_dir(tmp_path / "out")
    assert manifest["status"] == "completed" and manifest["backend"] == "daq"
    assert manifest["safety"]["fault"] is None and manifest["vent"]["reached"]
    realtime = manifest["realtime"]
    assert realtime["ticks"] == len(log) == 2501 and realtime["lateness_us"]["p50"] < 1000
    assert {"p50", "p99", "max", "mean"} <= realtime["compute_us"].keys()
    assert list(log.columns[len(LOG_COLUMNS) :]) == ["lateness_us", "compute_us"]
    assert valve_on_the_rig(rig, emulator_library) == VENT_ON_BOARD_V

    sim = sim_runs[0]
    np.testing.assert_allclose(log["ref_deg"], sim["ref_deg"], atol=1e-4)
    mask = undisturbed(log)
    if mask.mean() < 0.5:
        pytest.skip(
            f"this machine cannot keep time for the comparison: {mask.mean():.0%} of the run undisturbed, "
            f"lateness p99 {realtime['lateness_us']['p99']:.0f} us, {realtime['missed_deadlines']} missed deadlines"
        )

    def rmse(run):
        return float(np.sqrt(np.mean((run["ref_deg"] - run["angle_deg"]).to_numpy()[mask] ** 2)))

    spread = np.std([rmse(run) for run in sim_runs])
    assert abs(rmse(log) - rmse(sim)) <= 5 * spread + 0.02, (rmse(log), rmse(sim), spread)


def test_hil_signal_path_reproduces_the_sim_in_lock_step(tmp_path, emulator_library, sim_runs, monkeypatch):
    """Timing taken out, the HIL path must be the sim: the test alternates a loop tick (CAIO read, interlocks,
    controller, CAIO write) and an emulator tick itself. Same seed, hence the same noise stream; what remains
    is the boards' 16-bit quantisation of the bend sensor's voltage and of the valve command (±10 V here,
    0-10 V in the sim), well under the bend sensor's own 1/64 deg step."""
    config = load_config(write_config(tmp_path, emulator_library))
    monkeypatch.setenv(SHM_ENV, str(tmp_path / "lockstep.shm"))
    emulator = RigEmulator(config, RigSharedMemory(emulator_library), seed=0, fault=FaultPlan())
    emulator.open(tmp_path / "lockstep.shm")
    caio = Caio(str(emulator_library))
    ai, ao = caio.init("AIO000"), caio.init("AIO001")
    safety = SafetyMonitor(config.daq, DT, config.controller.inner.valve_neutral_v)
    params = controller_params(config.controller)
    sim = sim_runs[0]
    state = initial_controller_state(params, sim["ref_deg"][0])
    volts, valve_v, angles = (ctypes.c_float * 2)(), config.daq.output.vent_v, []
    try:
        for k, ref_deg in enumerate(sim["ref_deg"]):
            caio.multi_ai(ai, 2, volts)
            reading = safety.reading(volts[0], volts[1], valve_v, k)
            state, out = controller_step(params, state, ref_deg, *reading)
            valve_v = safety.command_v(out.valve_v)
            caio.single_ao(ao, 0, valve_v)
            emulator.tick(time.perf_counter_ns())
            angles.append(reading.angle_deg)
    finally:
        emulator.close()
    difference = np.abs(np.array(angles) - sim["angle_deg"].to_numpy())
    assert np.median(difference) < 0.005 and difference.max() < 0.05, (np.median(difference), difference.max())
    lock_step = tracking_metrics(sim["ref_deg"].to_numpy(), np.array(angles)).rmse_deg
    sim_rmse = tracking_metrics(sim["ref_deg"].to_numpy(), sim["angle_deg"].to_numpy()).rmse_deg
    assert lock_step == pytest.approx(sim_rmse, abs=0.002)  # measured: 0.0003 deg apart


@pytest.mark.parametrize(
    "case, emulator_options, daq, kind",
    [
        (
            "pressure sensor over range",
            ["--fault", "over-range", "--fault-sensor", "pressure"],
            {"vent": {"timeout_s": VENT_TIMEOUT_S}},
            "sensor_out_of_range",
        ),
        ("bend sensor stuck", ["--fault", "stuck", "--fault-sensor", "angle"], None, "sensor_stuck"),
        ("pressure over the limit", [], {"limits": {"pressure_max_kpa": 60.0}}, "pressure_over_limit"),
    ],
)
def test_a_fault_vents_keeps_the_log_and_exits_3_or_5_if_unconfirmed(
    tmp_path, start_rig, emulator_library, case, emulator_options, daq, kind
):
    fault_after = ["--fault-after-s", "1.5"] if emulator_options else []  # a sensor fault's delay
    rig = start_rig(ROOT / "configs" / "paper.yaml", *emulator_options, *fault_after)
    config = write_config(tmp_path, emulator_library, duration_s=20, daq=daq)
    done = pneubend("run", config, "--out", tmp_path / "out", rig=rig)
    unconfirmed = kind == "sensor_out_of_range"  # a pressure sensor that failed cannot confirm venting
    assert done.returncode == (5 if unconfirmed else 3), (case, done.stderr)
    assert f"fault ({kind})" in done.stderr and "Traceback" not in done.stderr, done.stderr
    run_dir, manifest, log = only_run_dir(tmp_path / "out")
    assert manifest["status"] == "fault" and manifest["safety"]["fault"]["kind"] == kind
    vent = manifest["vent"]
    if unconfirmed:  # held at vent for the whole timeout, and said so: a distinct ending and a warning
        assert not vent["reached"] and vent["reason"] == "pressure_not_trusted" and vent["waited_s"] >= VENT_TIMEOUT_S
        assert vent["pressure_kpa"] is None and "venting not confirmed: pressure sensor not trusted" in done.stderr
        assert manifest["ending"]["kind"] == "vent_unconfirmed" and manifest["ending"]["after"]["kind"] == kind
        assert "warning:" in done.stderr and "check the rig by hand" in done.stderr.lower()
    else:
        assert vent["reached"] and vent["pressure_kpa"] < 5.0 and "valve vented" in done.stderr
    assert valve_on_the_rig(rig, emulator_library) == VENT_ON_BOARD_V
    assert 0 < len(log) == manifest["ticks_logged"] < manifest["ticks_planned"]
    assert not log[list(LOG_COLUMNS)].isna().any().any()
    summary = rig.stop()[0]
    assert "valve at 0.000 V" in summary


def test_the_emulator_dying_mid_run_leaves_its_valve_vented_whatever_the_pacing_tolerates(
    tmp_path, start_rig, emulator_library
):
    """With missed deadlines all but unlimited, the emulator killed mid-run: its last readings stay in the shared
    file, frozen. The freshness watchdog (both sensors unchanged with the valve open, 0.2 s) stops the loop
    driving before the library declares the rig gone (its heartbeat 0.5 s old), so the vent still reaches the
    board: the dead board's valve command is the vent, not the loop's last. Nothing answers to confirm it,
    and the run says so: exit 5, the vent unconfirmed in the manifest."""
    rig = start_rig()
    daq = {"pacing": {"max_overruns": 1000}, "vent": {"timeout_s": VENT_TIMEOUT_S}}
    config = write_config(tmp_path, emulator_library, duration_s=20, daq=daq)
    run = start_run(config, tmp_path / "out", rig)
    wait_for_log(tmp_path / "out", rows=1000)
    os.kill(rig.process.pid, signal.SIGKILL)
    ended_on_a_dead_board(run, tmp_path / "out")
    assert valve_on_the_rig(rig, emulator_library) == VENT_ON_BOARD_V


@pytest.mark.parametrize(
    "signum, code, words, status",
    [
        (signal.SIGINT, 130, "interrupted; valve vented", "interrupted"),
        (signal.SIGTERM, 143, "terminated by SIGTERM; valve vented", "terminated"),
        (signal.SIGHUP, 129, "terminated by SIGHUP; valve vented", "terminated"),
    ],
)
def test_a_stop_signal_vents_and_exits_with_its_code(
    tmp_path, start_rig, emulator_library, signum, code, words, status
):
    """Ctrl-C, SIGTERM (a service manager, `kill`) and SIGHUP (the terminal closed) end alike: vented, recorded."""
    rig = start_rig()
    config = write_config(tmp_path, emulator_library, duration_s=60)
    run = start_run(config, tmp_path / "out", rig)
    log_path = wait_for_log(tmp_path / "out", rows=500)
    rows_before = logged_rows(log_path)
    run.send_signal(signum)
    _, stderr = run.communicate(timeout=60)
    assert run.returncode == code and words in stderr and "Traceback" not in stderr, stderr
    run_dir, manifest, log = only_run_dir(tmp_path / "out")
    assert manifest["status"] == status and manifest["vent"]["reached"]
    assert manifest["vent"]["pressure_kpa"] < 5.0
    assert len(log) == manifest["ticks_logged"] and not log.isna().any().any()
    # A signal is taken between chunks of 50 ticks (0.1 s); the file lags the loop by at most the chunk in hand.
    assert len(log) - rows_before <= 2 * 50
    assert valve_on_the_rig(rig, emulator_library) == VENT_ON_BOARD_V
    chamber_kpa = float(re.search(r"chamber at (-?[\d.]+) kPa", rig.stop()[0]).group(1))
    assert chamber_kpa < 5.0  # the emulator's own (true) chamber pressure once stopped


def test_check_daq_reads_every_channel_and_flags_a_wrong_one(tmp_path, start_rig, emulator_library):
    rig = start_rig()
    config = write_config(tmp_path, emulator_library)
    done = pneubend("check-daq", config, rig=rig)
    assert done.returncode == 0, done.stderr
    assert "ch  0  angle" in done.stdout and "ch  1  pressure" in done.stdout and "held at vent, 0 V" in done.stdout
    wrong = pneubend("check-daq", config, "--set", "daq.input.pressure.channel=5", rig=rig)
    assert wrong.returncode == 3 and "pressure outside the electrical range" in wrong.stderr
    assert valve_on_the_rig(rig, emulator_library) == VENT_ON_BOARD_V


def test_no_emulator_running_is_bad_input(tmp_path, emulator_library):
    class NoRig:
        env = {**os.environ, SHM_ENV: str(tmp_path / "nothing.shm")}

    done = pneubend("run", write_config(tmp_path, emulator_library), "--out", tmp_path / "out", rig=NoRig)
    assert done.returncode == 2 and "error 10003" in done.stderr and "emulator is not running" in done.stderr
    assert not (tmp_path / "out").exists() or not any((tmp_path / "out").iterdir())


def test_tune_on_the_rig_with_no_rig_running_is_bad_input(tmp_path, emulator_library):
    class NoRig:
        env = {**os.environ, SHM_ENV: str(tmp_path / "nothing.shm")}

    config = write_config(tmp_path, emulator_library)
    done = pneubend("tune", config, "--allow-rig", "-m", "pid", "--trials", "2", "--train", "sine",
                    "--out", tmp_path / "out", rig=NoRig)  # fmt: skip
    assert done.returncode == 2 and "emulator is not running" in done.stderr, done.stderr
    assert not (tmp_path / "out").exists()


def test_pressure_loop_runs_on_the_rig(tmp_path, start_rig, emulator_library, monkeypatch):
    """The loop `identify` drives (the inner pressure loop alone), in real time against the emulator."""
    rig = start_rig()
    monkeypatch.setenv(SHM_ENV, str(rig.shm_path))
    config = load_config(write_config(tmp_path, emulator_library))
    backend = DaqBackend(config.daq, DT, config.controller.inner.valve_neutral_v)
    waveform = ramps_through([80.0, 0.0], rate_kpa_s=40.0, dt_s=DT)
    chunks = []
    try:
        log = run_pressure_loop(backend, controller_params(config.controller), waveform, 0, lambda *c: chunks.append(c))
    finally:
        backend.close()
    frame = pd.DataFrame(log, columns=PRESSURE_LOG_COLUMNS + DaqBackend.extra_columns)
    assert len(frame) == waveform.size and not frame.isna().any().any()
    assert max(stop - start for _, start, stop in chunks) <= 50  # 0.1 s chunks on a real-time backend
    error = (frame["pressure_ref_kpa"] - frame["pressure_kpa"]).to_numpy()
    assert np.median(np.abs(error)) < 5.0 and frame["pressure_kpa"].max() == pytest.approx(80.0, abs=15.0)
    assert backend.run_report()["vent"]["reached"]
    assert valve_on_the_rig(rig, emulator_library) == VENT_ON_BOARD_V


def test_compare_on_the_rig_vents_and_rests_between_runs(tmp_path, start_rig, emulator_library):
    rig = start_rig()
    config = write_config(tmp_path, emulator_library, duration_s=1)
    done = pneubend("compare", config, "-m", "pid", "-m", "ff_static", "--no-log", "--out", tmp_path / "out", rig=rig)
    assert done.returncode == 0, done.stderr
    (compare_dir,) = (tmp_path / "out").iterdir()
    assert list(pd.read_csv(compare_dir / "summary.csv")["method"]) == ["pid", "ff_static"]
    for method in ("pid", "ff_static"):
        manifest = json.loads((compare_dir / f"sine_{method}" / "manifest.json").read_text())
        assert manifest["status"] == "completed" and manifest["realtime"]["ticks"] == 501
        assert manifest["vent"]["reached"]
    assert valve_on_the_rig(rig, emulator_library) == VENT_ON_BOARD_V


def test_identify_runs_on_the_rig(tmp_path, start_rig, emulator_library):
    """`pneubend identify --backend daq`: the pressure loop alone at real time through the boards."""
    config = write_config(tmp_path, emulator_library)
    raw = yaml.safe_load(config.read_text())
    raw["identify"] = {"max_pressure_kpa": 80.0, "rate_kpa_s": 80.0, "cycles": 2, "reversal_curves": {"angles_deg": []}}
    config.write_text(yaml.safe_dump(raw))
    rig = start_rig()
    done = pneubend("identify", config, "--out", tmp_path / "out", rig=rig)
    assert done.returncode == 0, done.stderr
    run_dir, manifest, log = only_run_dir(tmp_path / "out")
    assert manifest["status"] == "completed" and manifest["backend"] == "daq"
    assert manifest["realtime"]["ticks"] == len(log) == 2001  # 2 cycles of 0 -> 80 -> 0 kPa at 80 kPa/s
    assert manifest["vent"]["reached"]
    # The twin behind the boards bends to about 25 deg at 80 kPa and comes back.
    assert 15.0 < log["angle_deg"].max() < 35.0
    zones = pd.read_csv(run_dir / "deadzones.csv")
    assert {"up_to_down", "down_to_up"} <= set(zones["direction"])
    top = zones[zones["direction"] == "up_to_down"]["width_kpa"]
    assert (top > 3.0).all()  # the unloading dead zone at the top of the loop is there on the rig too
    assert (run_dir / "plant_fit.yaml").is_file()


def test_tune_on_the_rig_runs_its_trials_vented_between_them(tmp_path, start_rig, emulator_library):
    """`tune --allow-rig`: two trials of PID on a 1 s sine, each a real-time closed loop through the boards.

    Each run ends vented (the backend's own report, confirmed by the pressure sensor, and
    the chamber read by the emulator at the end), the next starts from rest. The last run
    is the tuned gains' judgement: with the same gains and reference as the best trial it
    must score as that trial did, up to the noise (both are rig runs, different noise).
    """
    rig = start_rig()
    config = write_config(tmp_path, emulator_library, duration_s=1)
    done = pneubend("tune", config, "--allow-rig", "-m", "pid", "--trials", "2", "--train", "sine",
                    "--study", "rig", "--out", tmp_path / "out", rig=rig)  # fmt: skip
    assert done.returncode == 0, done.stderr
    tune_dir = tmp_path / "out" / "tune_rig"
    manifest = json.loads((tune_dir / "manifest.json").read_text())
    assert manifest["status"] == "completed" and manifest["backend"] == "daq" and manifest["trials"] == {"pid": 2}
    assert manifest["test"] == [] and manifest["ranked_on"] == "train"
    study = optuna.load_study(study_name="rig.pid", storage=f"sqlite:///{tune_dir / 'study.db'}")
    assert [t.state for t in study.trials] == [optuna.trial.TrialState.COMPLETE] * 2
    for trial in study.trials:
        (vent,) = trial.user_attrs["vent"]  # one training reference, one run, one vent
        assert vent["reached"] and vent["pressure_kpa"] < 5.0, vent
        assert 0.0 < trial.value < 1e3  # tracked: neither diverged nor the penalty's scale
    comparison = pd.read_csv(tune_dir / "comparison.csv")
    assert len(comparison) == 2 and set(comparison["set"]) == {"train"}
    assert manifest["last_run"]["vent"]["reached"] and manifest["last_run"]["safety"]["fault"] is None
    assert valve_on_the_rig(rig, emulator_library) == VENT_ON_BOARD_V
    chamber_kpa = float(re.search(r"chamber at (-?[\d.]+) kPa", rig.stop()[0]).group(1))
    assert chamber_kpa < 5.0

    realtime = manifest["last_run"]["realtime"]
    loaded = load_config(config)
    reference = build_reference(loaded.references[0], DT, loaded.controller.tuner.theta_max_deg, ROOT).angle_deg
    task = evaluation_task(with_parameters(loaded, study.best_params), Method.PID, reference, 0)
    (twin,) = evaluate([task], 1)
    on_rig = comparison[comparison["gains"] == "tuned"]["rmse_deg"].item()
    if realtime["missed_deadlines"] > 0 or realtime["lateness_us"]["p99"] > 0.5 * DT * 1e6:
        pytest.skip(f"this machine cannot keep time for the comparison: {realtime['missed_deadlines']} missed "
                    f"deadlines, lateness p99 {realtime['lateness_us']['p99']:.0f} us")  # fmt: skip
    assert on_rig == pytest.approx(twin.metrics.rmse_deg, rel=0.1, abs=0.05)


def test_tune_on_the_rig_stops_at_a_fault_and_keeps_the_finished_trials(tmp_path, start_rig, emulator_library):
    """The bend sensor freezes 3.5 s after the valve first opens: after the first trial of a 2 s reference.
    The tuning ends as a fault, vented, the trial in flight failed and the finished ones kept."""
    rig = start_rig(ROOT / "configs" / "paper.yaml", "--fault", "stuck", "--fault-sensor", "angle",
                    "--fault-after-s", "3.5")  # fmt: skip
    config = write_config(tmp_path, emulator_library, duration_s=2)
    done = pneubend("tune", config, "--allow-rig", "-m", "pid", "--trials", "4", "--train", "sine",
                    "--study", "rig", "--out", tmp_path / "out", rig=rig)  # fmt: skip
    assert done.returncode == 3, done.stderr
    assert "fault (" in done.stderr and "valve vented" in done.stderr and "Traceback" not in done.stderr
    tune_dir = tmp_path / "out" / "tune_rig"
    manifest = json.loads((tune_dir / "manifest.json").read_text())
    assert manifest["status"] == "fault" and manifest["trials"] == {}
    study = optuna.load_study(study_name="rig.pid", storage=f"sqlite:///{tune_dir / 'study.db'}")
    states = [t.state for t in study.trials]
    complete, fail = optuna.trial.TrialState.COMPLETE, optuna.trial.TrialState.FAIL
    assert len(states) >= 2 and states == [complete] * (len(states) - 1) + [fail], states
    assert valve_on_the_rig(rig, emulator_library) == VENT_ON_BOARD_V


def test_tune_on_the_rig_stopped_by_sigterm_vents_and_keeps_the_finished_trials(tmp_path, start_rig, emulator_library):
    rig = start_rig()
    config = write_config(tmp_path, emulator_library, duration_s=2)
    tune = subprocess.Popen(
        [sys.executable, "-m", "pneubend_cli", "tune", str(config), "--allow-rig", "-m", "pid", "--trials", "20",
         "--train", "sine", "--study", "rig", "--out", str(tmp_path / "out")],
        cwd=ROOT, env=rig.env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    while " trial " not in (line := tune.stdout.readline()):  # the first trial finished and reported
        assert line, tune.stderr.read()
    time.sleep(1.0)  # into the second trial's run
    tune.send_signal(signal.SIGTERM)
    _, stderr = tune.communicate(timeout=60)
    assert tune.returncode == 143 and "terminated by SIGTERM; valve vented" in stderr, stderr
    assert "Traceback" not in stderr
    tune_dir = tmp_path / "out" / "tune_rig"
    assert json.loads((tune_dir / "manifest.json").read_text())["status"] == "terminated"
    study = optuna.load_study(study_name="rig.pid", storage=f"sqlite:///{tune_dir / 'study.db'}")
    states = [t.state for t in study.trials]
    complete, fail = optuna.trial.TrialState.COMPLETE, optuna.trial.TrialState.FAIL
    assert len(states) >= 2 and states == [complete] * (len(states) - 1) + [fail], states
    assert valve_on_the_rig(rig, emulator_library) == VENT_ON_BOARD_V
    chamber_kpa = float(re.search(r"chamber at (-?[\d.]+) kPa", rig.stop()[0]).group(1))
    assert chamber_kpa < 5.0


def test_the_emulator_never_replaces_a_file_that_is_not_its_own(tmp_path, emulator_library):
    """--shm names the file the emulator makes and removes at exit: any other existing file is refused, untouched."""
    precious = tmp_path / "notes.txt"
    precious.write_text("precious")
    done = conftest.pneubend("emulate-rig", PAPER_CONFIG, "--shm", precious, "--library-dir", emulator_library.parent)
    assert done.returncode == 2 and "exists and is not a rig emulator's shared file" in done.stderr, done.stderr
    assert precious.read_text() == "precious"
    dangling = tmp_path / "link"
    dangling.symlink_to(tmp_path / "nowhere")  # removed at exit, it would be lost; a link is never replaced
    done = conftest.pneubend("emulate-rig", PAPER_CONFIG, "--shm", dangling, "--library-dir", emulator_library.parent)
    assert done.returncode == 2 and "exists and is not a rig emulator's shared file" in done.stderr, done.stderr
    assert dangling.is_symlink()
