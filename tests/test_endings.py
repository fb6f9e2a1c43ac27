"""Every ending of every command (design reference §5): status, exit code, one line, what is kept.

Signals are real signals sent to a real `pneubend` process; divergence, sizes and write
failures come from real configs and real limits of the operating system.
"""

import json
import os
import re
import resource
import signal
import subprocess
import sys
import time

import numpy as np
import pandas as pd
import pytest
import yaml

from pneubend_cli.config.loading import load_config
from pneubend_cli.core.compiled_cache import COMPILE_NOTICE
from pneubend_cli.core.errors import Diverged, InputError
from pneubend_cli.core.limits import DIVERGED_ABS_DEG, DIVERGED_ABS_KPA, MAX_RUN_TICKS
from pneubend_cli.core.rundir import write_json
from pneubend_cli.evaluation.closed_loop import run_in_chunks
from pneubend_cli.experiment.identify import planned_identify_ticks

from conftest import PAPER_CONFIG, ROOT, only_dir, pneubend, wait_for_log

LONG_SINE = {"name": "long", "kind": "sine", "duration_s": 3600, "offset_deg": 25, "amplitude_deg": 15,
             "frequency_hz": 0.3}  # fmt: skip
SIGNALS = [(signal.SIGTERM, 143, "SIGTERM"), (signal.SIGHUP, 129, "SIGHUP")]


def write_config(tmp_path, **sections) -> str:
    path = tmp_path / "config.yaml"
    path.write_text(yaml.safe_dump({"references": [LONG_SINE], **sections}))
    return str(path)


def strict_json(path):
    """The file as JSON, failing on NaN or Infinity (which Python's json accepts by default)."""

    def refuse(constant):
        raise AssertionError(f"{path}: non-standard JSON constant {constant}")

    return json.loads(path.read_text(), parse_constant=refuse)


def start(*args, cwd=ROOT, **popen):
    return subprocess.Popen(
        [sys.executable, "-m", "pneubend_cli", *map(str, args)],
        cwd=cwd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, **popen,
    )  # fmt: skip


# --- signals -------------------------------------------------------------------------------------------------


@pytest.mark.parametrize("signum, code, name", SIGNALS)
def test_a_signal_ends_a_run_as_ctrl_c_does(tmp_path, signum, code, name):
    process = start("run", write_config(tmp_path), "--out", tmp_path / "out")
    log_path = wait_for_log(tmp_path / "out", rows=1000)
    process.send_signal(signum)
    _, stderr = process.communicate(timeout=60)
    assert process.returncode == code, stderr
    assert f"terminated by {name}" in stderr and "Traceback" not in stderr and len(_error_lines(stderr)) == 1
    manifest = strict_json(log_path.parent / "manifest.json")
    assert manifest["status"] == "terminated" and manifest["ending"]["signal"] == name
    log = pd.read_csv(log_path)
    assert 1000 < len(log) == manifest["ticks_logged"] < manifest["ticks_planned"]
    assert not log.isna().any().any()
    assert not (log_path.parent / "metrics.json").exists()  # nothing presented as a result


def test_sigterm_ends_a_compare_with_the_completed_runs_named_and_no_summary(tmp_path):
    short = {**LONG_SINE, "name": "short", "duration_s": 2}
    config = tmp_path / "config.yaml"
    config.write_text(yaml.safe_dump({"references": [short, LONG_SINE]}))
    process = start("compare", config, "-t", "short", "-t", "long", "-m", "pid", "--out", tmp_path / "out")
    compare_dir = None
    deadline = time.monotonic() + 120
    while compare_dir is None and time.monotonic() < deadline:
        logs = list((tmp_path / "out").glob("*/long_pid/log.csv"))
        if logs and logs[0].stat().st_size > 100_000:
            compare_dir = logs[0].parent.parent
        time.sleep(0.05)
    process.send_signal(signal.SIGTERM)
    _, stderr = process.communicate(timeout=60)
    assert process.returncode == 143 and "terminated by SIGTERM" in stderr, stderr
    manifest = strict_json(compare_dir / "manifest.json")
    assert manifest["status"] == "terminated" and manifest["completed_runs"] == ["short_pid"]
    assert strict_json(compare_dir / "short_pid" / "manifest.json")["status"] == "completed"
    assert strict_json(compare_dir / "long_pid" / "manifest.json")["status"] == "terminated"
    assert not any((compare_dir / name).exists() for name in ("summary.csv", "summary.md", "summary.tex"))


def test_a_signal_ends_identify_keeping_the_log(tmp_path):
    """SIGTERM for all signals: a signal's code and name are the run's test above (and the rig run's)."""
    signum, code, name = SIGNALS[0]
    config = write_config(tmp_path, identify={"rate_kpa_s": 0.5})  # a long major loop
    process = start("identify", config, "--out", tmp_path)
    log_path = wait_for_log(tmp_path, rows=1000)
    process.send_signal(signum)
    _, stderr = process.communicate(timeout=60)
    assert process.returncode == code and f"terminated by {name}" in stderr and "Traceback" not in stderr, stderr
    manifest = strict_json(log_path.parent / "manifest.json")
    assert manifest["status"] == "terminated" and manifest["ending"]["signal"] == name
    log = pd.read_csv(log_path)
    assert len(log) == manifest["ticks_logged"] > 1000 and not log.isna().any().any()
    assert not (log_path.parent / "fit.json").exists()


def test_sigterm_ends_a_sweep_as_terminated(tmp_path):
    process = start("sweep", write_config(tmp_path), "--set", "seed=1,2", "-m", "pid", "--jobs", "1",
                    "--out", tmp_path / "out")  # fmt: skip
    deadline = time.monotonic() + 120
    while not list((tmp_path / "out").glob("*/manifest.json")) and time.monotonic() < deadline:
        time.sleep(0.05)
    time.sleep(1.0)
    process.send_signal(signal.SIGTERM)
    _, stderr = process.communicate(timeout=120)
    assert process.returncode == 143 and "terminated by SIGTERM" in stderr and "Traceback" not in stderr, stderr
    sweep_dir = only_dir(tmp_path / "out")
    assert strict_json(sweep_dir / "manifest.json")["status"] == "terminated"
    assert (sweep_dir / "partial_summary.csv").exists() and not (sweep_dir / "summary.csv").exists()


def test_ctrl_c_while_starting_up_is_quiet(tmp_path):
    """A signal during the imports (before any command runs) exits with its code and no traceback."""
    for signum, code in ((signal.SIGINT, 130), (signal.SIGTERM, 143)):
        process = start("--help")
        # Wait until the package's entry point catches SIGTERM (it then imports the commands), not
        # merely until the interpreter runs: a signal before that is the interpreter's own business.
        while process.poll() is None and not catches_sigterm(process.pid):
            time.sleep(0.001)
        process.send_signal(signum)
        _, stderr = process.communicate(timeout=60)
        if process.returncode == 0:  # it had imported everything already: nothing to test this time
            continue
        assert process.returncode == code and "Traceback" not in stderr, stderr


def catches_sigterm(pid: int) -> bool:
    try:
        status = open(f"/proc/{pid}/status").read()
    except OSError:
        return False
    caught = int(next(line.split()[1] for line in status.splitlines() if line.startswith("SigCgt:")), 16)
    return bool(caught & (1 << (signal.SIGTERM - 1)))


def test_stop_flag_raises_the_first_signal_at_the_safe_point():
    from pneubend_cli.core.stop_signals import StopFlag, Terminated

    with StopFlag() as flag:
        os.kill(os.getpid(), signal.SIGHUP)
        os.kill(os.getpid(), signal.SIGINT)
        assert flag.requested  # only noted: nothing raised mid-work
        with pytest.raises(Terminated) as raised:
            flag.check()
    assert raised.value.signum == signal.SIGHUP and not isinstance(raised.value, Exception)


# --- divergence ----------------------------------------------------------------------------------------------


def test_a_diverging_twin_stops_at_the_chunk_and_exits_4(tmp_path):
    config = write_config(tmp_path)
    done = pneubend("run", config, "--set", "plant.mechanics.natural_frequency_hz=900", "--out", tmp_path / "out")
    assert done.returncode == 4, done.stderr
    assert "diverged: at tick" in done.stderr and "Traceback" not in done.stderr and "RMSE" not in done.stdout
    run_dir = only_dir(tmp_path / "out")
    manifest = strict_json(run_dir / "manifest.json")
    ending = manifest["ending"]
    assert manifest["status"] == "diverged" and ending["quantity"] in pd.read_csv(run_dir / "log.csv", nrows=0)
    log = pd.read_csv(run_dir / "log.csv")
    # The log holds every tick before the first bad one, all of them within bounds.
    assert len(log) == ending["tick"] == manifest["ticks_logged"] < manifest["ticks_planned"]
    assert ending["time_s"] == pytest.approx(ending["tick"] * 0.002)
    assert np.isfinite(log.to_numpy()).all() and log.filter(like="_deg").abs().max().max() <= DIVERGED_ABS_DEG
    assert not (run_dir / "metrics.json").exists()


@pytest.mark.parametrize(
    "column, value",
    [("angle_deg", np.nan), ("pressure_kpa", np.inf), ("valve_v", -np.inf), ("err_deg", 1.5 * DIVERGED_ABS_DEG),
     ("dp_fb_kpa", -1.5 * DIVERGED_ABS_KPA)],
)  # fmt: skip
def test_divergence_is_the_first_bad_value_of_any_kind(column, value):
    from pneubend_cli.core.log_schema import LOG_COLUMNS

    bad_tick, chunk = 2345, 1000
    delivered, vented = [], []

    def run_chunk(buffer, start, stop):
        buffer[: stop - start] = 1.0
        buffer[: stop - start, 0] = np.arange(start, stop) * 0.002
        if start <= bad_tick < stop:
            buffer[bad_tick - start, LOG_COLUMNS.index(column)] = value
            buffer[bad_tick - start + 1 :, 1] = np.nan  # what follows the first bad tick does not matter

    with pytest.raises(Diverged) as raised:
        run_in_chunks(5000, LOG_COLUMNS, run_chunk, lambda rows, a, b: delivered.append((a, b)), chunk,
                      lambda: vented.append(True))  # fmt: skip
    error = raised.value
    assert (error.tick, error.quantity) == (bad_tick, column) and error.time_s == pytest.approx(bad_tick * 0.002)
    assert delivered == [(0, 1000), (1000, 2000), (2000, bad_tick)] and vented == [True]


def test_in_bounds_values_are_not_divergence():
    from pneubend_cli.core.log_schema import LOG_COLUMNS

    def run_chunk(buffer, start, stop):
        buffer[: stop - start] = 0.99 * DIVERGED_ABS_DEG  # deg columns just inside; rates have no bound
        buffer[: stop - start, LOG_COLUMNS.index("thd2_deg_s2")] = 1e12

    log = run_in_chunks(3000, LOG_COLUMNS, run_chunk, lambda *_: None, 1000, lambda: None)
    assert log.shape == (3000, len(LOG_COLUMNS))


@pytest.mark.parametrize(
    "path, value", [("controller.outer.kp_kpa_per_deg", ".inf"), ("plant.valve.spool_time_constant_s", ".nan"),
                    ("references.0.duration_s", "-.inf")],
)  # fmt: skip
def test_every_config_float_must_be_finite(tmp_path, path, value):
    data = {"references": [dict(LONG_SINE)]}
    node, *_ = path.split(".")
    text = yaml.safe_dump(data)
    config = tmp_path / "config.yaml"
    if node == "references":
        config.write_text(text.replace("duration_s: 3600", f"duration_s: {value}"))
    else:
        section, group, key = path.split(".")
        config.write_text(text + f"{section}:\n  {group}:\n    {key}: {value}\n")
    with pytest.raises(InputError, match=rf"config.yaml:\d+: {re.escape(path)}: .*finite"):
        load_config(config)


# --- strict JSON and undefined metrics -----------------------------------------------------------------------


def test_json_is_strict_and_a_non_finite_figure_becomes_null_with_a_reason(tmp_path):
    path = tmp_path / "m.json"
    write_json(path, {"a": 1.5, "b": float("nan"), "nested": {"c": [1.0, float("inf")]}})
    data = strict_json(path)
    assert data["a"] == 1.5 and data["b"] is None and data["nested"]["c"] == [1.0, None]
    assert data["undefined"] == {"b": "not finite (nan)", "nested.c[1]": "not finite (inf)"}


def test_a_manifest_with_no_room_for_its_temporary_copy_is_rewritten_in_place(tmp_path, monkeypatch):
    """A full disk refuses the temporary file: the final manifest still replaces "running", and no .tmp stays."""
    import errno
    from pathlib import Path

    path = tmp_path / "manifest.json"
    write_json(path, {"status": "running", "note": "x" * 100})
    real_write_text = Path.write_text

    def full_disk(self, *args, **kwargs):
        if self.suffix == ".tmp":
            real_write_text(self, "{")  # part of it got out before the disk filled
            raise OSError(errno.ENOSPC, "No space left on device")
        return real_write_text(self, *args, **kwargs)

    monkeypatch.setattr(Path, "write_text", full_disk)
    write_json(path, {"status": "failed"})
    assert strict_json(path) == {"status": "failed"} and not list(tmp_path.glob("*.tmp"))


def test_a_zero_reference_has_an_undefined_abs_ave_stated_not_nan(tmp_path):
    zero = {"name": "zero", "kind": "sine", "duration_s": 2, "offset_deg": 0, "amplitude_deg": 0, "frequency_hz": 1}
    config = tmp_path / "config.yaml"
    config.write_text(yaml.safe_dump({"references": [zero]}))
    done = pneubend("compare", config, "-m", "pid", "-m", "ff_static", "--out", tmp_path / "out")
    assert done.returncode == 0, done.stderr
    assert "warning: e_abs_ave_pct is undefined (mean |theta_d| is 0)" in done.stderr
    assert "nan" not in done.stdout.lower() and "undefined" in done.stdout
    compare_dir = only_dir(tmp_path / "out")
    metrics = strict_json(compare_dir / "zero_pid" / "metrics.json")
    assert metrics["e_abs_ave_pct"] is None and metrics["undefined"] == {"e_abs_ave_pct": "mean |theta_d| is 0"}
    assert metrics["rmse_deg"] > 0
    assert "undefined" in (compare_dir / "summary.md").read_text()
    assert pd.read_csv(compare_dir / "summary.csv")["e_abs_ave_pct"].isna().all()


# --- sizes ---------------------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "command, sections, words",
    [
        ("run", {"references": [{**LONG_SINE, "duration_s": 1e12}]}, "5e+14 ticks, more than the limit"),
        ("run", {"controller": {"sample_rate_hz": 1e9}}, "3.6e+12 ticks, more than the limit"),
        ("references", {"references": [{**LONG_SINE, "duration_s": 1e9}]}, "5e+11 ticks, more than the limit"),
        ("identify", {"identify": {"rate_kpa_s": 1e-9}}, "identify: the major loop"),
        ("identify", {"identify": {"reversal_curves": {"rates_kpa_s": [10.0, 1e-7]}}}, "reversal curves at 1e-07"),
    ],
)
def test_a_run_too_large_is_refused_quickly_with_the_figure_and_the_limit(tmp_path, command, sections, words):
    config = tmp_path / "config.yaml"
    config.write_text(yaml.safe_dump({"references": [LONG_SINE], **sections}))
    started = time.monotonic()
    done = pneubend(command, config, "--out", tmp_path / "out")
    assert done.returncode == 2, done.stderr
    assert words in done.stderr and f"{MAX_RUN_TICKS:,}" in done.stderr
    assert time.monotonic() - started < 30 and not (tmp_path / "out").exists()


@pytest.mark.parametrize(
    "section, words",
    [({"rate_kpa_s": 1e300}, "identify.rate_kpa_s=1e+300 kPa/s ramps to max_pressure_kpa=200 in 1e-295 ticks"),
     ({"max_pressure_kpa": 0.5}, "identify.rate_kpa_s=10 kPa/s ramps to max_pressure_kpa=0.5 in 25 ticks"),
     ({"reversal_curves": {"rates_kpa_s": [10.0, 1e5]}}, "identify.reversal_curves.rates_kpa_s=100000 kPa/s ramps")],
)  # fmt: skip
def test_an_identification_too_coarse_to_fit_is_refused_before_it_runs(tmp_path, section, words):
    """A ramp of fewer than 50 ticks leaves too few points per branch: refused, not reported as completed."""
    config = tmp_path / "config.yaml"
    config.write_text(yaml.safe_dump({"references": [LONG_SINE], "identify": section}))
    with pytest.raises(InputError, match=re.escape(words)):
        planned_identify_ticks(load_config(config))


def test_a_csv_reaching_1e300_s_is_refused(tmp_path):
    csv = tmp_path / "far.csv"
    csv.write_text("t_s,angle_deg\n0,10\n1e300,20\n")
    done = pneubend("run", PAPER_CONFIG, "-t", csv, "--out", tmp_path / "out")
    assert done.returncode == 2, done.stderr
    assert "far.csv" in done.stderr and "1e+300 s" in done.stderr and f"{MAX_RUN_TICKS:,}" in done.stderr
    assert not (tmp_path / "out").exists()


def test_a_log_the_disk_cannot_hold_is_refused(tmp_path, monkeypatch):
    import shutil

    from pneubend_cli.core.errors import InputError
    from pneubend_cli.core.sizes import check_log_fits

    monkeypatch.setattr(shutil, "disk_usage", lambda path: shutil._ntuple_diskusage(10**9, 10**9 - 200 * 2**20,
                                                                                      200 * 2**20))  # fmt: skip
    check_log_fits(100_000, 16, tmp_path / "new" / "dir", "run")  # 40 MB of 200 MiB free: fine
    with pytest.raises(InputError, match=r"run: its log needs up to 1.86 GiB .* has 200 MiB free"):
        check_log_fits(5_000_000, 16, tmp_path / "new" / "dir", "run")


# --- failures ------------------------------------------------------------------------------------------------


def test_a_write_failure_mid_run_is_failed_with_the_log_kept_and_the_traceback_saved(tmp_path):
    """A file-size limit of the OS (as a full disk would) stops log.csv part way."""
    limit = 2_000_000

    def limit_file_size():
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # writes past the limit fail with EFBIG instead
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))

    process = start("run", write_config(tmp_path), "--out", tmp_path / "out", preexec_fn=limit_file_size)
    _, stderr = process.communicate(timeout=120)
    assert process.returncode == 1, stderr
    assert "failed: OSError" in stderr and "Traceback" not in stderr and len(_error_lines(stderr)) == 1
    run_dir = only_dir(tmp_path / "out")
    assert f"traceback saved in {run_dir / 'traceback.txt'}" in stderr
    assert "Traceback (most recent call last)" in (run_dir / "traceback.txt").read_text()
    manifest = strict_json(run_dir / "manifest.json")
    assert manifest["status"] == "failed" and manifest["traceback_file"] == "traceback.txt"
    log = pd.read_csv(run_dir / "log.csv")
    assert len(log) == manifest["ticks_logged"] > 0 and not log.isna().any().any()
    assert not list(run_dir.glob("*.tmp")) and not (run_dir / "metrics.json").exists()


def test_importing_the_library_leaves_the_matplotlib_backend_alone():
    code = "import pneubend_cli.experiment.run, pneubend_cli.plots, matplotlib; print(matplotlib.get_backend())"
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          env={**os.environ, "MPLBACKEND": "svg"}, cwd=ROOT)  # fmt: skip
    assert done.returncode == 0 and done.stdout.strip() == "svg", done.stderr


def _error_lines(stderr: str) -> list[str]:
    """The lines of stderr but the notice of a compilation (a cold cache compiles once)."""
    return [line for line in stderr.strip().splitlines() if not line.startswith(COMPILE_NOTICE)]
