"""A run's log holds exactly what the loop computed, in every format and thinning; metrics see every tick."""

import json
import re

import numpy as np
import pandas as pd
import pytest
import yaml
from test_backend_plugins import example_installed  # noqa: F401 (the example plug-in backend, installed)

import pneubend_cli as pb
from pneubend_cli.analysis.metrics import RunningMetrics, tracking_metrics
from pneubend_cli.backends.sim import SimBackend
from pneubend_cli.config.loading import load_config
from pneubend_cli.control.cascade import controller_params
from pneubend_cli.core.errors import InputError
from pneubend_cli.core.log_formats import LOG_FILES, LOG_FORMATS
from pneubend_cli.core.logfile import LogWriter
from pneubend_cli.core.saved_logs import read_log
from pneubend_cli.evaluation.batch import evaluate, evaluation_task
from pneubend_cli.evaluation.closed_loop import run_closed_loop
from pneubend_cli.references.config import SineReference
from pneubend_cli.references.resolve import build_reference

from conftest import ROOT, only_dir, pneubend

SINE = {"name": "sine", "kind": "sine", "duration_s": 12, "offset_deg": 25, "amplitude_deg": 15, "frequency_hz": 0.3}
# Values whose shortest exact text is hard to get right: the extremes of float64, subnormals, ties, signed zero.
EXTREMES = [5e-324, 2.2250738585072014e-308, 2.225073858507201e-308, 1.7976931348623157e308, -0.0, 0.1, 0.3,
            1 / 3, 2.0**53 + 2, 1e23, 9007199254740993.0, 123456789012345680.0, 1e-7, 1e16, -1.5e-300,
            np.nextafter(1.0, 2.0), np.nextafter(1000.002, 0.0), 1000.002, np.nan, np.inf, -np.inf]  # fmt: skip


@pytest.mark.parametrize("fmt", LOG_FORMATS)
def test_every_value_reads_back_as_the_same_float64(tmp_path, fmt):
    rng = np.random.default_rng(7)
    random = rng.standard_normal(20_000) * 10.0 ** rng.uniform(-300, 300, 20_000)
    values = np.concatenate([EXTREMES, random])
    rows = np.column_stack([np.arange(values.size) * 0.002, values, values[::-1]])
    path = tmp_path / LOG_FILES[fmt]
    with LogWriter(path, ("t_s", "a", "b"), fmt) as log:
        for chunk in np.array_split(rows, 7):
            log.append(chunk)
    back = read_log(path).to_numpy()
    assert back.dtype == np.float64 and back.shape == rows.shape
    assert np.array_equal(back, rows, equal_nan=True)
    assert np.array_equal(np.signbit(back), np.signbit(rows))  # -0.0 stays negative
    if fmt == "csv":  # the text itself: what float() of each cell gives back
        lines = path.read_text().splitlines()
        assert lines[0] == "t_s,a,b"
        cells = [line.split(",")[1] for line in lines[1:]]
        assert all(float(text) == value for text, value in zip(cells, values) if not np.isnan(value))


def test_a_real_run_logged_in_each_format_reads_back_as_the_loop_computed_it(tmp_path):
    config_path = tmp_path / "config.yaml"
    config_path.write_text(yaml.safe_dump({"references": [SINE], "controller": {"method": "two_dof"}}))
    log = _logged(config_path)
    for fmt, every in (("csv", 1), ("csv.gz", 7), ("parquet", 3)):
        out = tmp_path / fmt
        done = pneubend("run", config_path, "--out", out, "--set", f"log.format={fmt}", "--set", f"log.every={every}")
        assert done.returncode == 0, done.stderr
        run_dir = only_dir(out)
        assert sorted(p.name for p in run_dir.glob("log*")) == [LOG_FILES[fmt]]
        saved = read_log(run_dir / LOG_FILES[fmt])
        assert np.array_equal(saved.to_numpy(), log[::every], equal_nan=True)  # bit for bit, the rows kept
        assert np.array_equal(saved["err_deg"], saved["ref_deg"] - saved["angle_deg"])
        manifest = json.loads((run_dir / "manifest.json").read_text())
        assert manifest["log"] == {"file": LOG_FILES[fmt], "format": fmt, "every": every, "rows": len(log[::every])}
        assert manifest["ticks_logged"] == len(log)
        metrics = json.loads((run_dir / "metrics.json").read_text())
        whole = tracking_metrics(log[:, 1], log[:, 4])  # every tick, whatever the log keeps
        np.testing.assert_allclose([metrics[name] for name in whole._fields], whole, rtol=1e-12)


def _logged(config_path):
    """The run of `config_path` in memory, as the loop computes it."""
    config = load_config(config_path)
    reference = build_reference(config.references[0], 0.002, 60.0, config_path.parent).angle_deg
    return run_closed_loop(SimBackend(config.plant, 0.002), controller_params(config.controller), reference, 0,
                           lambda *_: None)  # fmt: skip


def test_a_run_without_its_log_keeps_its_metrics(tmp_path):
    config_path = tmp_path / "config.yaml"
    config_path.write_text(yaml.safe_dump({"references": [SINE]}))
    done = pneubend("run", config_path, "--out", tmp_path / "out", "--no-log")
    assert done.returncode == 0, done.stderr
    run_dir = only_dir(tmp_path / "out")
    assert sorted(p.name for p in run_dir.iterdir()) == ["config.yaml", "manifest.json", "metrics.json"]
    assert json.loads((run_dir / "manifest.json").read_text())["log"] is None
    log = _logged(config_path)
    metrics = json.loads((run_dir / "metrics.json").read_text())
    whole = tracking_metrics(log[:, 1], log[:, 4])
    np.testing.assert_allclose([metrics[name] for name in whole._fields], whole, rtol=1e-12)
    refused = pneubend("plot", run_dir)
    assert refused.returncode == 2 and str(run_dir) in refused.stderr


def test_metrics_of_a_chunked_run_equal_the_evaluation_paths(paper_config):
    """The contract (design reference §7): 1e-12 relative, not bit for bit (the sums group differently)."""
    long_sine = SineReference(**{**SINE, "duration_s": 60})
    reference = build_reference(long_sine, 0.002, 60.0, ROOT).angle_deg
    params = controller_params(paper_config.controller)
    running = RunningMetrics()
    log = run_closed_loop(SimBackend(paper_config.plant, 0.002), params, reference, 0,
                          lambda rows, *_: running.add(rows[:, 1], rows[:, 4]))  # fmt: skip
    (outcome,) = evaluate([evaluation_task(paper_config, paper_config.controller.method, reference, 0)])
    error = log[:, 1] - log[:, 4]
    expected = (error.max(), error.min(), np.mean(np.abs(error)) / np.mean(reference) * 100,
                np.sqrt(np.mean(error**2)), np.var(error))  # fmt: skip
    np.testing.assert_allclose(running.result(), expected, rtol=1e-12)
    np.testing.assert_allclose(outcome.metrics, running.result(), rtol=1e-12)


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


@pytest.mark.parametrize("fmt", LOG_FORMATS)
def test_a_long_log_is_read_back_as_its_envelope(tmp_path, fmt):
    """Beyond max_points rows each bin of k rows gives its min and max per column at its first time:
    every peak survives, however narrow."""
    ticks = 123_457
    k = np.arange(ticks)
    spike = np.where(k == 77_777, 50.0, np.sin(k * 1e-3))  # one tick wide: a strided sample would miss it
    path = tmp_path / LOG_FILES[fmt]
    with LogWriter(path, ("t_s", "a", "b"), fmt) as log:
        for start in range(0, ticks, 10_000):
            rows = slice(start, start + 10_000)
            log.append(np.column_stack([k[rows] * 0.002, spike[rows], k[rows] * 1.0]))
    back = read_log(path, ("t_s", "a"), max_points=2_000)
    step = -(-ticks // 1_000)  # 124 rows per bin
    starts = np.arange(0, ticks, step)
    assert list(back.columns) == ["t_s", "a"] and len(back) == 2 * starts.size <= 2_000
    np.testing.assert_array_equal(back["t_s"].to_numpy()[::2], starts * 0.002)
    np.testing.assert_array_equal(back["a"].to_numpy()[0::2], np.minimum.reduceat(spike, starts))
    np.testing.assert_array_equal(back["a"].to_numpy()[1::2], np.maximum.reduceat(spike, starts))
    assert back["a"].max() == 50.0
    short = read_log(path, ("t_s", "b"), max_points=200_000)
    np.testing.assert_array_equal(short["b"], k)  # a short log: every row, as written


@pytest.mark.parametrize("fmt", ["csv.gz", "parquet"])
def test_plot_report_and_load_run_read_a_thinned_compare_in_each_format(tmp_path, fmt):
    reference = np.concatenate([np.linspace(0, 40, 1500), np.linspace(40, 5, 1500)])
    settings = [f"log.format={fmt}", "log.every=4"]
    saved = pb.compare(methods=["pid", "two_dof"], references=[reference], overrides=settings, out=tmp_path / "out")
    in_memory = pb.compare(methods=["pid", "two_dof"], references=[reference])
    back = pb.load_run(saved.directory)
    for key, run in in_memory.runs.items():
        assert np.array_equal(back.runs[key].log.to_numpy(), run.log.to_numpy()[::4])
        assert back.runs[key].metrics == saved.runs[key].metrics  # metrics.json holds every tick's
        np.testing.assert_allclose(back.runs[key].metrics, run.metrics, rtol=1e-12)
    run_dir = saved.directory / "array_two_dof"
    assert not (run_dir / "log.csv").exists() and (run_dir / LOG_FILES[fmt]).is_file()
    plotted = pneubend("plot", saved.directory, "--out", tmp_path / "figures")
    assert plotted.returncode == 0, plotted.stderr
    assert [p.name for p in (tmp_path / "figures").glob("tracking*.png")] == ["tracking_array.png"]
    reported = pneubend("report", saved.directory)
    assert reported.returncode == 0, reported.stderr
    assert (saved.directory / "report.html").read_text().count("<svg") >= 3


def test_a_compare_without_logs_keeps_its_tables_and_report(tmp_path):
    reference = np.linspace(0, 30, 1000)
    saved = pb.compare(methods=["pid", "ff_static"], references=[reference], out=tmp_path, keep_log=False)
    for name in ("array_pid", "array_ff_static"):
        assert sorted(p.name for p in (saved.directory / name).iterdir()) == [
            "config.yaml", "manifest.json", "metrics.json"]  # fmt: skip
    assert not list(saved.directory.glob("*.png"))
    page = (saved.directory / "report.html").read_text()
    assert "<svg" not in page and "RMSE" in page
    summary = pd.read_csv(saved.directory / "summary.csv")
    in_memory = pb.compare(methods=["pid", "ff_static"], references=[reference])
    np.testing.assert_allclose(summary["rmse_deg"], in_memory.table["rmse_deg"], rtol=1e-12)


@pytest.mark.parametrize("setting", ["log.format=xml", "log.every=0", "log.every=1.5"])
def test_a_log_setting_out_of_its_range_is_refused_at_its_field(setting):
    with pytest.raises(InputError, match=re.escape(f"--set {setting}: {setting.split('=')[0]}")):
        load_config(ROOT / "configs" / "paper.yaml", [setting])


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
    assert done.returncode == 2 and "metrics.skip_s" in done.stderr
    assert not (tmp_path / "out").exists() or not any((tmp_path / "out").iterdir())


def test_skip_s_is_honoured_by_a_tune_trial_on_a_rig(tmp_path):
    """The rig path of tune (a backend the compiled loop cannot run: the example plug-in, in simulated time):
    each trial's objective is the RMSE, past metrics.skip_s, of the samples its run logged through that backend."""
    import optuna

    from pneubend_cli.backends.factory import make_backend
    from pneubend_cli.config.controller import Method
    from pneubend_cli.tuning.rig import optimise_on_rig
    from pneubend_cli.tuning.space import with_parameters
    from pneubend_cli.tuning.study import Budget

    config_path = tmp_path / "bent.yaml"
    config_path.write_text(yaml.safe_dump({"references": [BENT]}))
    overrides = ["backend=example", "metrics.skip_s=1.5", "tune.objective=rmse", "tune.penalties.weight=0"]
    config = load_config(config_path, overrides)
    reference = build_reference(config.references[0], config.controller.dt_s, 60.0, ROOT).angle_deg
    backend = make_backend(config)
    study = optuna.create_study(sampler=optuna.samplers.RandomSampler(seed=1))
    space = config.tune.search_space[Method.PID]
    made = optimise_on_rig(study, backend, config, Method.PID, space, [reference], config.tune, Budget(trials=2),
                           config.seed, lambda *_: None)  # fmt: skip
    assert made == 2
    for trial in study.trials:
        # The trial's gains through the same loop on the same backend from the same seed: its samples, logged.
        params = controller_params(with_parameters(config, trial.params).controller, Method.PID)
        log = run_closed_loop(backend, params, reference, config.seed, lambda *_: None)
        error = log[:, 1] - log[:, 4]  # ref_deg - angle_deg
        assert trial.value == pytest.approx(np.sqrt(np.mean(error[750:] ** 2)), rel=1e-12)  # 1.5 s at 500 Hz
        assert trial.value < np.sqrt(np.mean(error**2)) - 0.5  # the start-up transient, left out
    backend.close()
