"""The sweep: grid parsing and validation, parallel results equal to single runs, outputs."""

import json
import subprocess
import sys

import pandas as pd
import pytest

from pneubend_cli.config.controller import Method
from pneubend_cli.errors import InputError
from pneubend_cli.experiment.sweep import SweepAxis, parse_axis, run_tasks, sweep_tasks

from conftest import PAPER_CONFIG, ROOT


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
        "plant.mechanics.damping_ratio", "trajectory", "method",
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


def test_sweep_bad_value_exits_2_before_making_a_directory(tmp_path):
    done = subprocess.run(
        [sys.executable, "-m", "pneubend_cli", "sweep", str(PAPER_CONFIG), "--set", "plant.valve.overlap_v=0.1,-3",
         "--out", str(tmp_path)],
        cwd=ROOT, capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert done.returncode == 2
    assert "sweep point plant.valve.overlap_v=-3" in done.stderr and "Traceback" not in done.stderr
    assert not any(tmp_path.iterdir())
