"""`tune`: objective and penalties, settings files, the end-to-end command, resuming, and a PostgreSQL study
shared by two worker processes."""

import json
import multiprocessing
import os
import pwd
import re
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import optuna
import pandas as pd
import pytest
from scipy import stats
from typer.testing import CliRunner

import pneubend_cli as pb
from pneubend_cli.analysis.metrics import TrackingMetrics
from pneubend_cli.backends.sim import SimBackend
from pneubend_cli.cli import app
from pneubend_cli.cli.app import load
from pneubend_cli.config.controller import Method
from pneubend_cli.config.tune import TuneConfig
from pneubend_cli.control.cascade import controller_params
from pneubend_cli.core.errors import InputError
from pneubend_cli.evaluation import Divergence, Outcome, evaluate, evaluation_task
from pneubend_cli.evaluation.closed_loop import run_closed_loop
from pneubend_cli.experiment.variation import default_variations, sample_plants
from pneubend_cli.references.resolve import build_reference
from pneubend_cli.tuning.objective import objective_value
from pneubend_cli.tuning.repeats import repeat_seeds
from pneubend_cli.tuning.rig import log_outcome
from pneubend_cli.tuning.space import config_values, with_parameters, write_fragment
from pneubend_cli.tuning.study import DATABASE_CONNECT_TIMEOUT_S, Budget, create_study, open_storage, optimise
from pneubend_cli.tuning.sufficiency import IMPORTANCE_MIN_COMPLETE, MIN_TRIALS_PER_DIMENSION

from conftest import PAPER_CONFIG, ROOT, pneubend

# A 6 s training reference and two pieces per trial keep the command's runs short.
SHORT_TRAIN = [
    "--set", "tune.train=[{kind: waypoints, name: train6, duration_s: 6, seed: 5, low_deg: 5, high_deg: 55}]",
    "--set", "tune.pieces=2", "--test", "short_30s",
]  # fmt: skip


def _outcome(rmse, e_max, e_min, clamp=0.0, saturated=0.0):
    return Outcome(TrackingMetrics(e_max, e_min, 1.0, rmse, rmse**2 / 2), 100, clamp, saturated, None)


def test_objective_is_the_mean_metric_plus_penalties_over_the_limits():
    tune = TuneConfig()  # clamp tolerated 5 %, valve saturated 20 %, weight 20
    outcomes = [_outcome(1.0, 3.0, -2.0, clamp=0.15), _outcome(2.0, 1.0, -4.0, saturated=0.25)]
    assert objective_value(outcomes, tune) == pytest.approx((1.0 + 20 * 0.10 + 2.0 + 20 * 0.05) / 2)
    max_abs = TuneConfig(objective="max_abs_e", penalties={"weight": 0.0})
    assert objective_value(outcomes, max_abs) == pytest.approx((3.0 + 4.0) / 2)
    weighted = TuneConfig(objective="weighted", weights={"rmse": 1.0, "var": 2.0}, penalties={"weight": 0.0})
    assert objective_value(outcomes, weighted) == pytest.approx((1.0 + 2 * 0.5 + 2.0 + 2 * 2.0) / 2)
    diverged = Outcome(None, 10, 0.0, 0.0, Divergence(9, 0.018, "angle_deg"))
    assert objective_value([outcomes[0], diverged], tune) == tune.penalties.diverged


def test_search_space_is_checked():
    with pytest.raises(ValueError, match="log-scale range needs low > 0"):
        TuneConfig(
            search_space={"pid": [{"path": "controller.outer.kd_kpa_s_per_deg", "low": 0, "high": 1, "log": True}]}
        )
    with pytest.raises(ValueError, match="expected low < high"):
        TuneConfig(search_space={"pid": [{"path": "controller.outer.kp_kpa_per_deg", "low": 1, "high": 0.1}]})
    with pytest.raises(ValueError, match="should match pattern"):
        TuneConfig(search_space={"pid": [{"path": "plant.mechanics.damping_ratio", "low": 0.1, "high": 1}]})


def test_parameters_are_validated_like_the_config(paper_config):
    tuned = with_parameters(paper_config, {"controller.tuner.feedback.lambda": 0.5})
    assert tuned.controller.tuner.feedback.lambda_ == 0.5 and tuned.plant == paper_config.plant
    with pytest.raises(InputError, match=r"controller\.outer\.kp_kpa_per_deg: Input should be greater than 0"):
        with_parameters(paper_config, {"controller.outer.kp_kpa_per_deg": 0.0})


def test_params_file_nested_or_dotted_is_applied_before_set(tmp_path):
    nested = tmp_path / "best.yaml"
    write_fragment(nested, {"controller.outer.kp_kpa_per_deg": 0.25, "controller.tuner.feedback.lambda": 0.4}, "x")
    dotted = tmp_path / "dotted.yaml"
    dotted.write_text("controller.inner.kp_v_per_kpa: 0.05\n")
    config = load(PAPER_CONFIG, ["controller.outer.kp_kpa_per_deg=0.3"], params_files=[nested, dotted]).config
    assert config.controller.outer.kp_kpa_per_deg == 0.3  # --set wins
    assert config.controller.tuner.feedback.lambda_ == 0.4 and config.controller.inner.kp_v_per_kpa == 0.05
    dotted.write_text("controller.outer.nonsense: 1\n")
    with pytest.raises(InputError, match="nonsense"):
        load(PAPER_CONFIG, None, params_files=[dotted])


def test_tune_writes_gains_that_run_reproduces_and_a_study_that_resumes(tmp_path):
    done = pneubend("tune", PAPER_CONFIG, "-m", "ff_static", "--trials", "12", "--study", "s1", "--out", tmp_path,
                    *SHORT_TRAIN)  # fmt: skip
    assert done.returncode == 0, done.stderr
    # Each trial line names what its value is: the config's objective (tune.objective: rmse).
    trial_lines = [line for line in done.stdout.splitlines() if re.search(r" trial +\d+: ", line)]
    assert len(trial_lines) == 12
    assert all("mean RMSE [deg] + penalties = " in line for line in trial_lines if not line.endswith("pruned"))
    tune_dir = tmp_path / "tune_s1"
    manifest = json.loads((tune_dir / "manifest.json").read_text())
    comparison = pd.read_csv(tune_dir / "comparison.csv")
    assert set(zip(comparison["gains"], comparison["set"], comparison["reference"])) == {
        ("paper", "train", "train6"), ("tuned", "train", "train6"),
        ("paper", "test", "short_30s"), ("tuned", "test", "short_30s"),
    }  # fmt: skip
    # The held-out references run with their own noise seed; run --params with it gives exactly tune's numbers.
    assert manifest["test_noise_seed"] != manifest["noise_seed"]
    run = pneubend("run", PAPER_CONFIG, "-m", "ff_static", "-t", "short_30s", "--params",
                   tune_dir / "best_ff_static.yaml", "--seed", str(manifest["test_noise_seed"]),
                   "--out", tmp_path / "runs")  # fmt: skip
    assert run.returncode == 0, run.stderr
    (run_dir,) = (tmp_path / "runs").iterdir()
    metrics = json.loads((run_dir / "metrics.json").read_text())
    tuned_test = comparison[(comparison["gains"] == "tuned") & (comparison["set"] == "test")].iloc[0]
    assert tuned_test["rmse_deg"] == pytest.approx(metrics["rmse_deg"], rel=1e-12)
    assert tuned_test["var_deg2"] == pytest.approx(metrics["var_deg2"], rel=1e-12)
    # On its own training reference the best trial beats the paper's gains (the paper's are a point of the space).
    train = comparison[comparison["set"] == "train"].set_index("gains")["rmse_deg"]
    assert train["tuned"] < train["paper"]
    for name in ("history_ff_static.png", "tuned_vs_paper.png", "comparison.md", "report.html"):
        assert (tune_dir / name).is_file()
    # 12 completed trials at most: fewer than the importance figure needs; not drawn, and the output says so.
    assert not (tune_dir / "importance_ff_static.png").exists()
    assert any("importance" in line and str(IMPORTANCE_MIN_COMPLETE) in line for line in done.stdout.splitlines())

    again = pneubend("tune", PAPER_CONFIG, "-m", "ff_static", "--trials", "5", "--study", "s1", "--out", tmp_path,
                     *SHORT_TRAIN)  # fmt: skip
    assert again.returncode == 0, again.stderr
    study = optuna.load_study(study_name="s1.ff_static", storage=f"sqlite:///{tune_dir / 'study.db'}")
    assert len(study.trials) == 17 and all(t.state.is_finished() for t in study.trials)
    paper = config_values(load(PAPER_CONFIG, None).config, TuneConfig().search_space[Method.FF_STATIC])
    assert [t.number for t in study.trials if t.params == paper] == [0]  # enqueued once, not again on resume


def test_a_small_budget_warns_and_keeps_the_papers_gains_as_trial_0(tmp_path):
    """2DoF with 3 trials: warned (19 dimensions, 10 per dimension); trial 0 is the paper's gains, the best is
    never worse than them on the training references; each progress line names the objective and the best
    so far, which is the running minimum of the trials printed."""
    done = pneubend("tune", PAPER_CONFIG, "-m", "two_dof", "--trials", "3", "--study", "small", "--out", tmp_path,
                    *SHORT_TRAIN)  # fmt: skip
    assert done.returncode == 0, done.stderr
    dimensions = len(TuneConfig().search_space[Method.TWO_DOF])
    warned = [line for line in done.stderr.splitlines() if line.startswith("warning: 2DoF")]
    assert len(warned) == 1 and f"{MIN_TRIALS_PER_DIMENSION * dimensions}" in warned[0]
    tune_dir = tmp_path / "tune_small"
    assert json.loads((tune_dir / "manifest.json").read_text())["warnings"] == [warned[0].removeprefix("warning: ")]
    assert warned[0] in (tune_dir / "comparison.md").read_text()
    study = optuna.load_study(study_name="small.two_dof", storage=f"sqlite:///{tune_dir / 'study.db'}")
    paper = config_values(load(PAPER_CONFIG, None).config, TuneConfig().search_space[Method.TWO_DOF])
    assert study.trials[0].params == paper and study.best_value <= study.trials[0].value
    comparison = pd.read_csv(tune_dir / "comparison.csv")
    train = comparison[comparison["set"] == "train"].set_index("gains")["rmse_deg"]
    assert train["tuned"] <= train["paper"]
    progress = re.compile(r"trial +(\d+): mean RMSE \[deg\] \+ penalties (?:= )?(\S+); best (\S+) \(trial (\d+)\)")
    lines = [found for line in done.stdout.splitlines() if (found := progress.search(line))]
    assert [int(m.group(1)) for m in lines] == [0, 1, 2]
    values = [float(m.group(2)) for m in lines]
    assert [float(m.group(3)) for m in lines] == list(np.minimum.accumulate(values))
    assert [int(m.group(4)) for m in lines] == [int(np.argmin(values[: i + 1])) for i in range(3)]


def test_tuned_gains_worse_than_the_papers_on_held_out_references_are_reported(tmp_path):
    """PID tuned on a 2 s sine with 4 trials (random search, sampler seed 2): better than the paper's on the
    sine, worse on short_30s (2.55 against 1.98 deg when written); the manifest, the table and the output
    say so, and the best file is still written and says what it holds."""
    result = pb.tune(PAPER_CONFIG, methods=["pid"], trials=4, test=["short_30s"], seed=2, jobs=1, out=tmp_path,
                     overrides=["tune.train=[{kind: sine, name: slow, duration_s: 2}]", "tune.pieces=1"])  # fmt: skip
    train, test = result.table.loc[("PID", "train")], result.table.loc[("PID", "test")]
    assert train["RMSE tuned"] < train["RMSE paper"] and test["RMSE tuned"] > 1.1 * test["RMSE paper"]
    assert test["tuned worse"] == 1 and train["tuned worse"] == 0
    manifest = json.loads((result.directory / "manifest.json").read_text())
    assert manifest["worse_than_config"] == ["pid"]
    assert any(line.startswith("warning: PID") and "worse" in line for line in result.lines)
    assert "| PID | test |" in (result.directory / "comparison.md").read_text()
    assert "1/1" in (result.directory / "comparison.md").read_text().split("| PID | test |")[1].splitlines()[0]
    best = (result.directory / "best_pid.yaml").read_text()
    assert best.startswith("# PID: the best on the training references")


def test_repeats_give_the_t_interval_across_independent_studies(tmp_path):
    """Three repeats of PID and FF-static: sampler seeds derived from --seed, the table's mean and interval
    those of the per-repeat held-out means by scipy's t, how often the ranking held counted by hand, and the
    wall time and trials of every study recorded."""
    result = pb.tune(PAPER_CONFIG, methods=["pid", "ff_static"], trials=4, repeats=3, test=["short_30s"], seed=7,
                     jobs=1, out=tmp_path, study="rep",
                     overrides=["tune.train=[{kind: sine, name: slow, duration_s: 2}]", "tune.pieces=1"])  # fmt: skip
    studies = result.studies
    assert list(studies["sampler_seed"]) == repeat_seeds(7, 3) * 2 and repeat_seeds(7, 3)[0] == 7
    assert len(set(repeat_seeds(7, 3))) == 3 and repeat_seeds(7, 2) == repeat_seeds(7, 3)[:2]
    assert (studies["wall_s"] > 0).all() and (studies["trials"] == 4).all()
    rows = pd.read_csv(result.directory / "comparison.csv")
    tuned = rows[(rows["gains"] == "tuned") & (rows["set"] == "test")]
    per_repeat = {
        m: tuned[tuned["method"] == m].sort_values("repeat")["rmse_deg"].to_numpy() for m in ("pid", "ff_static")
    }
    for method, label in (("pid", "PID"), ("ff_static", "FF-static")):
        values = per_repeat[method]
        half = stats.t.ppf(0.975, 2) * values.std(ddof=1) / np.sqrt(3)
        row = result.table.loc[(label, "test")]
        assert row["RMSE tuned"] == pytest.approx(values.mean(), rel=1e-12)
        assert row["RMSE tuned low"] == pytest.approx(max(0.0, values.mean() - half), rel=1e-9)
        assert row["RMSE tuned high"] == pytest.approx(values.mean() + half, rel=1e-9)
        assert row["wall s"] == pytest.approx(studies[studies["method"] == method]["wall_s"].mean())
    first, second = result.ranking
    order = {"PID": "pid", "FF-static": "ff_static"}
    held = int((per_repeat[order[first]] < per_repeat[order[second]]).sum())
    assert any(f"held in {held}/3 repeats" in line for line in result.lines)
    assert any(line.startswith("budget: equal trials") for line in result.lines)


def test_the_importance_figure_is_drawn_from_the_stated_number_of_completed_trials(tmp_path):
    overrides = [
        "tune.train=[{kind: sine, name: quick, duration_s: 0.5}]",
        "tune.pieces=1",
        "references=[{kind: sine, name: held, duration_s: 0.6}]",
    ]
    result = pb.tune(PAPER_CONFIG, methods=["pid"], trials=IMPORTANCE_MIN_COMPLETE, test=["held"], jobs=1,
                     out=tmp_path, overrides=overrides)  # fmt: skip
    assert (result.directory / "importance_pid.png").is_file()
    assert not any("importance" in line for line in result.lines)


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--set", "backend=daq"], "give --allow-rig to do so (at most 20 trials per method"),
        (["--backend", "daq", "--train", "short_30s"], "give --allow-rig"),
        (["--backend", "daq", "--allow-rig", "--train", "short_30s", "--trials", "21"],
         "--trials 21: on the rig at most 20 trials per method"),
        (["--backend", "daq", "--allow-rig", "--train", "short_30s", "--budget-s", "3601"],
         "--budget-s 3601: on the rig at most 3600 s per method"),
        (["--backend", "daq", "--allow-rig"], "--train: on the rig name the training references"),
        (["--backend", "daq", "--allow-rig", "--train", "short_30s", "--jobs", "2"],
         "--jobs 2: on the rig trials run one at a time"),
        (["--trials", "0"], "--trials 0: expected 1..100000"),
        (["--trials", "3", "--budget-s", "5"], "not both"),
        (["--repeats", "0"], "--repeats 0"),
        (["--backend", "daq", "--allow-rig", "--train", "short_30s", "--repeats", "2"], "--repeats 2"),
        (["--backend", "daq", "--allow-rig", "--train", "short_30s", "--set", "tune.test_plants=2"],
         "tune.test_plants"),
        (["--storage", "nonsense"], "expected an RDB URL"),
        (["--train", "short_30s", "--test", "short_30s"], "--test short_30s"),
        (["--train", "short_30s", "--test", "trajectories/short_30s.csv"], "--test short_30s"),
        (["--study", "a b"], "--study 'a b'"),
        (["--jobs", "0"], "--jobs 0: expected 1.."),
        (["--set", "tune.search_space.pid=[{path: controller.outer.kp_typo, low: 1, high: 2}]"],
         "controller.outer.kp_typo is not a numeric controller setting"),
    ],
)  # fmt: skip
def test_bad_tune_options_exit_2_before_any_study(tmp_path, args, message):
    done = CliRunner().invoke(app, ["tune", str(PAPER_CONFIG), "-m", "pid", *args, "--out", str(tmp_path)])
    assert done.exit_code == 2, done.stderr
    assert message in done.stderr and "Traceback" not in done.stderr
    assert not any(tmp_path.iterdir())


def _postgres_bin() -> Path | None:
    found = shutil.which("pg_ctl")
    if found:
        return Path(found).resolve().parent
    candidates = sorted(Path("/usr/lib/postgresql").glob("*/bin/pg_ctl"))
    return candidates[-1].parent if candidates else None


@pytest.fixture(scope="module")
def postgres_url():
    """A throw-away PostgreSQL server on a unix socket, as a non-root user (the server refuses root)."""
    bin_dir = _postgres_bin()
    if bin_dir is None:
        if os.environ.get("CI") == "true":
            pytest.fail("PostgreSQL server binaries (initdb, pg_ctl) not found; .ci/run installs them")
        pytest.skip("PostgreSQL server binaries (initdb, pg_ctl) not installed")
    as_user: list[str] = []
    base = Path(tempfile.mkdtemp(prefix="pneubend-pg-"))
    if os.geteuid() == 0:
        user = pwd.getpwnam("postgres")  # made by Debian's postgresql package
        as_user = ["runuser", "-u", "postgres", "--"]
        os.chown(base, user.pw_uid, user.pw_gid)
    data, port = base / "data", _free_port()
    pg_ctl = [*as_user, str(bin_dir / "pg_ctl"), "-D", str(data)]
    subprocess.run([*as_user, bin_dir / "initdb", "-D", data, "-U", "tuner", "--auth=trust"], check=True,
                   capture_output=True, timeout=120)  # fmt: skip
    options = f"-k {base} -p {port} -c listen_addresses="
    subprocess.run([*pg_ctl, "-o", options, "-l", str(base / "log"), "-w", "-t", "60", "start"], check=True,
                   capture_output=True, timeout=120)  # fmt: skip
    try:
        yield f"postgresql://tuner@/postgres?host={base}&port={port}"
    finally:
        subprocess.run([*pg_ctl, "-m", "fast", "-w", "stop"], capture_output=True, timeout=120)
        shutil.rmtree(base, ignore_errors=True)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_two_workers_share_one_postgresql_study(tmp_path, postgres_url):
    command = [sys.executable, "-m", "pneubend_cli", "tune", str(PAPER_CONFIG), "-m", "pid", "--trials", "8",
               "--storage", postgres_url, "--study", "lab", "--jobs", "1", *SHORT_TRAIN]  # fmt: skip
    workers = [
        subprocess.Popen(
            [*command, "--out", str(tmp_path / name)],
            cwd=ROOT,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )  # fmt: skip
        for name in ("a", "b")
    ]
    for worker in workers:
        _, err = worker.communicate(timeout=300)
        assert worker.returncode == 0, err
    study = optuna.load_study(study_name="lab.pid", storage=postgres_url)
    assert len(study.trials) == 16 and all(t.state.is_finished() for t in study.trials)
    parameter_sets = {tuple(sorted(t.params.items())) for t in study.trials}
    assert len(parameter_sets) == 16  # no duplicate work
    seeds = {json.loads((tmp_path / n / "tune_lab" / "manifest.json").read_text())["sampler_seed"] for n in "ab"}
    assert len(seeds) == 2


def test_one_seed_gives_the_same_study_with_trials_asked_beside_the_batch_in_flight(paper_config, tmp_path):
    """With two threads the next batch's trials are asked while the kernel runs the batch in flight; the study's
    asks and tells come in one order whichever finishes first, so two tunings from one seed make the same trials,
    past the sampler's random start-up trials too (and its stored copy holds them)."""
    config = paper_config.model_copy(update={"tune": paper_config.tune.model_copy(update={"pieces": 3})})
    kind = config.tune.train[0].model_copy(update={"duration_s": 6.0})
    train = [build_reference(kind.model_copy(update={"seed": s}), config.controller.dt_s, 60.0, ROOT).angle_deg
             for s in (5, 6)]  # fmt: skip
    space = config.tune.search_space[Method.PID]
    made = []
    for attempt in ("a", "b"):
        (tmp_path / attempt).mkdir()
        study, _ = create_study("s", open_storage(None, tmp_path / attempt), "tpe", 3, parallel=True)
        optimise(study, config, Method.PID, space, train, config.tune, Budget(trials=24), 2, 0, False,
                 lambda *_: None, config_values(config, space))  # fmt: skip
        made.append([(t.number, t.state, t.params, t.value, t.intermediate_values) for t in study.trials])
    assert len(made[0]) == 24 and made[0] == made[1]
    assert sum(state == optuna.trial.TrialState.PRUNED for _, state, *_ in made[0]) > 0


def test_ctrl_c_keeps_every_finished_trial(tmp_path):
    tune = subprocess.Popen(
        [sys.executable, "-m", "pneubend_cli", "tune", str(PAPER_CONFIG), "-m", "pid", "--trials", "100000",
         "--study", "stop", "--out", str(tmp_path), *SHORT_TRAIN],
        cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True,
    )  # fmt: skip
    printed = 0
    while printed < 5:  # trials finished and reported
        line = tune.stdout.readline()
        assert line, tune.stderr.read()
        printed += " trial " in line
    os.killpg(tune.pid, signal.SIGINT)
    out, err = tune.communicate(timeout=120)
    assert tune.returncode == 130, err
    tune_dir = tmp_path / "tune_stop"
    assert json.loads((tune_dir / "manifest.json").read_text())["status"] == "interrupted"
    study = optuna.load_study(study_name="stop.pid", storage=f"sqlite:///{tune_dir / 'study.db'}")
    finished = [t for t in study.trials if t.state.is_finished()]
    assert len(finished) == len(study.trials) >= printed + out.count(" trial ")
    assert f"{len(finished)} trials are kept in the study 'stop'" in err  # the count said is the count stored


def test_an_outcome_from_a_run_log_is_the_evaluation_paths(paper_config):
    """What a rig trial scores (an Outcome built from the closed loop's log) against the evaluation kernel's own
    count, on the twin where both run the same ticks with the same noise: equal, fractions and metrics alike.
    High outer gain, so that the pressure clamp and the valve saturation are both hit."""
    config = with_parameters(paper_config, {"controller.outer.kp_kpa_per_deg": 1.0})
    dt_s = config.controller.dt_s
    reference = build_reference(config.references[0], dt_s, config.controller.tuner.theta_max_deg, ROOT / "configs")
    angle_deg = reference.angle_deg[:5000]
    params = controller_params(config.controller, Method.TWO_DOF)
    log = run_closed_loop(SimBackend(config.plant, dt_s), params, angle_deg, 3, lambda *_: None)
    from_log = log_outcome(log, params, 0)
    (kernel,) = evaluate([evaluation_task(config, Method.TWO_DOF, angle_deg, 3)], 1)
    assert kernel.clamp_fraction > 0.05 and kernel.valve_saturated_fraction > 0.05  # both counted, not zero
    assert from_log.ticks == kernel.ticks == 5000
    assert from_log.clamp_fraction == kernel.clamp_fraction
    assert from_log.valve_saturated_fraction == kernel.valve_saturated_fraction
    assert from_log.metrics == pytest.approx(kernel.metrics)


def test_a_database_server_that_never_answers_is_refused_within_the_connect_timeout(tmp_path):
    """A port that accepts TCP and never speaks PostgreSQL: a connect timeout, not a hang; nothing written."""

    with socket.create_server(("127.0.0.1", 0)) as silent:  # the kernel accepts; nobody ever answers
        url = f"postgresql://tuner@127.0.0.1:{silent.getsockname()[1]}/db"
        start = time.monotonic()
        done = pneubend("tune", PAPER_CONFIG, "-m", "pid", "--trials", "2", "--storage", url, "--out", tmp_path / "o")
        elapsed_s = time.monotonic() - start
    assert done.returncode == 2 and f"--storage {url}" in done.stderr, done.stderr
    assert "Traceback" not in done.stderr and not (tmp_path / "o").exists()
    assert elapsed_s < 3 * DATABASE_CONNECT_TIMEOUT_S + 60  # libpq tries with and without SSL; start-up


def _open_when_all_are_ready(url: str, ready, errors) -> None:
    ready.wait()
    try:
        open_storage(url, Path("."))
    except InputError as exc:
        errors.put(str(exc))


def test_processes_creating_one_new_sqlite_storage_at_once_all_open_it(tmp_path):
    """The tables and the schema version are created once; whoever loses the race opens what the winner made."""
    context = multiprocessing.get_context("spawn")
    url = f"sqlite:///{tmp_path / 'shared.db'}"
    ready, errors = context.Barrier(4), context.Queue()
    processes = [context.Process(target=_open_when_all_are_ready, args=(url, ready, errors)) for _ in range(4)]
    for process in processes:
        process.start()
    for process in processes:
        process.join(timeout=120)
        assert process.exitcode == 0
    assert errors.empty()
    assert optuna.get_all_study_summaries(url) == []


def test_held_out_plants_are_drawn_around_the_config_when_asked(tmp_path):
    """tune.test_plants: 2: each held-out reference runs on two plants drawn with robust's default variation
    from the held-out seed, each with its own noise seed: the same numbers as those runs made by hand."""
    overrides = [
        "tune.train=[{kind: sine, name: quick, duration_s: 1}]",
        "tune.pieces=1",
        "tune.test_plants=2",
        "references=[{kind: sine, name: held, duration_s: 1.2}]",
    ]
    result = pb.tune(PAPER_CONFIG, methods=["pid"], trials=2, test=["held"], jobs=1, out=tmp_path, overrides=overrides)
    rows = pd.read_csv(result.directory / "comparison.csv")
    test = rows[(rows["set"] == "test") & (rows["gains"] == "paper")].set_index("reference")["rmse_deg"]
    assert list(test.index) == ["held@plant0", "held@plant1"]
    config = load(PAPER_CONFIG, overrides).config
    manifest = json.loads((result.directory / "manifest.json").read_text())
    plants = sample_plants(config.plant, default_variations(), manifest["test_noise_seed"], 2)
    reference = build_reference(config.references[0], config.controller.dt_s, 60.0, ROOT).angle_deg
    by_hand = evaluate([evaluation_task(config.model_copy(update={"plant": p.plant}), Method.PID, reference,
                                        p.noise_seed) for p in plants], 1)  # fmt: skip
    assert list(test) == [o.metrics.rmse_deg for o in by_hand]
    (nominal,) = evaluate([evaluation_task(config, Method.PID, reference, manifest["test_noise_seed"])], 1)
    assert nominal.metrics.rmse_deg not in list(test)
