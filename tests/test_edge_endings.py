"""Edges found by trying the merged tools as a hostile user would: a stop signal that lands after a guarded
loop's last check or after the ending is recorded, what an unfinished directory keeps, model files that are
devices, FIFOs, binary or not invertible, absurd controller inputs, seeds no sampler takes, errors that must
name the layer that gave a value, numbers written with separators, repeated options, API arguments of the
wrong kind, references too short to track, and options that mean something only with another."""

import json
import os
import re
import signal
import subprocess
import sys

import numpy as np
import pandas as pd
import pytest

import pneubend_cli as pb
from pneubend_cli.backends.factory import make_backend
from pneubend_cli.config.controller import Method
from pneubend_cli.config.loading import load_config
from pneubend_cli.control.inverse_feedforward import load_inverse_model
from pneubend_cli.errors import InputError
from pneubend_cli.experiment.endings import prune_unfinished_outputs, recorded
from pneubend_cli.experiment.log_schema import LOG_COLUMNS
from pneubend_cli.experiment.progress import Progress
from pneubend_cli.experiment.run import DirectorySink, execute_run
from pneubend_cli.experiment.stop_signals import StopFlag, Terminated
from pneubend_cli.identification.modelfile import load_model
from pneubend_cli.number_text import number_problem
from pneubend_cli.references.csv_io import read_reference_csv
from pneubend_cli.references.resolve import build_reference, csv_reference_config
from pneubend_cli.report import write_report
from pneubend_cli.text_files import regular_file_size

from conftest import PAPER_CONFIG, pneubend


def test_a_signal_noted_inside_the_guard_is_raised_when_the_guarded_work_ends():
    """Work inside the guard that never calls `check` (a fit's linear solves, say) must not swallow a SIGTERM."""
    with pytest.raises(Terminated):
        with StopFlag():
            os.kill(os.getpid(), signal.SIGTERM)
            np.linalg.solve(np.eye(3), np.ones(3))  # no check() in here
    assert signal.getsignal(signal.SIGTERM) is not None  # the handlers before the guard are back


@pytest.mark.parametrize("kind", ["fifo", "binary", "device"])
def test_a_model_file_must_be_a_regular_utf8_file(tmp_path, kind):
    if kind == "fifo":
        path = tmp_path / "model.json"
        os.mkfifo(path)
    elif kind == "binary":
        path = tmp_path / "model.json"
        path.write_bytes(b"\xff\xfe{\x00}\x00")
    else:
        path = tmp_path / "zero"
        os.symlink("/dev/zero", path)
    with pytest.raises(InputError, match=str(path)):
        load_model(path)


def test_a_model_without_an_inverse_is_bad_input_naming_the_file(tmp_path):
    path = tmp_path / "flat.json"
    path.write_text('{"family": "linear", "parameters": {"gain": 0.0, "offset": 0.0}}')
    with pytest.raises(InputError, match=f"{path}: the model cannot be inverted"):
        load_inverse_model(path)


@pytest.mark.parametrize("reading", [(1e308, 0.0, 0.0), (10.0, -2e4, 0.0), (10.0, 0.0, 2e5), (float("nan"), 0.0, 0.0)])
def test_the_controller_refuses_readings_no_rig_gives_and_keeps_its_state(reading):
    controller = pb.Controller(method="two_dof")
    controller.reset(10.0)
    before = controller.step(10.0, 9.0, 20.0)
    with pytest.raises(ValueError, match="the controller state is unchanged"):
        controller.step(*reading)
    after = controller.step(10.0, 9.0, 20.0)
    assert np.isfinite(after) and 0.0 <= after <= 10.0 and np.isfinite(before)
    with pytest.raises(ValueError):
        controller.reset(float("nan"))


def test_a_seed_beyond_what_the_samplers_take_is_a_config_error():
    with pytest.raises(InputError, match="seed"):
        load_config(PAPER_CONFIG, ["seed=4294967296"])
    assert load_config(PAPER_CONFIG, ["seed=4294967295"]).seed == 2**32 - 1


# --- a stop signal after the ending is recorded: the recorded ending's exit code, no traceback ---------------

LATE_SIGNAL = """
import atexit, os, signal, sys
from pathlib import Path
from pneubend_cli.experiment.endings import recorded
from pneubend_cli.experiment.stop_signals import exit_on_late_signals, raise_on_termination

raise_on_termination()
exit_on_late_signals()
manifest_path = Path(sys.argv[1])
ending, when = sys.argv[2], sys.argv[3]
try:
    with recorded({}, manifest_path):
        if ending == "interrupted":
            raise KeyboardInterrupt
except KeyboardInterrupt:
    pass
if when == "printing":
    os.kill(os.getpid(), signal.SIGTERM)
    print("after the signal")  # not reached: the process ends at the signal
else:
    atexit.register(lambda: os.kill(os.getpid(), signal.SIGHUP))
"""


@pytest.mark.parametrize("ending, code", [("completed", 0), ("interrupted", 130)])
@pytest.mark.parametrize("when", ["printing", "atexit"])
def test_a_signal_after_the_ending_is_recorded_exits_with_its_code(tmp_path, ending, code, when):
    manifest_path = tmp_path / "manifest.json"
    done = subprocess.run(
        [sys.executable, "-c", LATE_SIGNAL, manifest_path, ending, when], capture_output=True, text=True, timeout=120
    )
    assert done.returncode == code, done.stderr
    assert json.loads(manifest_path.read_text())["status"] == ending
    assert "Traceback" not in done.stderr and "after the signal" not in done.stdout
    assert f"after the ending was recorded ({ending}, in {manifest_path}); exit {code}" in done.stderr


def test_a_library_caller_keeps_its_own_signal_handlers_after_an_ending(tmp_path):
    before = signal.getsignal(signal.SIGTERM)
    with recorded({}, tmp_path / "manifest.json"):
        pass
    assert signal.getsignal(signal.SIGTERM) is before


# --- what a directory keeps when its work did not complete ---------------------------------------------------


def _stopped(*_args, **_kwargs):
    raise Terminated(signal.SIGTERM)


def _run(tmp_path, seconds=1.0):
    config = load_config(PAPER_CONFIG, [f"references=[{{kind: sine, name: s, duration_s: {seconds}}}]"])
    reference = build_reference(config.references[0], config.controller.dt_s, 60.0, tmp_path)
    run_dir = tmp_path / "run"
    run_dir.mkdir()
    backend = make_backend(config)
    try:
        execute_run(config, backend, reference, DirectorySink(run_dir))
    finally:
        backend.close()


@pytest.mark.parametrize("where", ["figures", "metrics"])
def test_a_run_stopped_after_its_loop_keeps_its_log_but_no_results(tmp_path, monkeypatch, where):
    import pneubend_cli.experiment.run as run_module

    monkeypatch.setattr(run_module, "write_run_figures" if where == "figures" else "metrics_document", _stopped)
    with pytest.raises(Terminated):
        _run(tmp_path)
    run_dir = tmp_path / "run"
    assert json.loads((run_dir / "manifest.json").read_text())["status"] == "terminated"
    assert sorted(p.name for p in run_dir.iterdir()) == ["config.yaml", "log.csv", "manifest.json"]
    assert len(pd.read_csv(run_dir / "log.csv")) == 501  # every tick of the 1 s reference, at 500 Hz


def test_a_run_stopped_before_its_first_chunk_has_a_log_with_its_header(tmp_path, monkeypatch):
    import pneubend_cli.experiment.run as run_module

    monkeypatch.setattr(run_module, "prepare_loop", _stopped)
    with pytest.raises(Terminated):
        _run(tmp_path)
    log = pd.read_csv(tmp_path / "run" / "log.csv")
    assert log.empty and list(log.columns[: len(LOG_COLUMNS)]) == list(LOG_COLUMNS)


def test_a_compare_stopped_while_writing_its_summary_keeps_only_its_runs(tmp_path, monkeypatch):
    import pneubend_cli.experiment.compare as compare_module

    monkeypatch.setattr(compare_module, "_write_figures", _stopped)  # after summary.csv/md/tex are written
    config = load_config(PAPER_CONFIG, ["references=[{kind: sine, name: s, duration_s: 0.5}]"])
    reference = build_reference(config.references[0], config.controller.dt_s, 60.0, tmp_path)
    backend = make_backend(config)
    with pytest.raises(Terminated):
        compare_module.run_compare(
            config, backend, [(config.references[0], reference)], [Method.PID], tmp_path, Progress()
        )
    backend.close()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["config.yaml", "manifest.json", "s_pid"]
    assert json.loads((tmp_path / "s_pid" / "manifest.json").read_text())["status"] == "completed"


@pytest.mark.parametrize("name", ["metrics.json", "summary.csv", "hysteresis_model.json", "tracking.png", "fit.csv"])
def test_an_unfinished_directory_loses_every_result_file_and_keeps_what_records_it(tmp_path, name):
    kept = ["config.yaml", "first_point_config.yaml", "manifest.json", "log.csv", "partial_summary.csv"]
    for file_name in [*kept, name]:
        (tmp_path / file_name).write_text("x")
    (tmp_path / "a_run").mkdir()
    prune_unfinished_outputs(tmp_path)
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted([*kept, "a_run"])


# --- errors name the layer that gave the value -----------------------------------------------------------------


@pytest.mark.parametrize(
    "params, where",
    [
        ("plant.mechanics.damping_ratio: .inf\n", "params.yaml:1: plant.mechanics.damping_ratio"),
        ("plant:\n  mechanics.damping_ratio: .nan\n", "params.yaml:2: plant.mechanics.damping_ratio"),
        ("controller.outer.pressure_ref_max_kpa: 100\n", "params.yaml:1: controller.outer.pressure_ref_max_kpa"),
        ("plant.sensors.adc_min_v: 20\n", "params.yaml:1: plant.sensors.adc_min_v"),
    ],
)
def test_a_params_file_value_is_blamed_on_the_params_file_line(tmp_path, params, where):
    path = tmp_path / "params.yaml"
    path.write_text(params)
    with pytest.raises(InputError, match=re.escape(f"{path.parent}/{where}")):
        load_config(PAPER_CONFIG, params_files=[path])


@pytest.mark.parametrize(
    "override, field",
    [
        ("identify.max_pressure_kpa=500", "identify.max_pressure_kpa"),
        ("controller.outer.pressure_ref_max_kpa=100", "controller.outer.pressure_ref_max_kpa"),
        ("controller.inner.valve_max_v=4", "controller.inner.valve_max_v"),
        ("daq.input.pressure.channel=0", "daq.input.pressure.channel"),
        ("plant.hysteresis.weights=[1]", "plant.hysteresis.weights"),
        ("references.0.name=short_30s", "references"),
    ],
)
def test_a_rule_across_fields_is_blamed_on_the_option_that_broke_it(override, field):
    if override.startswith("references"):
        override = "references=[{kind: sine, name: a, duration_s: 1}, {kind: sine, name: a, duration_s: 1}]"
    with pytest.raises(InputError) as error:
        load_config(PAPER_CONFIG, [override])
    (line,) = [text.strip() for text in str(error.value).splitlines()[1:]]
    assert line.startswith(f"--set {override}: ") and "(top level)" not in line and str(PAPER_CONFIG) not in line
    assert field.split(".")[-1] in line


def test_a_rule_across_fields_set_in_the_config_names_its_line(tmp_path):
    path = tmp_path / "c.yaml"
    path.write_text("identify:\n  max_pressure_kpa: 300\nreferences:\n  - {kind: sine, name: s, duration_s: 1}\n")
    with pytest.raises(
        InputError, match=re.escape(f"{path}:2: identify.max_pressure_kpa: identify.max_pressure_kpa (300)")
    ):
        load_config(path)


# --- numbers as text: no '_' separators, no base 60 ------------------------------------------------------------


@pytest.mark.parametrize("text", ["1_0", "1_0.5", "+1_2", "1e1_0", "1:30", "0:30.5"])
def test_a_number_with_separators_or_in_base_60_is_refused_everywhere(tmp_path, text):
    assert number_problem(text)
    with pytest.raises(InputError, match="not allowed in a number|base-60"):
        load_config(PAPER_CONFIG, [f"plant.mechanics.damping_ratio={text}"])  # YAML
    with pytest.raises(InputError, match="not allowed in a number|base-60"):
        load_config(PAPER_CONFIG, [f"plant.mechanics.damping_ratio='{text}'"])  # a string for a number field
    csv = tmp_path / "r.csv"
    csv.write_text("t_s,angle_deg\n" + "".join(f"{k * 0.002},10\n" for k in range(20)) + f"0.05,{text}\n")
    with pytest.raises(InputError, match=re.escape(f"{csv}:22: angle_deg: {text!r}")):
        read_reference_csv(csv)


@pytest.mark.parametrize("text", ["10", "-2.5", "1e3", ".5", "nan", "run_1", "12:30 h"])
def test_plain_numbers_and_words_are_not_refused(text):
    assert number_problem(text) is None


@pytest.mark.parametrize(
    "args, option",
    [
        (["run", PAPER_CONFIG, "--seed", "1_0"], "--seed"),
        (["robust", PAPER_CONFIG, "--samples", "1_0"], "--samples"),
        (["emulate-rig", PAPER_CONFIG, "--fault", "stuck", "--fault-after-s", "2_0"], "--fault-after-s"),
        (["identify", PAPER_CONFIG, "--dead-zone-fraction", "0.0_1"], "--dead-zone-fraction"),
        (["identify", PAPER_CONFIG, "--smoothing", "1_0"], "--smoothing"),
    ],
)
def test_a_number_option_with_separators_exits_2_naming_it(args, option):
    done = pneubend(*args)
    assert done.returncode == 2 and option in done.stderr and "'_' is not allowed" in done.stderr, done.stderr
    assert "Traceback" not in done.stderr


# --- a single-valued option given twice ------------------------------------------------------------------------


@pytest.mark.parametrize(
    "args, option",
    [
        (["run", PAPER_CONFIG, "-t", "short_30s", "-t", "long_120s"], "--trajectory"),
        (["run", PAPER_CONFIG, "-m", "pid", "--method", "two_dof"], "--method"),
        (["run", PAPER_CONFIG, "--seed", "1", "--seed", "2"], "--seed"),
        (["compare", PAPER_CONFIG, "--out", "a", "-o", "b"], "--out"),
        (["identify", PAPER_CONFIG, "--backend", "sim", "--backend", "daq"], "--backend"),
        (["robust", PAPER_CONFIG, "-n", "2", "--samples", "3"], "--samples"),
        (["emulate-rig", PAPER_CONFIG, "--fault", "stuck", "--fault", "over-range"], "--fault"),
    ],
)
def test_a_single_valued_option_given_twice_exits_2(args, option):
    done = pneubend(*args)
    assert done.returncode == 2 and f"option {option}" in done.stderr and "more than once" in done.stderr
    assert "Traceback" not in done.stderr


def test_every_command_refuses_a_repeated_single_valued_option():
    from typer.main import get_command

    from pneubend_cli.cli import app

    commands = get_command(app).commands
    singles = 0
    for name, command in commands.items():
        for param in command.params:
            if param.param_type_name == "option" and not (param.multiple or param.count or param.is_flag):
                singles += 1
                with pytest.raises(Exception, match="given more than once"):
                    command.make_context(name, [param.opts[0], "1", param.opts[0], "1"])
    assert singles > 20


# --- the API refuses arguments of the wrong kind as InputError -------------------------------------------------


@pytest.mark.parametrize(
    "call, words",
    [
        (lambda: pb.robust("configs/paper.yaml", samples="3"), "robust: samples='3' is a str; expected a whole number"),
        (lambda: pb.compare(methods="pid"), "compare: methods='pid' is a str; expected a list of"),
        (
            lambda: pb.simulate(overrides={"seed": 3}),
            "simulate: overrides={'seed': 3} is a dict; expected a list of str",
        ),
        (lambda: pb.load_config(overrides="seed=3"), "load_config: overrides='seed=3' is a str"),
        (lambda: pb.simulate(seed=True), "simulate: seed=True is a bool"),
        (lambda: pb.tune(trials=2.5), "tune: trials=2.5 is a float"),
        (lambda: pb.identify(plant=3), "identify: plant=3 is an int"),
        (lambda: pb.load_run(5), "load_run: directory=5 is an int"),
        (lambda: pb.Controller(method=5), "Controller: method=5 is an int"),
        (lambda: pb.simulate(reference=[1, "a"]), "simulate: reference=[1, 'a'] is a list"),
        (lambda: pb.simulate(nonsense=1), "simulate: got an unexpected keyword argument 'nonsense'"),
    ],
)
def test_api_arguments_of_the_wrong_kind_are_input_errors(call, words):
    with pytest.raises(InputError, match=re.escape(words)):
        call()


def test_every_public_api_function_checks_its_arguments():
    for name in ("simulate", "compare", "identify", "tune", "robust", "load_config", "load_run"):
        assert getattr(getattr(pb, name), "__wrapped__", None) is not None, name
    assert pb.Controller.__init__.__wrapped__ and pb.RunResult.save.__wrapped__ and pb.Comparison.save.__wrapped__


def test_the_api_takes_numpy_numbers_and_arrays():
    run = pb.simulate(method="pid", reference=np.full(50, 10.0), seed=np.int64(2))
    assert run.config.seed == 2 and len(run.log) == 50


# --- references too short to track -----------------------------------------------------------------------------


@pytest.mark.parametrize("rows", ["0,10\n1e-9,10\n", "0,10\n0.002,10\n", "0,10\n0.001,10\n0.017,12\n"])
def test_a_csv_reference_shorter_than_ten_ticks_is_refused_naming_the_file(tmp_path, rows):
    csv = tmp_path / "short.csv"
    csv.write_text("t_s,angle_deg\n" + rows)
    with pytest.raises(InputError, match=re.escape(f"{csv}: spans") + ".*a reference needs at least 10 ticks"):
        build_reference(csv_reference_config(csv), 0.002, 60.0, tmp_path)


def test_a_generated_reference_shorter_than_ten_ticks_is_refused_and_ten_are_taken(tmp_path):
    config = load_config(PAPER_CONFIG, ["references=[{kind: sine, name: s, duration_s: 0.01}]"])
    with pytest.raises(InputError, match="reference 's' \\(sine\\): spans 0.01 s, 6 control tick"):
        build_reference(config.references[0], 0.002, 60.0, tmp_path)
    ten = load_config(PAPER_CONFIG, ["references=[{kind: sine, name: s, duration_s: 0.018}]"]).references[0]
    assert build_reference(ten, 0.002, 60.0, tmp_path).angle_deg.size == 10


# --- options that mean something only with another -------------------------------------------------------------


@pytest.mark.parametrize(
    "args, words",
    [
        (["--fault-sensor", "angle"], "--fault-sensor: only with --fault KIND"),
        (["--fault-after-s", "3"], "--fault-after-s: only with --fault KIND"),
        (["--fault", "none", "--fault-sensor", "pressure"], "--fault-sensor: only with --fault KIND"),
    ],
)
def test_emulate_rig_refuses_fault_options_without_a_fault(tmp_path, args, words):
    done = pneubend("emulate-rig", PAPER_CONFIG, "--shm", tmp_path / "shm", *args)
    assert done.returncode == 2 and words in done.stderr and "Traceback" not in done.stderr, done.stderr


def test_identify_refuses_held_out_from_zero_without_from_csv():
    done = pneubend("identify", PAPER_CONFIG, "--held-out-from", "0")
    assert done.returncode == 2 and "--held-out-from: only with --from-csv FILE" in done.stderr


def test_compare_refuses_a_model_no_chosen_method_uses(tmp_path):
    model = tmp_path / "hysteresis_model.json"
    model.write_text("{}")  # refused before the model is read
    done = pneubend("compare", PAPER_CONFIG, "-m", "pid", "--model", model, "--out", tmp_path / "out")
    assert done.returncode == 2 and "only the inverse-model methods use it" in done.stderr, done.stderr
    assert "Traceback" not in done.stderr and not (tmp_path / "out").exists()
    with pytest.raises(InputError, match="methods \\(-m\\) lists none"):
        pb.compare(methods=["two_dof"], model=model)


@pytest.mark.parametrize("kind", ["directory", "missing parent", "parent is a file"])
def test_emulate_rig_names_why_its_shared_file_path_cannot_be_used(tmp_path, kind):
    (tmp_path / "afile").write_text("x")
    shm = {
        "directory": tmp_path,
        "missing parent": tmp_path / "no" / "shm",
        "parent is a file": tmp_path / "afile" / "shm",
    }
    done = pneubend("emulate-rig", PAPER_CONFIG, "--shm", shm[kind])
    reason = {
        "directory": "is not a regular file",
        "missing parent": "does not exist",
        "parent is a file": "does not exist",
    }
    assert done.returncode == 2 and f"--shm {shm[kind]}: " in done.stderr and reason[kind] in done.stderr, done.stderr
    assert not list(tmp_path.glob("*.new"))


# --- message wording -------------------------------------------------------------------------------------------


@pytest.mark.parametrize("what, noun", [("--params file", "a --params file"), ("config", "a config file"),
                                        ("identification CSV", "an identification CSV file")])  # fmt: skip
def test_file_messages_have_one_file_and_the_right_article(tmp_path, what, noun):
    with pytest.raises(InputError, match=re.escape(f"is a directory; expected {noun}")) as error:
        regular_file_size(tmp_path, what)
    assert "file file" not in str(error.value)
    with pytest.raises(InputError, match="not found") as error:
        regular_file_size(tmp_path / "none", what)
    assert "file file" not in str(error.value)


def test_a_report_of_an_identify_directory_is_refused_with_an_article(tmp_path):
    (tmp_path / "manifest.json").write_text('{"kind": "identify", "status": "completed"}')
    with pytest.raises(InputError, match="no report for an identify directory"):
        write_report(tmp_path)
