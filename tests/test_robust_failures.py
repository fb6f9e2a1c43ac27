"""A robust study where every plant diverges, or where one method always does, ends as a recorded result: every
failure counted, medians undefined with the reason, wins split or given to the methods that ran."""

import json

import numpy as np
import pandas as pd
import pytest

from pneubend_cli.analysis.robustness import markdown_summary, summary_table, undefined_medians, win_rates

from conftest import only_dir, pneubend


def _samples(fails, rmse, samples=4, methods=("pid", "two_dof")) -> pd.DataFrame:
    rows = []
    for sample in range(samples):
        for method in methods:
            failed = fails(sample, method)
            value = np.nan if failed else rmse(sample, method)
            rows.append({"sample": sample, "reference": "r", "method": method,
                         "status": "diverged" if failed else "completed", "rmse_deg": value, "var_deg2": value,
                         "max_abs_e_deg": value})  # fmt: skip
    return pd.DataFrame(rows)


def test_every_run_diverged_counts_every_failure_and_splits_the_wins():
    frame = _samples(lambda s, m: True, lambda s, m: 0.0)
    summary = summary_table(frame).set_index("method")
    assert summary["failed"].tolist() == [4, 4] and summary["samples"].tolist() == [4, 4]
    assert summary["rmse_deg_median"].isna().all()
    assert summary["win_rate"].tolist() == [0.5, 0.5] and summary["tied"].tolist() == [4, 4]
    reasons = undefined_medians(summary.reset_index())
    assert reasons["r/pid/rmse_deg"] == "4 of 4 values failed; a median needs fewer than half"
    assert "undefined (4/4 failed)" in markdown_summary(summary.reset_index(), {})


def test_a_method_that_always_diverges_loses_every_sample_and_the_other_keeps_its_median():
    frame = _samples(lambda s, m: m == "pid", lambda s, m: [1.0, 2.0, 4.0, 8.0][s])
    summary = summary_table(frame).set_index("method")
    assert summary.loc["pid", "failed"] == 4 and summary.loc["two_dof", "failed"] == 0
    assert np.isnan(summary.loc["pid", "rmse_deg_median"])
    assert summary.loc["two_dof", "rmse_deg_median"] == pytest.approx(3.0)  # median of 1, 2, 4, 8
    wins = win_rates(frame)["win_rate"]
    assert wins[("r", "two_dof")] == 1.0 and wins[("r", "pid")] == 0.0
    assert summary.loc["two_dof", "rmse_ratio_to_pid_median"] == 0.0  # only the baseline failed: 0 each sample


def test_a_robust_study_where_every_plant_diverges_completes_with_every_failure_counted(tmp_path):
    config = tmp_path / "short.yaml"
    config.write_text("seed: 3\nreferences:\n  - {name: s4, kind: sine, duration_s: 4.0, frequency_hz: 0.5}\n")
    # Past some 800 Hz the twin's mechanics integrate unstably: every plant diverges, whatever the method.
    done = pneubend(
        "robust", config, "--samples", "2", "-m", "pid", "-m", "two_dof", "--jobs", "1",
        "--vary", "plant.mechanics.natural_frequency_hz=uniform(1400,1500)",
        "--set", "plant.mechanics.damping_ratio=0.7",
        "--out", tmp_path / "out",
    )  # fmt: skip
    assert done.returncode == 0 and "Traceback" not in done.stderr, done.stderr
    study = only_dir(tmp_path / "out")
    manifest = json.loads((study / "manifest.json").read_text())
    assert manifest["status"] == "completed" and manifest["diverged_runs"] == {"pid": 2, "two_dof": 2}
    summary = pd.read_csv(study / "summary.csv")
    assert summary["failed"].tolist() == [2, 2] and summary["rmse_deg_median"].isna().all()
    assert (study / "report.html").is_file()
