"""The command line as a user meets it: real files, exit codes, no tracebacks; Ctrl-C sent to a real process."""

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


@pytest.fixture
def short_config(tmp_path):
    """The paper's config with one 2 s reference: what the tests of a run's files need, in little time."""
    config = tmp_path / "short.yaml"
    config.write_text(
        PAPER_CONFIG.read_text().split("references:")[0]
        + "references:\n  - {name: sine_2s, kind: sine, duration_s: 2, frequency_hz: 0.5}\n"
    )
    return config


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


def test_resolved_config_reproduces_the_run(tmp_path, short_config):
    first = pneubend("run", short_config, "-m", "two_dof", "--seed", "4", "--out", tmp_path / "a")
    assert first.returncode == 0, first.stderr
    run_dir = only_dir(tmp_path / "a")
    resolved = yaml.safe_load((run_dir / "config.yaml").read_text())
    assert resolved["seed"] == 4 and resolved["controller"]["method"] == "two_dof"
    assert resolved["controller"]["tuner"]["feedback"]["lambda"] == 0.2
    again = pneubend("run", run_dir / "config.yaml", "--out", tmp_path / "b")
    assert again.returncode == 0, again.stderr
    a = json.loads((run_dir / "metrics.json").read_text())
    b = json.loads((only_dir(tmp_path / "b") / "metrics.json").read_text())
    assert a == b  # the same ticks on one machine: bit for bit


def test_run_never_overwrites(tmp_path, short_config):
    for _ in range(2):
        assert pneubend("run", short_config, "-m", "pid", "--out", tmp_path / "out").returncode == 0
    assert len([p for p in (tmp_path / "out").iterdir() if p.is_dir()]) == 2


def test_compare_writes_summary_tables_beside_the_papers(compare_dir):
    assert (compare_dir / "summary.csv").read_text().splitlines()[0] == SUMMARY_COLUMNS
    summary = pd.read_csv(compare_dir / "summary.csv")
    assert list(summary["method"]) == ["pid", "two_dof"] * 2
    for row in summary.itertuples():
        metrics = json.loads((compare_dir / f"{row.reference}_{row.method}" / "metrics.json").read_text())
        assert metrics["rmse_deg"] == pytest.approx(row.rmse_deg)
    assert r"\toprule" in (compare_dir / "summary.tex").read_text()
    assert "paper (hardware)" in (compare_dir / "summary.md").read_text()
    assert (compare_dir / "tracking_short_30s.png").is_file()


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
    assert process.returncode == 130, stderr
    manifest = json.loads((log_path.parent / "manifest.json").read_text())
    assert manifest["status"] == "interrupted"
    log = pd.read_csv(log_path)
    assert len(log) == manifest["ticks_logged"] > 0
    assert len(log) < manifest["ticks_planned"]
    assert not log.isna().any().any()
    assert np.allclose(np.diff(log["t_s"]), 0.002)
