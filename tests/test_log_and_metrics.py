"""log.csv holds exactly what the loop computed, at any run length; metrics accumulate exactly chunk by chunk."""

import numpy as np
import pandas as pd
import pytest
import yaml

from pneubend_cli.analysis.metrics import RunningMetrics, tracking_metrics
from pneubend_cli.backends.sim import SimBackend
from pneubend_cli.config.loading import load_config
from pneubend_cli.control.cascade import controller_params
from pneubend_cli.experiment.closed_loop import run_closed_loop
from pneubend_cli.experiment.logfile import CsvLog, tick_decimals
from pneubend_cli.references.resolve import build_reference

from conftest import ROOT, only_dir, pneubend

LONG = {"name": "long", "kind": "sine", "duration_s": 1100, "offset_deg": 25, "amplitude_deg": 15, "frequency_hz": 0.1}


def test_a_long_run_reads_back_exactly_what_the_loop_computed(tmp_path):
    """Past 1000 s every 2 ms tick is resolved, and every value round-trips float64."""
    config_path = tmp_path / "config.yaml"
    config_path.write_text(yaml.safe_dump({"references": [LONG], "controller": {"method": "two_dof"}}))
    done = pneubend("run", config_path, "--out", tmp_path / "out")
    assert done.returncode == 0, done.stderr
    run_dir = only_dir(tmp_path / "out")
    text = (run_dir / "log.csv").read_text()
    assert "\n1000.002," in text and "\n1099.998," in text  # fixed decimals, never 1000 nor 1000.0020000000001
    saved = pd.read_csv(run_dir / "log.csv")
    ticks = np.arange(len(saved))
    assert len(saved) == 550_001 and np.array_equal(saved["t_s"].to_numpy(), np.round(ticks * 0.002, 3))
    # The same run in memory: the file holds its values bit for bit.
    config = load_config(config_path)
    reference = build_reference(config.references[0], 0.002, 60.0, tmp_path).angle_deg
    log = run_closed_loop(SimBackend(config.plant, 0.002), controller_params(config.controller), reference, 0,
                          lambda *_: None)  # fmt: skip
    values = saved.drop(columns="t_s").to_numpy()
    np.testing.assert_array_equal(values, log[:, 1:])
    assert np.array_equal(saved["err_deg"], saved["ref_deg"] - saved["angle_deg"])


@pytest.mark.parametrize("rate_hz, decimals", [(500.0, 3), (300.0, 3), (1000.0, 4), (10.0, 2)])
def test_time_decimals_resolve_every_tick(tmp_path, rate_hz, decimals):
    dt = 1.0 / rate_hz
    assert tick_decimals(dt) == decimals
    ticks = np.arange(10**6 - 1000, 10**6) * 1.0  # a long run's end
    with CsvLog(tmp_path / "log.csv", ("t_s", "x"), tick_decimals(dt)) as log:
        log.append(np.column_stack([ticks * dt, ticks]))
    back = pd.read_csv(tmp_path / "log.csv")["t_s"].to_numpy()
    assert np.all(np.diff(back) > 0) and np.max(np.abs(back - ticks * dt)) <= 0.5 * 10.0**-decimals + 1e-9


def test_running_metrics_equal_the_whole_array_in_any_chunking():
    rng = np.random.default_rng(3)
    reference = rng.uniform(0, 60, 100_003)
    angle = reference + rng.normal(0.3, 2.0, reference.size)
    whole = tracking_metrics(reference, angle)
    running = RunningMetrics()
    edges = np.sort(rng.choice(reference.size, 40, replace=False))
    for start, stop in zip([0, *edges], [*edges, reference.size]):
        running.add(reference[start:stop], angle[start:stop])
    error = reference - angle
    expected = (error.max(), error.min(), np.mean(np.abs(error)) / np.mean(reference) * 100,
                np.sqrt(np.mean(error**2)), np.var(error))  # fmt: skip
    np.testing.assert_allclose(running.result(), expected, rtol=1e-12)
    np.testing.assert_allclose(whole, expected, rtol=1e-12)


def test_variance_survives_a_large_offset():
    """Var from running sums of squares would cancel to noise here; the pairwise update does not."""
    error = 1e8 + np.tile([-1.0, 1.0], 50_000)
    running = RunningMetrics()
    for chunk in np.split(error, 100):
        running.add(chunk, np.zeros(chunk.size))
    metrics = running.result()
    assert metrics.var_deg2 == pytest.approx(1.0, rel=1e-9) and metrics.rmse_deg == pytest.approx(1e8, rel=1e-12)


def test_memory_of_a_run_does_not_hold_the_log(tmp_path):
    """The loop hands on chunks of one reused buffer: no array of the run's length is ever built."""
    seen = []
    reference = np.full(12_000, 20.0)
    returned = run_closed_loop(SimBackend(load_config(ROOT / "configs" / "paper.yaml").plant, 0.002),
                               controller_params(load_config(ROOT / "configs" / "paper.yaml").controller),
                               reference, 0, lambda rows, a, b: seen.append(rows), chunk_ticks=2500,
                               keep_log=False)  # fmt: skip
    assert returned is None and [len(rows) for rows in seen] == [2500] * 4 + [2000]
    assert len({rows.base.ctypes.data if rows.base is not None else rows.ctypes.data for rows in seen}) == 1


def test_a_long_log_is_read_back_as_its_envelope(tmp_path):
    """Beyond max_points rows each bin of k rows gives its min and max per column at its first time:
    every peak survives, however narrow."""
    from pneubend_cli.experiment.run import read_log

    ticks = 123_457
    k = np.arange(ticks)
    spike = np.where(k == 77_777, 50.0, np.sin(k * 1e-3))  # one tick wide: a strided sample would miss it
    with CsvLog(tmp_path / "log.csv", ("t_s", "a", "b"), 3) as log:
        for start in range(0, ticks, 10_000):
            rows = slice(start, start + 10_000)
            log.append(np.column_stack([k[rows] * 0.002, spike[rows], k[rows] * 1.0]))
    back = read_log(tmp_path / "log.csv", ("t_s", "a"), max_points=2_000)
    step = -(-ticks // 1_000)  # 124 rows per bin
    starts = np.arange(0, ticks, step)
    assert list(back.columns) == ["t_s", "a"] and len(back) == 2 * starts.size <= 2_000
    np.testing.assert_array_equal(back["t_s"].to_numpy()[::2], np.round(starts * 0.002, 3))
    np.testing.assert_array_equal(back["a"].to_numpy()[0::2], np.minimum.reduceat(spike, starts))
    np.testing.assert_array_equal(back["a"].to_numpy()[1::2], np.maximum.reduceat(spike, starts))
    assert back["a"].max() == 50.0
    short = read_log(tmp_path / "log.csv", ("t_s", "b"), max_points=200_000)
    np.testing.assert_array_equal(short["b"], k)  # a short log: every row, as written


def test_a_settling_window_leaves_the_first_ticks_out_in_any_chunking():
    rng = np.random.default_rng(4)
    reference = rng.uniform(0, 60, 20_011)
    angle = reference + rng.normal(0.3, 2.0, reference.size)
    angle[:1000] += 50.0  # a start-up transient, all of it inside the window
    running = RunningMetrics(1234)
    edges = np.sort(rng.choice(np.arange(1, 3000), 30, replace=False))  # chunks shorter than the window too
    for start, stop in zip([0, *edges], [*edges, reference.size]):
        running.add(reference[start:stop], angle[start:stop])
    error = reference[1234:] - angle[1234:]
    expected = (error.max(), error.min(), np.mean(np.abs(error)) / np.mean(reference[1234:]) * 100,
                np.sqrt(np.mean(error**2)), np.var(error))  # fmt: skip
    np.testing.assert_allclose(running.result(), expected, rtol=1e-12)
    np.testing.assert_allclose(tracking_metrics(reference, angle, 1234), expected, rtol=1e-12)


BENT = {"name": "bent", "kind": "sine", "duration_s": 4, "offset_deg": 20, "amplitude_deg": 5, "frequency_hz": 0.5}


def test_skip_s_is_honoured_by_the_run_and_the_evaluation_path_alike(tmp_path):
    from pneubend_cli.config.controller import Method
    from pneubend_cli.evaluation import evaluate, evaluation_task

    config_path = tmp_path / "bent.yaml"
    config_path.write_text(yaml.safe_dump({"references": [BENT]}))
    plain = pneubend("run", config_path, "-m", "pid", "--out", tmp_path / "plain")
    assert plain.returncode == 0, plain.stderr
    assert "warning: reference bent starts at 15 deg" in plain.stderr and "metrics.skip_s" in plain.stderr
    settled = pneubend("run", config_path, "-m", "pid", "--set", "metrics.skip_s=1.5", "--out", tmp_path / "settled")
    assert settled.returncode == 0, settled.stderr
    assert "starts at" not in settled.stderr
    plain_dir, settled_dir = only_dir(tmp_path / "plain"), only_dir(tmp_path / "settled")
    plain_metrics = yaml.safe_load((plain_dir / "metrics.json").read_text())
    metrics = yaml.safe_load((settled_dir / "metrics.json").read_text())
    assert plain_metrics["skip_s"] == 0 and metrics["skip_s"] == 1.5
    # Independently, from the log: the same ticks (skip_s changes no control), the first 750 left out.
    log = pd.read_csv(settled_dir / "log.csv")
    pd.testing.assert_frame_equal(log, pd.read_csv(plain_dir / "log.csv"))
    error = (log["ref_deg"] - log["angle_deg"]).to_numpy()[750:]
    assert metrics["rmse_deg"] == pytest.approx(np.sqrt(np.mean(error**2)), rel=1e-12)
    assert metrics["e_max_deg"] == error.max() and metrics["e_max_deg"] < plain_metrics["e_max_deg"] - 10.0
    # The evaluation path, on the same config, gives the same figures (design reference §7: 1e-12).
    config = load_config(config_path, ["metrics.skip_s=1.5"])
    reference = build_reference(config.references[0], config.controller.dt_s, 60.0, ROOT).angle_deg
    (outcome,) = evaluate([evaluation_task(config, Method.PID, reference, config.seed)])
    for name in ("rmse_deg", "var_deg2", "e_max_deg", "e_min_deg", "e_abs_ave_pct"):
        assert getattr(outcome.metrics, name) == pytest.approx(metrics[name], rel=1e-12)


def test_a_settling_window_as_long_as_the_reference_is_refused(tmp_path):
    config_path = tmp_path / "bent.yaml"
    config_path.write_text(yaml.safe_dump({"references": [BENT]}))
    done = pneubend("run", config_path, "--set", "metrics.skip_s=5", "--out", tmp_path / "out")
    assert done.returncode == 2 and "metrics.skip_s" in done.stderr and "Traceback" not in done.stderr
    assert not (tmp_path / "out").exists() or not any((tmp_path / "out").iterdir())
