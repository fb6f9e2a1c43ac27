"""Logs from elsewhere: `pb.load_log` and `pneubend import-log` score them with pneubend's metric definitions,
in pneubend's units, and refuse what cannot be read unambiguously."""

import json

import numpy as np
import pandas as pd
import pytest

import pneubend_cli as pb

from conftest import only_dir, pneubend

RATE_HZ = 200.0


def external_log(rows: int = 2000, offset_rad: float = 0.0) -> tuple[pd.DataFrame, np.ndarray, np.ndarray]:
    """A log as another loop writes it (ms, rad, bar), and its reference and angle in deg."""
    t_s = np.arange(rows) / RATE_HZ
    reference_deg = 30.0 - 20.0 * np.cos(2 * np.pi * 0.2 * t_s)
    angle_deg = reference_deg - 0.8 * np.sin(2 * np.pi * 0.4 * t_s) - 0.1 + np.rad2deg(offset_rad)
    data = pd.DataFrame(
        {
            "stamp_ms": 1.7e12 + t_s * 1e3,  # a wall-clock stamp: pneubend's time starts at 0
            "theta_d": np.deg2rad(reference_deg),
            "theta (rad)": np.deg2rad(angle_deg),
            "p_bar": 0.01 + reference_deg * 0.025,
        }
    )
    return data, reference_deg, angle_deg


COLUMNS = "t=stamp_ms,reference=theta_d[rad],angle=theta (rad),pressure=p_bar"


def test_load_log_converts_units_and_scores_with_the_run_definitions():
    data, reference_deg, angle_deg = external_log()
    run = pb.load_log(data, COLUMNS, label="ros2")
    error = reference_deg - angle_deg
    # The epoch stamp in ms holds its float64 resolution, 2.4e-4 ms, at each end of a 10 s span: 1e-7 covers it.
    assert run.sample_rate_hz == pytest.approx(RATE_HZ, rel=1e-7)
    assert run.log["t_s"].iloc[0] == 0.0
    assert run.log["pressure_kpa"].to_numpy() == pytest.approx(1.0 + reference_deg * 2.5, rel=1e-12)
    m = run.metrics
    assert m.rmse_deg == pytest.approx(np.sqrt(np.mean(error**2)), rel=1e-9)
    assert m.e_max_deg == pytest.approx(error.max(), rel=1e-9) and m.e_min_deg == pytest.approx(error.min(), rel=1e-9)
    assert m.var_deg2 == pytest.approx(np.var(error), rel=1e-9)
    assert m.e_abs_ave_pct == pytest.approx(np.mean(np.abs(error)) / np.mean(np.abs(reference_deg)) * 100, rel=1e-9)
    by_mapping = pb.load_log(data, {"t": "stamp_ms", "reference": "theta_d[rad]", "angle": "theta (rad)",
                                    "pressure": "p_bar"})  # fmt: skip
    assert by_mapping.metrics == m


def test_a_unit_that_is_neither_given_nor_in_the_name_is_refused():
    data, _, _ = external_log(50)
    with pytest.raises(pb.InputError, match=r"--columns reference=theta_d: no unit"):
        pb.load_log(data, COLUMNS.replace("theta_d[rad]", "theta_d"))


def test_import_log_writes_runs_a_summary_and_a_report_and_report_rebuilds_it(tmp_path):
    paths = []
    for name, offset in (("first", 0.0), ("second", 0.01)):
        data, _, _ = external_log(offset_rad=offset)
        paths.append(tmp_path / f"{name}.csv")
        data.to_csv(paths[-1], index=False)
    out = tmp_path / "out"
    done = pneubend("import-log", *paths, "--columns", COLUMNS, "--out", out)
    assert done.returncode == 0, done.stderr
    directory = only_dir(out)
    summary = pd.read_csv(directory / "summary.csv")
    assert list(summary["label"]) == ["first", "second"]
    expected = pb.load_log(pd.read_csv(paths[0]), COLUMNS).metrics
    assert summary["rmse_deg"].iloc[0] == pytest.approx(expected.rmse_deg, rel=1e-12)
    assert summary["rmse_deg"].iloc[1] > summary["rmse_deg"].iloc[0]  # 0.57 deg more error throughout
    metrics = json.loads((directory / "second" / "metrics.json").read_text())
    assert metrics["rmse_deg"] == pytest.approx(summary["rmse_deg"].iloc[1], rel=1e-12)
    manifest = json.loads((directory / "manifest.json").read_text())
    assert manifest["kind"] == "imported" and manifest["sources"][0]["columns"]["angle"]["unit"] == "rad"
    assert (directory / "report.html").stat().st_size > 0 and (directory / "first" / "tracking.png").exists()
    (directory / "report.html").unlink()
    rebuilt = pneubend("report", directory)
    assert rebuilt.returncode == 0 and (directory / "report.html").exists()


def test_irregular_sampling_is_refused_at_its_line_and_nothing_written(tmp_path):
    data, _, _ = external_log(100)
    data.loc[40:, "stamp_ms"] += 3.0  # one interval of 8 ms among 5 ms ones: a dropped sample's worth
    path = tmp_path / "gappy.csv"
    data.to_csv(path, index=False)
    out = tmp_path / "out"
    done = pneubend("import-log", path, "--columns", COLUMNS, "--out", out)
    assert done.returncode == 2
    assert "gappy.csv:42:" in done.stderr  # row 40 of the data is line 42 of the file (after the header)
    assert not out.exists()


def test_a_missing_column_is_refused_by_name(tmp_path):
    data, _, _ = external_log(10)
    path = tmp_path / "log.csv"
    data.to_csv(path, index=False)
    done = pneubend("import-log", path, "--columns", COLUMNS.replace("p_bar", "p_kpa"), "--out", tmp_path / "out")
    assert done.returncode == 2 and "pressure=p_kpa" in done.stderr
    assert not (tmp_path / "out").exists()
