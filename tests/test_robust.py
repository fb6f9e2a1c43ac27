"""robust: distributions and their parametrisation, seeded valid samples, statistics, paired runs, the command."""

import json
import math
import os
import re
import signal
import subprocess
import sys
import time

import numpy as np
import pandas as pd
import pytest
from typer.testing import CliRunner

from pneubend_cli.analysis.robustness import (
    MIN_CI_VALUES,
    markdown_summary,
    median_ci,
    paired_ratios,
    summary_table,
    undefined_medians,
    win_rates,
)
from pneubend_cli.cli import app
from pneubend_cli.config.controller import Method
from pneubend_cli.config.loading import load_config
from pneubend_cli.config.plant import PlantConfig
from pneubend_cli.core.errors import InputError
from pneubend_cli.evaluation import evaluate, evaluation_task
from pneubend_cli.experiment.robust import robust_plan, run_robust
from pneubend_cli.experiment.variation import (
    MAX_DRAWS,
    check_variations,
    default_variations,
    parse_variation,
    sample_plants,
)
from pneubend_cli.experiment.workers import ProcessRunner, ThreadRunner
from pneubend_cli.references.resolve import build_reference

from conftest import ROOT, only_dir, pneubend

# A 4 s reference keeps the closed loops short; the rest of the config is the paper's (the defaults).
SHORT_CONFIG = """\
seed: 3
references:
  - {name: sine_4s, kind: sine, duration_s: 4.0, frequency_hz: 0.5}
"""


class _NoProgress:
    def __init__(self, _total):
        pass

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        pass

    def advance(self, _n):
        pass


@pytest.fixture
def short_config(tmp_path):
    path = tmp_path / "short.yaml"
    path.write_text(SHORT_CONFIG)
    return path


def _draws(text: str, nominal: float, n: int = 20_000) -> np.ndarray:
    distribution = parse_variation(f"plant.x={text}").distribution
    rng = np.random.default_rng(1)
    return np.array([distribution.draw(rng, nominal) for _ in range(n)])


def test_each_distribution_has_its_stated_parametrisation():
    uniform = _draws("+-20%", 10.0)
    assert uniform.min() >= 8.0 and uniform.max() < 12.0 and uniform.mean() == pytest.approx(10.0, abs=0.05)
    assert _draws("uniform(+-20%)", 10.0).max() < 12.0
    relative_normal = _draws("normal(+-5%)", 10.0)
    assert relative_normal.std() == pytest.approx(0.5, rel=0.03) and relative_normal.mean() == pytest.approx(
        10, abs=0.02
    )
    relative_lognormal = _draws("lognormal(+-10%)", 10.0)
    assert np.median(relative_lognormal) == pytest.approx(10.0, rel=0.01)
    assert np.log(relative_lognormal).std() == pytest.approx(0.10, rel=0.03)
    normal = _draws("normal(5.04, 0.03)", 99.0)  # absolute: the nominal plays no part
    assert normal.mean() == pytest.approx(5.04, abs=0.002) and normal.std() == pytest.approx(0.03, rel=0.03)
    lognormal = _draws("lognormal(-1,0.2)", 99.0)  # of the logarithm: exp(mu + sigma N)
    assert np.log(lognormal).mean() == pytest.approx(-1.0, abs=0.005) and np.log(lognormal).std() == pytest.approx(
        0.2, rel=0.03
    )
    absolute_uniform = _draws("uniform(1,3)", 99.0)
    assert absolute_uniform.min() >= 1.0 and absolute_uniform.max() < 3.0


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("plant.valve.neutral_v", "expected PATH=DIST"),
        ("plant.valve.neutral_v=gamma(1,2)", "not a distribution"),
        ("plant.valve.neutral_v=uniform(2,1)", "lo < hi"),
        ("plant.valve.neutral_v=normal(5,0)", "must be positive"),
        ("plant.valve.neutral_v=+-150%", r"\(0, 100\) %"),
    ],
)
def test_bad_distributions_are_refused(text, message):
    with pytest.raises(InputError, match=message):
        parse_variation(text)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("plant.valve.nozzle_v=+-1%", "no such plant parameter"),
        ("controller.outer.kp_kpa_per_deg=+-1%", "only plant parameters vary"),
        ("plant.sensors.adc_bits=+-1%", "not a real-valued parameter"),
        ("plant.chamber.pressure_sensor_at=+-1%", "not a real-valued parameter"),
        ("plant.hysteresis.weights.7=+-1%", "no such plant parameter"),
        ("plant.hysteresis.weights.x=+-1%", "no such plant parameter"),
        ("plant.valve=+-1%", "name one of its fields"),
    ],
)
def test_variations_must_name_a_real_plant_parameter(text, message):
    with pytest.raises(InputError, match=message):
        check_variations([parse_variation(text)], PlantConfig())


@pytest.mark.parametrize(("first", "second"), [("1", "+1"), ("-1", "3"), ("0", "00"), ("2", " 2")])
def test_one_list_element_under_two_spellings_is_varied_twice(first, second):
    twice = [parse_variation(f"plant.hysteresis.weights.{k}=+-5%") for k in (first, second)]
    with pytest.raises(InputError, match="varied twice"):
        check_variations(twice, PlantConfig())
    (column,) = check_variations(twice[:1], PlantConfig())
    assert column == f"plant.hysteresis.weights.{int(first) % 4}"


def test_a_section_is_refused_by_its_name_not_by_its_contents():
    with pytest.raises(InputError) as refused:
        check_variations([parse_variation("plant.valve=+-1%")], PlantConfig())
    assert "--vary plant.valve:" in str(refused.value) and "{" not in str(refused.value)


def test_a_list_varies_element_by_element_and_once():
    columns = check_variations([parse_variation("plant.hysteresis.weights=+-20%")], PlantConfig())
    assert columns == [f"plant.hysteresis.weights.{i}" for i in range(4)]
    twice = [parse_variation("plant.hysteresis.weights=+-20%"), parse_variation("plant.hysteresis.weights.1=+-5%")]
    with pytest.raises(InputError, match="varied twice"):
        check_variations(twice, PlantConfig())


def test_samples_are_seeded_one_by_one_and_carry_their_values():
    variations = default_variations()
    five, three = sample_plants(PlantConfig(), variations, 7, 5), sample_plants(PlantConfig(), variations, 7, 3)
    assert [s.values for s in five[:3]] == [s.values for s in three]
    assert [s.noise_seed for s in five[:3]] == [s.noise_seed for s in three]
    assert len({s.noise_seed for s in five}) == 5  # sensor noise varies per sample
    assert sample_plants(PlantConfig(), variations, 8, 1)[0].values != five[0].values
    sample = five[4]
    plant = sample.plant.model_dump()
    assert plant["hysteresis"]["weights"][2] == sample.values["plant.hysteresis.weights.2"]
    assert plant["valve"]["neutral_v"] == sample.values["plant.valve.neutral_v"]
    assert 4.94 <= sample.values["plant.valve.neutral_v"] < 5.14
    assert 0.8 * 20.0 <= plant["chamber"]["dead_volume_cm3"] < 1.2 * 20.0
    assert plant["mechanics"]["kinetic_friction_ratio"] == 0.8  # not varied: nominal


def test_an_invalid_draw_is_drawn_again_and_a_hopeless_one_stops():
    # N(0.1, 0.2) is at or below 0 with probability 0.31: those draws are not valid plants.
    samples = sample_plants(PlantConfig(), [parse_variation("plant.mechanics.damping_ratio=normal(0.1,0.2)")], 0, 200)
    assert all(s.plant.mechanics.damping_ratio > 0 for s in samples)
    redraws = sum(s.draws - 1 for s in samples)
    assert 0.31 / 0.69 * 200 * 0.6 < redraws < 0.31 / 0.69 * 200 * 1.4  # geometric: 0.45 extra draws per sample
    with pytest.raises(InputError, match=f"no valid plant in {MAX_DRAWS} draws.*damping_ratio"):
        sample_plants(PlantConfig(), [parse_variation("plant.mechanics.damping_ratio=uniform(-2,-1)")], 0, 1)


def _exact_coverage(n: int, j: int) -> float:
    """P(x_(j) <= median <= x_(n+1-j)) for a continuous distribution: 1 - 2 P(Binomial(n, 1/2) <= j - 1)."""
    return 1.0 - 2.0 * sum(math.comb(n, i) for i in range(j)) / 2.0**n


@pytest.mark.parametrize("n", [6, 10, 25, 80])
def test_median_ci_covers_the_true_median_95_percent_of_the_time(n):
    # 2000 samples of n from a skewed distribution of known median (exponential: ln 2).
    draws = np.random.default_rng(n).exponential(1.0, size=(2000, n))
    intervals = np.array([median_ci(row)[1:] for row in draws])
    covered = np.mean((intervals[:, 0] <= np.log(2)) & (np.log(2) <= intervals[:, 1]))
    # The interval is [x_(j), x_(n+1-j)] for the largest j whose exact coverage is at least 95 %.
    j = max(j for j in range(1, n // 2 + 1) if _exact_coverage(n, j) >= 0.95)
    ranked = np.sort(draws, axis=1)
    assert np.array_equal(intervals, ranked[:, [j - 1, n - j]])
    # Within 3 standard errors of a proportion over 2000 samples (0.015) of the exact coverage, itself >= 95 %
    # and at most 98.5 % here (the discreteness of the ranks).
    assert covered == pytest.approx(_exact_coverage(n, j), abs=0.015)
    assert 0.95 - 0.015 <= covered <= 0.985 + 0.015


def test_median_ci_is_undefined_where_no_interval_reaches_95_percent():
    assert MIN_CI_VALUES == 6  # the range of 5 covers 1 - 2/32 = 93.75 %
    median, low, high = median_ci(np.array([3.0, 1.0, 2.0, 5.0, 4.0]))
    assert median == 3.0 and np.isnan(low) and np.isnan(high)
    assert np.isnan(median_ci(np.array([]))[0])


def test_a_failure_is_infinite_in_the_median_and_undefined_from_half_on():
    two_of_seven = np.array([1.0, 2.0, 3.0, 4.0, 5.0, np.inf, np.inf])
    median, low, high = median_ci(two_of_seven)
    # The sorted values with the failures last: the 4th of 7; the interval of 7 is [x_(1), x_(7)] (98.4 %).
    assert (median, low, high) == (4.0, 1.0, np.inf)
    assert all(np.isnan(median_ci(np.array([1.0, 2.0, np.inf, np.inf]))))  # half failed: undefined


def _frame(rows):
    frame = pd.DataFrame(rows, columns=["sample", "reference", "method", "status", "rmse_deg"])
    frame["var_deg2"] = frame["rmse_deg"] ** 2
    frame["max_abs_e_deg"] = 3 * frame["rmse_deg"]
    return frame


def test_ratios_are_paired_and_a_diverged_run_counts_as_the_worst():
    rows = []
    for sample, scale in enumerate([1.0, 2.0, 4.0, 8.0, 16.0, 32.0]):  # the plants differ, the methods' ratio not
        rows += [(sample, "r", "pid", "completed", 2.0 * scale), (sample, "r", "two_dof", "completed", scale)]
    rows += [(6, "r", "pid", "completed", 1.0), (6, "r", "two_dof", "diverged", np.nan)]
    rows += [(7, "r", "pid", "diverged", np.nan), (7, "r", "two_dof", "diverged", np.nan)]
    frame = _frame(rows)
    ratios = paired_ratios(frame, "rmse_deg", "pid").set_index("sample")
    mine = ratios[ratios["method"] == "two_dof"]["ratio"]
    assert mine.tolist() == [0.5] * 6 + [np.inf, 1.0]  # only two_dof failed: inf; both: the same outcome, 1
    assert paired_ratios(frame, "rmse_deg", "two_dof").query("method == 'pid'")["ratio"].tolist()[6] == 0.0
    summary = summary_table(frame).set_index("method")
    assert summary.loc["two_dof", "failed"] == 2 and summary.loc["pid", "failed"] == 1
    # Sorted ratios [0.5 x 6, 1, inf]: the median is 0.5, and the interval of 8 is [x_(1), x_(8)].
    assert summary.loc["two_dof", "rmse_ratio_to_pid_median"] == 0.5
    assert summary.loc["two_dof", ["rmse_ratio_to_pid_ci_low", "rmse_ratio_to_pid_ci_high"]].tolist() == [0.5, np.inf]
    # two_dof's RMSE with its failures as inf: [1, 2, 4, 8, 16, 32, inf, inf] -> median (8 + 16) / 2.
    assert summary.loc["two_dof", "rmse_deg_median"] == 12.0
    assert summary.loc["two_dof", "rmse_deg_infinite"] == 2 and summary.loc["two_dof", "rmse_deg_n"] == 8
    # two_dof wins the six samples where it ran; pid the one where only two_dof diverged; both failed: split.
    wins = win_rates(frame)
    assert wins.loc[("r", "two_dof"), "win_rate"] == 6.5 / 8 and wins.loc[("r", "pid"), "win_rate"] == 1.5 / 8
    assert wins["tied"].tolist() == [1, 1]


def test_a_median_of_half_failures_is_undefined_and_says_why():
    rows = [(s, "r", "pid", "completed", 1.0 + s) for s in range(4)]
    rows += [(s, "r", "two_dof", "diverged" if s < 2 else "completed", 1.0) for s in range(4)]
    summary = summary_table(_frame(rows))
    assert np.isnan(summary.set_index("method").loc["two_dof", "rmse_deg_median"])
    reasons = undefined_medians(summary)
    assert set(reasons) >= {"r/two_dof/rmse_deg", "r/two_dof/var_deg2", "r/two_dof/max_abs_e_deg"}
    assert "2 of 4" in reasons["r/two_dof/rmse_deg"] and not any(k.startswith("r/pid/rmse_deg") for k in reasons)
    text = markdown_summary(summary, {"pid": "PID", "two_dof": "2DoF"})
    assert "undefined (2/4 failed)" in text


def test_an_exact_tie_is_split_not_given_to_the_first_method():
    rows = [(0, "r", m, "completed", 1.0) for m in ("pid", "ff_static", "two_dof")]
    rows += [(1, "r", "pid", "completed", 2.0), (1, "r", "ff_static", "completed", 1.0)]
    rows += [(1, "r", "two_dof", "completed", 3.0)]
    wins = win_rates(_frame(rows))
    assert wins["win_rate"].to_dict() == {("r", "pid"): 1 / 6, ("r", "ff_static"): 1 / 6 + 1 / 2,
                                          ("r", "two_dof"): 1 / 6}  # fmt: skip
    assert wins["tied"].tolist() == [1, 1, 1]


def test_every_method_runs_on_the_same_sampled_plant_noise_and_reference(short_config):
    methods = ["pid", "two_dof"]
    variations = [
        parse_variation("plant.valve.neutral_v=uniform(4.9,5.2)"),
        parse_variation("plant.hysteresis.weights=+-20%"),
    ]
    plan = robust_plan(load_config(short_config), short_config.parent, variations, methods, None, 3, None)
    assert plan.seed == 3 and [name for name, _ in plan.references] == ["sine_4s"]
    with ThreadRunner(1) as runner:
        result = run_robust(plan, runner, short_config.parent, _NoProgress)
    frame = result.samples
    assert len(frame) == 6 and (frame["status"] == "completed").all()
    for _, rows in frame.groupby("sample"):
        assert rows["noise_seed"].nunique() == 1 and rows[plan.columns].nunique().max() == 1
    # A row is the closed loop of the plant it names: rebuild it from the config and the row's values alone.
    row = frame.iloc[3]
    weights = [float(row[f"plant.hysteresis.weights.{i}"]) for i in range(4)]
    overrides = [
        f"plant.valve.neutral_v={float(row['plant.valve.neutral_v'])!r}",
        f"plant.hysteresis.weights={weights}",
    ]
    config = load_config(short_config, overrides)
    reference = build_reference(config.references[0], config.controller.dt_s, 60.0, ROOT).angle_deg
    (outcome,) = evaluate([evaluation_task(config, Method(row["method"]), reference, int(row["noise_seed"]))])
    assert outcome.metrics.rmse_deg == row["rmse_deg"] and outcome.metrics.var_deg2 == row["var_deg2"]
    assert row["max_abs_e_deg"] == max(abs(outcome.metrics.e_max_deg), abs(outcome.metrics.e_min_deg))


def test_the_process_pool_gives_the_threads_results_bit_for_bit(short_config, tmp_path):
    plan = robust_plan(
        load_config(short_config), short_config.parent, default_variations(), ["pid", "fb_adaptive"], None, 4, 11
    )
    (tmp_path / "a").mkdir(), (tmp_path / "b").mkdir()
    with ThreadRunner(1) as runner:
        threads = run_robust(plan, runner, tmp_path / "a", _NoProgress)
    with ProcessRunner(2) as runner:
        processes = run_robust(plan, runner, tmp_path / "b", _NoProgress)
    pd.testing.assert_frame_equal(threads.samples, processes.samples, check_exact=True)
    assert (tmp_path / "a" / "summary.csv").read_bytes() == (tmp_path / "b" / "summary.csv").read_bytes()


def test_robust_command_writes_the_study(short_config, tmp_path):
    done = pneubend(
        "robust", short_config, "--samples", "5", "-m", "pid", "-m", "ff_static", "-m", "two_dof",
        "--jobs", "1", "--out", tmp_path / "out",
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    (study,) = (tmp_path / "out").iterdir()
    samples = pd.read_csv(study / "samples.csv")
    assert len(samples) == 15 and list(samples.columns[:6]) == [
        "sample",
        "reference",
        "method",
        "status",
        "noise_seed",
        "draws",
    ]
    assert "plant.valve.neutral_v" in samples and "plant.hysteresis.weights.3" in samples  # the default variation
    summary = pd.read_csv(study / "summary.csv").set_index("method")
    for method, rows in samples.groupby("method"):
        assert summary.loc[method, "rmse_deg_median"] == pytest.approx(rows["rmse_deg"].median(), rel=1e-12)
    assert summary["win_rate"].sum() == pytest.approx(1.0)
    ratios = pd.read_csv(study / "ratios.csv")
    assert set(ratios["baseline"]) == {"pid", "two_dof"} and set(ratios["metric"]) == {
        "rmse_deg",
        "var_deg2",
        "max_abs_e_deg",
    }
    for name in ("summary.md", "metrics_by_method.png", "rmse_ratios.png", "nominal_config.yaml"):
        assert (study / name).is_file()
    manifest = json.loads((study / "manifest.json").read_text())
    assert manifest["status"] == "completed" and manifest["samples"] == 5 and manifest["seed"] == 3
    assert "| 2DoF |" in done.stdout and "RMSE / PID" in done.stdout


@pytest.mark.parametrize(
    ("options", "message"),
    [
        (["--vary", "plant.valve.nozzle_v=+-1%"], "no such plant parameter"),
        (["--method", "bang_bang"], "--method bang_bang: expected one of pid"),
        (["--jobs", "999"], "--jobs 999: expected 1.."),
        (["--jobs", "1", "--scheduler", "tcp://127.0.0.1:1"], "with --scheduler"),
        (["--samples", "0"], "--samples 0"),
    ],
)
def test_robust_refuses_bad_input_before_writing_anything(short_config, tmp_path, options, message):
    samples = [] if "--samples" in options else ["--samples", "2"]
    done = CliRunner().invoke(app, ["robust", str(short_config), "--out", str(tmp_path / "out"), *samples, *options])
    assert done.exit_code == 2 and message in done.stderr, done.output
    assert not (tmp_path / "out").exists()


def test_diverged_samples_are_counted_and_enter_the_statistics_as_the_worst(short_config, tmp_path):
    # Past some 800 Hz the twin's mechanics integrate unstably: those plants diverge, whatever the method.
    done = pneubend(
        "robust", short_config, "--samples", "6", "-m", "pid", "-m", "two_dof", "--jobs", "1",
        "--vary", "plant.mechanics.natural_frequency_hz=uniform(4,1500)", "--set", "plant.mechanics.damping_ratio=0.7",
        "--out", tmp_path / "out",
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    study = only_dir(tmp_path / "out")
    samples = pd.read_csv(study / "samples.csv")
    diverged = samples[samples["status"] == "diverged"]
    assert 0 < len(diverged) < len(samples) and diverged["rmse_deg"].isna().all()
    assert (diverged["diverged_quantity"] == "angle_deg").all() and (diverged["diverged_time_s"] > 0).all()
    summary = pd.read_csv(study / "summary.csv").set_index("method")
    for method, rows in samples.groupby("method"):
        completed = rows[rows["status"] == "completed"]
        assert summary.loc[method, "failed"] == len(rows) - len(completed)
        with_failures = rows["rmse_deg"].where(rows["status"] == "completed", np.inf)
        if 2 * (len(rows) - len(completed)) < len(rows):
            assert summary.loc[method, "rmse_deg_median"] == pytest.approx(with_failures.median(), rel=1e-12)
        else:
            assert np.isnan(summary.loc[method, "rmse_deg_median"])
            assert f"{method}/rmse_deg" in "".join(
                json.loads((study / "manifest.json").read_text())["undefined_medians"]
            )
    manifest = json.loads((study / "manifest.json").read_text())
    assert manifest["diverged_runs"] == diverged.groupby("method").size().to_dict()


@pytest.mark.parametrize(("signum", "code", "ending"), [(signal.SIGINT, 130, "interrupted"),
                                                       (signal.SIGTERM, 143, "terminated")])  # fmt: skip
def test_a_stop_signal_to_the_process_group_stops_the_pool_and_keeps_finished_samples(
    short_config, tmp_path, signum, code, ending
):
    """Ctrl-C, or a SIGTERM to the whole group (pool workers included), is the study's ending, not a broken pool."""
    study = subprocess.Popen(
        [sys.executable, "-m", "pneubend_cli", "robust", str(short_config), "--samples", "2000", "--yes", "--jobs", "2",
         "--out", str(tmp_path)],
        cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True,
    )  # fmt: skip
    deadline = time.monotonic() + 120
    while not any(tmp_path.glob("*/manifest.json")) and time.monotonic() < deadline:
        time.sleep(0.1)
    time.sleep(2.0)
    os.killpg(study.pid, signum)
    _, err = study.communicate(timeout=120)
    assert study.returncode == code, err
    assert "finished runs are in" in err and "Traceback" not in err
    deadline = time.monotonic() + 30
    while not _group_is_empty(study.pid):  # no pool process outlives the command
        assert time.monotonic() < deadline, "a process of the pool was still running"
        time.sleep(0.1)
    directory = only_dir(tmp_path)
    assert json.loads((directory / "manifest.json").read_text())["status"] == ending
    assert (directory / "partial_samples.csv").is_file() and not (directory / "samples.csv").exists()


def _group_is_empty(group: int) -> bool:
    try:
        os.killpg(group, 0)
    except ProcessLookupError:
        return True
    return False


def test_the_markdown_summary_escapes_the_pipes_of_max_abs_e_so_every_row_has_the_headers_cells():
    """``max |e| [deg]`` unescaped splits its cell in two: every row would have one cell fewer than the
    header. Escaped, header, rule and rows have the same cells."""
    rows = [
        {"sample": k, "reference": "s", "method": m, "status": "completed", "rmse_deg": 1.0 + k + j,
         "var_deg2": 0.5, "max_abs_e_deg": 3.0 + k}
        for k in range(4) for j, m in enumerate(["pid", "two_dof"])
    ]  # fmt: skip
    text = markdown_summary(summary_table(pd.DataFrame(rows)), {"pid": "PID", "two_dof": "2DoF"})
    table = [line for line in text.splitlines() if line.startswith("|")]
    assert len(table) == 4 and "max \\|e\\| [deg]" in table[0]
    cells = [len(re.split(r"(?<!\\)\|", line.strip().strip("|"))) for line in table]
    assert len(set(cells)) == 1, table
