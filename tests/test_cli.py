"""The command line as a user meets it: real processes, real files, exit codes, no tracebacks."""

import json
import signal
import subprocess
import sys

import numpy as np
import pandas as pd
import pytest
import yaml

from pneubend_cli.core.log_schema import LOG_COLUMNS

from conftest import PAPER_CONFIG, ROOT, only_dir, pneubend, wait_for_log

SUMMARY_COLUMNS = "reference,method,e_max_deg,e_min_deg,e_abs_ave_pct,rmse_deg,var_deg2"


def test_run_writes_a_complete_run_directory(tmp_path):
    done = pneubend("run", PAPER_CONFIG, "--method", "pid", "--trajectory", "short_30s", "--out", tmp_path)
    assert done.returncode == 0, done.stderr
    run_dir = only_dir(tmp_path)
    assert {"config.yaml", "manifest.json", "log.csv", "metrics.json", "tracking.png", "pressure.png", "gains.png"} <= {
        p.name for p in run_dir.iterdir()
    }
    log = pd.read_csv(run_dir / "log.csv")
    assert tuple(log.columns[: len(LOG_COLUMNS)]) == LOG_COLUMNS
    assert list(log.columns[len(LOG_COLUMNS) :]) == ["angle_true_deg", "pressure_true_kpa"]
    assert len(log) == 15001 and log["t_s"].iloc[-1] == pytest.approx(30.0)
    manifest = json.loads((run_dir / "manifest.json").read_text())
    assert manifest["status"] == "completed" and manifest["method"] == "pid" and manifest["backend"] == "sim"
    assert manifest["simulated_time_s"] == pytest.approx(30.002)
    assert manifest["realtime_factor"] > 1 and manifest["wall_time_s"] > 0
    assert {"version", "git_revision", "git_dirty", "seed", "python", "platform", "started_at"} <= manifest.keys()
    metrics = json.loads((run_dir / "metrics.json").read_text())
    error = log["ref_deg"] - log["angle_deg"]
    assert metrics["rmse_deg"] == pytest.approx(np.sqrt(np.mean(error**2)), rel=1e-4)
    assert "mean(|theta_d|)" in metrics["e_abs_ave_definition"]
    assert "PID on short_30s: RMSE" in done.stdout


def test_resolved_config_reproduces_the_run(tmp_path):
    first = pneubend("run", PAPER_CONFIG, "-m", "two_dof", "--seed", "4", "--out", tmp_path / "a")
    assert first.returncode == 0, first.stderr
    run_dir = only_dir(tmp_path / "a")
    resolved = yaml.safe_load((run_dir / "config.yaml").read_text())
    assert resolved["seed"] == 4 and resolved["controller"]["method"] == "two_dof"
    assert resolved["controller"]["tuner"]["feedback"]["lambda"] == 0.2
    again = pneubend("run", run_dir / "config.yaml", "--out", tmp_path / "b")
    assert again.returncode == 0, again.stderr
    a = json.loads((run_dir / "metrics.json").read_text())
    b = json.loads((only_dir(tmp_path / "b") / "metrics.json").read_text())
    assert a == b


def test_run_never_overwrites(tmp_path):
    for _ in range(2):
        assert pneubend("run", PAPER_CONFIG, "-m", "pid", "--out", tmp_path).returncode == 0
    assert len([p for p in tmp_path.iterdir() if p.is_dir()]) == 2


def test_compare_writes_summary_tables_and_prints_paper_values(tmp_path):
    done = pneubend("compare", PAPER_CONFIG, "-t", "short_30s", "-m", "pid", "-m", "two_dof", "--out", tmp_path)
    assert done.returncode == 0, done.stderr
    compare_dir = only_dir(tmp_path)
    assert (compare_dir / "summary.csv").read_text().splitlines()[0] == SUMMARY_COLUMNS
    summary = pd.read_csv(compare_dir / "summary.csv")
    assert list(summary["method"]) == ["pid", "two_dof"]
    for row in summary.itertuples():
        metrics = json.loads((compare_dir / f"short_30s_{row.method}" / "metrics.json").read_text())
        assert metrics["rmse_deg"] == pytest.approx(row.rmse_deg)
    assert r"\toprule" in (compare_dir / "summary.tex").read_text()
    assert "paper (hardware)" in (compare_dir / "summary.md").read_text()
    assert "paper (hardware)" in done.stdout and "2.59" in done.stdout  # Table III, PID RMSE
    assert (compare_dir / "tracking_short_30s.png").is_file()


def test_user_csv_reference(tmp_path):
    csv = tmp_path / "mine.csv"
    t = np.arange(0, 5.0001, 0.01)
    csv.write_text("t_s,angle_deg\n" + "".join(f"{x:.2f},{20 + 10 * np.sin(x):.4f}\n" for x in t))
    done = pneubend("run", PAPER_CONFIG, "-t", csv, "-m", "ff_static", "--out", tmp_path / "out")
    assert done.returncode == 0, done.stderr
    log = pd.read_csv(only_dir(tmp_path / "out") / "log.csv")
    assert len(log) == 2501  # resampled from 100 Hz to 500 Hz


@pytest.mark.parametrize(
    "args, message",
    [
        (["run", "missing.yaml"], "missing.yaml: config file not found"),
        (
            ["run", PAPER_CONFIG, "--set", "controller.outer.kp_kpa_per_deg=-2"],
            "controller.outer.kp_kpa_per_deg: Input should be greater than 0",
        ),
        (
            ["run", PAPER_CONFIG, "--set", "plant.valve.spool_lag=3"],
            "plant.valve.spool_lag: Extra inputs are not permitted",
        ),
        (["run", PAPER_CONFIG, "-t", "medium"], "unknown reference 'medium'"),
        (
            ["run", PAPER_CONFIG, "--backend", "daq", "--set", "daq.library_path=/nonexistent/libcaio.so"],
            "daq.library_path: cannot load '/nonexistent/libcaio.so'",
        ),
        (["run", PAPER_CONFIG, "--set", "daq.input.angle.channel=1"], "angle and pressure are both on channel 1"),
    ],
)
def test_bad_input_exits_2_with_a_precise_message_and_no_traceback(tmp_path, args, message):
    done = pneubend(*args, "--out", tmp_path)
    assert done.returncode == 2
    assert message in done.stderr
    assert "Traceback" not in done.stderr + done.stdout
    assert not any(tmp_path.iterdir())  # nothing half-made


def test_bad_csv_row_is_named(tmp_path):
    csv = tmp_path / "bad.csv"
    csv.write_text("t_s,angle_deg\n0,1\n0.002,2\n0.002,3\n")
    done = pneubend("run", PAPER_CONFIG, "-t", csv, "--out", tmp_path)
    assert done.returncode == 2
    assert "bad.csv:4: t_s=0.002 is not after the previous 0.002" in done.stderr


def test_ctrl_c_keeps_a_readable_log_and_says_interrupted(tmp_path):
    config = tmp_path / "long.yaml"
    config.write_text(
        PAPER_CONFIG.read_text().split("references:")[0]
        + "references:\n  - {name: hour, kind: sine, duration_s: 3600, frequency_hz: 0.3}\n"
    )
    process = subprocess.Popen(
        [sys.executable, "-m", "pneubend_cli", "run", str(config), "--out", str(tmp_path / "out")],
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    log_path = wait_for_log(tmp_path / "out", rows=1000)
    process.send_signal(signal.SIGINT)
    _, stderr = process.communicate(timeout=60)
    assert process.returncode == 130
    assert "interrupted" in stderr and "Traceback" not in stderr
    manifest = json.loads((log_path.parent / "manifest.json").read_text())
    assert manifest["status"] == "interrupted"
    log = pd.read_csv(log_path)
    assert len(log) == manifest["ticks_logged"] > 0
    assert len(log) < manifest["ticks_planned"]
    assert not log.isna().any().any()
    assert np.allclose(np.diff(log["t_s"]), 0.002)
