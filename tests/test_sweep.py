"""The sweep: grid parsing and validation, parallel results equal to single runs, outputs."""

import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pandas as pd
import pytest
from typer.testing import CliRunner

from pneubend_cli.cli import app
from pneubend_cli.config.controller import Method
from pneubend_cli.core.errors import InputError
from pneubend_cli.experiment.sweep import SweepAxis, parse_axis, run_tasks, sweep_tasks

from conftest import PAPER_CONFIG, ROOT, only_dir


def test_axis_values_are_a_yaml_list():
    assert parse_axis("plant.mechanics.damping_ratio=0.6,0.8,1") == SweepAxis(
        "plant.mechanics.damping_ratio", (0.6, 0.8, 1)
    )
    assert parse_axis("plant.hysteresis.weights=[1,2],[3,4]").values == ([1, 2], [3, 4])
    assert parse_axis("controller.pseudo_differential.discretisation=tustin,backward_euler").values == (
        "tustin",
        "backward_euler",
    )
    with pytest.raises(InputError, match="expected PATH=V1,V2"):
        parse_axis("plant.mechanics.damping_ratio")


def test_every_point_is_validated_before_anything_runs():
    with pytest.raises(InputError, match=r"(?s)sweep point plant.mechanics.damping_ratio=-1.*greater than 0"):
        sweep_tasks(PAPER_CONFIG, [], [], [parse_axis("plant.mechanics.damping_ratio=0.5,-1")], [Method.PID], None, 0)
    with pytest.raises(InputError, match="swept twice"):
        axis = parse_axis("seed=1,2")
        sweep_tasks(PAPER_CONFIG, [], [], [axis, axis], [Method.PID], None, 0)


def test_grid_is_the_cartesian_product_of_points_references_and_methods():
    axes = [
        parse_axis("plant.mechanics.damping_ratio=0.6,0.8"),
        parse_axis("controller.outer.kp_kpa_per_deg=0.1,0.2,0.3"),
    ]
    _, tasks = sweep_tasks(PAPER_CONFIG, [], [], axes, [Method.PID, Method.TWO_DOF], None, 0)
    assert len(tasks) == 2 * 3 * 2 * 2
    assert {t.point for t in tasks} == {(d, k) for d in (0.6, 0.8) for k in (0.1, 0.2, 0.3)}


def test_a_sweep_reads_its_config_and_plant_fragment_once_for_all_its_points(tmp_path, monkeypatch):
    from pneubend_cli.config import yaml_files

    fragment = tmp_path / "plant.yaml"
    fragment.write_text("plant:\n  mechanics:\n    natural_frequency_hz: 4.0\n")
    reads = []
    real_read_text = yaml_files.read_text
    monkeypatch.setattr(yaml_files, "read_text", lambda path, *a: reads.append(path) or real_read_text(path, *a))
    axes = [parse_axis("plant.mechanics.damping_ratio=0.6,0.7,0.8,0.9")]
    _, tasks = sweep_tasks(PAPER_CONFIG, [], [fragment], axes, [Method.PID], ["short_30s"], 0)
    assert sorted(map(str, reads)) == sorted([str(PAPER_CONFIG), str(fragment)])
    assert {t.evaluation.plant.mechanics.natural_frequency_rad_s for t in tasks} == {2 * np.pi * 4.0}
    assert sorted(t.evaluation.plant.mechanics.damping_ratio for t in tasks) == [0.6, 0.7, 0.8, 0.9]


def test_parallel_results_equal_serial_results():
    axes = [parse_axis("plant.mechanics.damping_ratio=0.6,0.9")]
    _, tasks = sweep_tasks(PAPER_CONFIG, [], [], axes, [Method.PID, Method.FB_ADAPTIVE], ["short_30s"], 3)
    serial = dict(run_tasks(tasks, 1, lambda _n: None))
    parallel = dict(run_tasks(tasks, 2, lambda _n: None))
    assert serial == parallel


def test_sweep_command_writes_summary_and_matches_a_single_run(tmp_path):
    command = [sys.executable, "-m", "pneubend_cli"]
    done = subprocess.run(
        [*command, "sweep", str(PAPER_CONFIG), "--set", "plant.mechanics.damping_ratio=0.6,0.8",
         "-m", "pid", "-m", "two_dof", "-t", "short_30s", "--jobs", "2", "--out", str(tmp_path / "sweep")],
        cwd=ROOT, capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    (sweep_dir,) = (tmp_path / "sweep").iterdir()
    summary = pd.read_csv(sweep_dir / "summary.csv")
    assert list(summary.columns) == [
        "plant.mechanics.damping_ratio", "reference", "method",
        "e_max_deg", "e_min_deg", "e_abs_ave_pct", "rmse_deg", "var_deg2",
    ]  # fmt: skip
    assert len(summary) == 4
    assert (sweep_dir / "rmse_vs_plant_mechanics_damping_ratio.png").is_file()
    assert json.loads((sweep_dir / "manifest.json").read_text())["status"] == "completed"

    single = subprocess.run(
        [*command, "run", str(PAPER_CONFIG), "-m", "two_dof", "-t", "short_30s",
         "--set", "plant.mechanics.damping_ratio=0.6", "--out", str(tmp_path / "run")],
        cwd=ROOT, capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert single.returncode == 0, single.stderr
    (run_dir,) = (tmp_path / "run").iterdir()
    metrics = json.loads((run_dir / "metrics.json").read_text())
    row = summary[(summary["method"] == "two_dof") & (summary["plant.mechanics.damping_ratio"] == 0.6)].iloc[0]
    assert row["rmse_deg"] == pytest.approx(metrics["rmse_deg"], rel=1e-12)
    assert row["var_deg2"] == pytest.approx(metrics["var_deg2"], rel=1e-12)


def _in_own_group(args, tmp_path):
    return subprocess.Popen(
        [sys.executable, "-m", "pneubend_cli", "sweep", str(PAPER_CONFIG), *args, "--out", str(tmp_path)],
        cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True,
    )  # fmt: skip


def _group_is_empty(pgid):
    try:
        os.killpg(pgid, 0)
    except ProcessLookupError:
        return True
    return False


def test_a_diverged_point_is_listed_apart_and_the_sweep_goes_on(tmp_path):
    sweep = _in_own_group(
        ["--set", "plant.mechanics.natural_frequency_hz=4,900", "-m", "pid", "-t", "short_30s", "--jobs", "2",
         "--fix", "plant.mechanics.damping_ratio=0.7"],
        tmp_path,
    )  # fmt: skip
    out, err = sweep.communicate(timeout=300)
    assert sweep.returncode == 0, err
    assert _group_is_empty(sweep.pid)  # no worker outlives the sweep
    assert "sweep: 2 points x 1 references x 1 methods = 2 runs" in err
    assert "1 of 2 runs diverged" in out
    sweep_dir = only_dir(tmp_path)
    summary = pd.read_csv(sweep_dir / "summary.csv")
    assert summary["plant.mechanics.natural_frequency_hz"].tolist() == [4]
    assert np.isfinite(summary["rmse_deg"]).all()
    failed = pd.read_csv(sweep_dir / "failed.csv")
    assert failed[["plant.mechanics.natural_frequency_hz", "status", "quantity"]].values.tolist() == [
        [900, "diverged", "angle_deg"]
    ]
    manifest = json.loads((sweep_dir / "manifest.json").read_text())
    assert manifest["fixed"] == ["plant.mechanics.damping_ratio=0.7"] and manifest["diverged_runs"] == 1


def test_ctrl_c_leaves_no_process_behind_and_keeps_finished_runs(tmp_path):
    sweep = _in_own_group(
        ["--set", "plant.mechanics.damping_ratio=" + ",".join(f"{0.5 + k / 200:g}" for k in range(60)), "--jobs", "2"],
        tmp_path,
    )
    deadline = time.monotonic() + 120
    while not any(tmp_path.glob("*/manifest.json")) and time.monotonic() < deadline:
        time.sleep(0.1)
    time.sleep(1.0)
    os.killpg(sweep.pid, signal.SIGINT)
    _, err = sweep.communicate(timeout=120)
    assert sweep.returncode == 130, err
    assert _group_is_empty(sweep.pid)
    sweep_dir = only_dir(tmp_path)
    assert json.loads((sweep_dir / "manifest.json").read_text())["status"] == "interrupted"
    assert (sweep_dir / "partial_summary.csv").is_file() and not (sweep_dir / "summary.csv").exists()


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--jobs", "0"], "--jobs 0: expected 1.."),
        (["--jobs", "-1"], "--jobs -1: expected 1.."),
        (["--jobs", "100000"], "--jobs 100000: expected 1.."),
        (["--fix", "plant.mechanics.damping_ratio=0.5"], "is also swept by --set"),
        (["--set", "seed=" + ",".join(map(str, range(300)))], "6000 runs (more than 2000): pass --yes"),
        (["--set", "seed=" + ",".join(map(str, range(300))), "--set",
          "plant.valve.overlap_v=" + ",".join(str(0.1 + k / 1000) for k in range(40)), "--yes"],
         "240000 runs exceeds the limit of 100000"),
        (["--fix", "seed"], "override 'seed': expected PATH=VALUE"),
        (["--set", "seed=1,2,1"], "sweep point plant.mechanics.damping_ratio=0.6, seed=1:"),
        (["--set", "plant.valve.overlap_v=0.1,1e-1"], "overlap_v='1e-1': the same config as point"),
        (["--set", "seed=3,3.0"], "the same config as point"),
        (["--seed", "-3"], "--seed -3: seed"),
        (["--set", "plant.hysteresis.weights={a: 1, a: 2}"], "duplicate key"),
    ],
)  # fmt: skip
def test_bad_sweep_options_exit_2_before_anything_runs(tmp_path, args, message):
    grid = ["--set", "plant.mechanics.damping_ratio=0.6,0.8"]
    done = CliRunner().invoke(app, ["sweep", str(PAPER_CONFIG), *grid, *args, "--out", str(tmp_path)])
    assert done.exit_code == 2, done.stderr
    assert message in done.stderr
    assert not any(tmp_path.iterdir())
