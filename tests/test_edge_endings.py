"""Edges found by trying the merged tools as a hostile user would: a stop signal that lands after a guarded
loop's last check or after the ending is recorded, what an unfinished directory keeps, model files that are
devices, FIFOs, binary or not invertible, absurd controller inputs, seeds no sampler takes, errors that must
name the layer that gave a value, numbers written with separators, repeated options, API arguments of the
wrong kind, references too short to track, and options that mean something only with another."""

import json
import os
import re
import shutil
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import pneubend_cli as pb
from pneubend_cli.backends.factory import make_backend
from pneubend_cli.config.controller import Method
from pneubend_cli.config.loading import load_config
from pneubend_cli.core.csv_columns import read_numeric_columns, read_numeric_table
from pneubend_cli.core.endings import prune_unfinished_outputs, recorded
from pneubend_cli.core.errors import InputError
from pneubend_cli.core.log_schema import LOG_COLUMNS
from pneubend_cli.core.number_text import number_problem
from pneubend_cli.core.progress import Progress
from pneubend_cli.core.stop_signals import StopFlag, Terminated, signals_held
from pneubend_cli.core.text_files import read_json_object
from pneubend_cli.experiment.run import DirectorySink, execute_run
from pneubend_cli.identification.inverse import load_inverse_model
from pneubend_cli.identification.modelfile import load_model
from pneubend_cli.references.csv_io import read_reference_csv
from pneubend_cli.references.resolve import build_reference, csv_reference_config
from pneubend_cli.report import write_report

from conftest import PAPER_CONFIG, pneubend


def test_a_signal_noted_inside_the_guard_is_raised_when_the_guarded_work_ends():
    """Work inside the guard that never calls `check` (a fit's linear solves, say) must not swallow a SIGTERM."""
    with pytest.raises(Terminated):
        with StopFlag():
            os.kill(os.getpid(), signal.SIGTERM)
            np.linalg.solve(np.eye(3), np.ones(3))  # no check() in here
    assert signal.getsignal(signal.SIGTERM) is not None  # the handlers before the guard are back


def test_a_stop_signal_during_work_after_the_ending_waits_for_that_work():
    """A completed study's report page is finished before a SIGTERM that lands while it is written acts."""
    finished = []

    def raise_terminated(signum, _frame):
        raise Terminated(signum)

    previous = signal.signal(signal.SIGTERM, raise_terminated)
    try:
        with pytest.raises(Terminated):
            with signals_held():
                os.kill(os.getpid(), signal.SIGTERM)
                np.linalg.solve(np.eye(3), np.ones(3))
                finished.append(True)
        assert finished == [True]
    finally:
        signal.signal(signal.SIGTERM, previous)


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
from pneubend_cli.core.endings import recorded
from pneubend_cli.core.stop_signals import exit_on_late_signals, raise_on_termination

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


@pytest.mark.parametrize(
    "text, words",
    [
        ("010", "leading zero"),  # YAML 1.1: octal 8; Python: 10
        ("-007", "write -7"),
        ("00", "write 0"),
        ("0x10", "hexadecimal"),  # YAML 1.1: 16
        ("+0x1F", "hexadecimal"),
        ("0b11", "binary"),  # YAML 1.1: 3
        ("0o17", "octal"),
        ("\u0663", "ASCII"),  # Arabic-Indic three: Python's float reads it as 3.0
        ("\uff11\uff12", "ASCII"),  # full-width 12
    ],
)
def test_a_number_in_another_notation_is_refused_everywhere(tmp_path, text, words):
    """The YAML reader, a string for a number field, a CSV cell and a number option: one rule."""
    assert words in number_problem(text)
    if text.isascii():
        with pytest.raises(InputError, match=re.escape(words)):
            load_config(PAPER_CONFIG, [f"seed={text}"])  # YAML
    with pytest.raises(InputError, match=re.escape(words)):
        load_config(PAPER_CONFIG, [f"plant.mechanics.damping_ratio='{text}'"])
    csv = tmp_path / "r.csv"
    csv.write_text("t_s,angle_deg\n" + "".join(f"{k * 0.002},10\n" for k in range(20)) + f"0.05,{text}\n")
    with pytest.raises(InputError, match=re.escape(f"{csv}:22: angle_deg: {text!r}")):
        read_reference_csv(csv)


def test_a_number_option_in_another_notation_exits_2_naming_it():
    done = pneubend("run", PAPER_CONFIG, "--seed", "010")
    assert done.returncode == 2 and "--seed '010': a whole number with a leading zero" in done.stderr, done.stderr


@pytest.mark.parametrize("text", ["yes", "no", "on", "off", "true", "False"])
@pytest.mark.parametrize("field", ["seed", "plant.mechanics.damping_ratio", "plant.hysteresis.band_fractions"])
def test_a_boolean_is_never_a_number(text, field):
    value = f"[0.2, {text}, 0.7, 0.9]" if field.endswith("fractions") else text
    with pytest.raises(InputError, match=f"{field}: (True|False) is a boolean, not a number"):
        load_config(PAPER_CONFIG, [f"{field}={value}"])


@pytest.mark.parametrize(
    "text", ["10", "-2.5", "1e3", ".5", "nan", "run_1", "12:30 h", "0", "-0", "0.5", "00.5", "0e5"]
)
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


# --- a single-valued option given twice ------------------------------------------------------------------------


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
    assert done.returncode == 2 and words in done.stderr, done.stderr


def test_identify_refuses_held_out_from_zero_without_from_csv():
    done = pneubend("identify", PAPER_CONFIG, "--held-out-from", "0")
    assert done.returncode == 2 and "--held-out-from: only with --from-csv FILE" in done.stderr


def test_compare_refuses_a_model_no_chosen_method_uses(tmp_path):
    model = tmp_path / "hysteresis_model.json"
    model.write_text("{}")  # refused before the model is read
    done = pneubend("compare", PAPER_CONFIG, "-m", "pid", "--model", model, "--out", tmp_path / "out")
    assert done.returncode == 2 and "only the inverse-model methods use it" in done.stderr, done.stderr
    assert not (tmp_path / "out").exists()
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


# --- JSON read strictly, by every reader ---------------------------------------------------------------------


@pytest.mark.parametrize(
    "text, message",
    [
        ('{"rmse_deg": NaN}', r"x.json:1:14: thing is not strict JSON: NaN is not a number"),
        ('{"a": 1,\n "b": [0, -Infinity]}', r"x.json:2:11: thing is not strict JSON: -Infinity is not a number"),
        ('{"a": Infinity}', r"x.json:1:7: thing is not strict JSON: Infinity"),
        ('{"status": "completed", "status": "fault"}', r"x.json: thing is not strict JSON: key 'status' given twice"),
        ('{"a": {"k": 1, "k": 2}}', r"key 'k' given twice in one object"),
        ('{"a": 1,}', r"x.json:1:9: thing is not valid JSON"),
        ("", r"x.json:1:1: thing is not valid JSON"),
        ("NaN", r"x.json:1:1: thing is not strict JSON: NaN"),
        ("[1]", r"x.json: thing is not a JSON object \(got list\)"),
        ('"completed"', r"x.json: thing is not a JSON object \(got str\)"),
        ('{"seed": ' + "9" * 5000 + "}", r"x.json: thing holds a whole number too long to be read"),
        ('{"a": ' + "[" * 100_000 + "]" * 100_000 + "}", r"x.json: thing nests its objects or lists too deep"),
    ],
)
def test_json_is_read_strictly(tmp_path, text, message):
    path = tmp_path / "x.json"
    path.write_text(text)
    with pytest.raises(InputError, match=message):
        read_json_object(path, "thing")


def test_null_and_a_key_repeated_in_sibling_objects_are_strict_json(tmp_path):
    path = tmp_path / "x.json"
    path.write_text('{"a": {"k": 1}, "b": {"k": null}, "note": "NaN in a string"}')
    assert read_json_object(path, "thing") == {"a": {"k": 1}, "b": {"k": None}, "note": "NaN in a string"}


def _readers(directory: Path) -> dict:
    """Every reader of a saved JSON file, each on `directory` (a saved run, its metrics and manifest)."""
    from pneubend_cli.plots.saved import regenerate_figures

    return {
        "plot": lambda: regenerate_figures([directory], ["all"], directory / "figs", "png"),
        "report": lambda: write_report(directory),
        "load_run": lambda: pb.load_run(directory),
        "model": lambda: load_model(directory / "manifest.json"),
    }


@pytest.mark.parametrize("reader", ["plot", "report", "load_run", "model"])
@pytest.mark.parametrize(
    "make, message",
    [
        (lambda path: os.mkfifo(path), "not a regular file"),  # would block a reader forever
        (lambda path: path.write_text('{"status": "completed", "seed": NaN}'), "NaN is not a number"),
        (lambda path: path.write_text('{"status": "completed", "status": "fault"}'), "key 'status' given twice"),
        (lambda path: path.write_bytes(b'{"status": "\xff"}'), "not UTF-8 text"),
    ],
    ids=["fifo", "nan", "duplicate-key", "not-utf8"],
)
def test_every_json_reader_reads_through_the_strict_reader(tmp_path, reader, make, message):
    make(tmp_path / "manifest.json")
    (tmp_path / "metrics.json").write_text('{"rmse_deg": 1.0}')
    with pytest.raises(InputError, match=message):
        _readers(tmp_path)[reader]()


@pytest.mark.parametrize("name", ["summary.csv", "config.yaml"])
def test_a_report_reads_its_tables_and_config_through_the_one_reader(compare_dir, tmp_path, name):
    """A FIFO in place of a compare's summary or config is refused (it would block), not opened."""
    directory = shutil.copytree(compare_dir, tmp_path / compare_dir.name)
    (directory / name).unlink()
    os.mkfifo(directory / name)
    with pytest.raises(InputError, match=f"{name}: not a regular file"):
        write_report(directory)


# --- CSV headers -----------------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "header, message",
    [
        ("t_s,t_s,angle_deg", r":1: column\(s\) 't_s' named more than once"),
        ("t_s,angle_deg,angle_deg", r"'angle_deg' named more than once"),
        (" t_s,t_s ,angle_deg", r"'t_s' named more than once"),
        ("", r":1: the first line is empty"),
    ],
)
def test_a_csv_header_must_name_each_column_once(tmp_path, header, message):
    path = tmp_path / "r.csv"
    width = len(header.split(","))
    path.write_text(header + "\n" + "".join(",".join([f"{k * 0.002}"] * width) + "\n" for k in range(20)))
    with pytest.raises(InputError, match=message):
        read_numeric_columns(path, ["t_s", "angle_deg"], increasing="t_s")
    with pytest.raises(InputError, match=message):
        read_numeric_table(path, "log")


def test_trailing_commas_in_a_csv_header_are_no_repeated_columns(tmp_path):
    path = tmp_path / "r.csv"
    path.write_text("t_s,angle_deg,,\n" + "".join(f"{k * 0.002},10,,\n" for k in range(20)))
    columns, _ = read_numeric_columns(path, ["t_s", "angle_deg"], increasing="t_s")
    assert columns["angle_deg"].tolist() == [10.0] * 20


# --- the API's out, arrays, a scheduler's address ----------------------------------------------------------------


@pytest.mark.parametrize("out", ["", "  "])
def test_an_empty_out_is_refused_by_the_api_as_by_the_command_line(tmp_path, out, monkeypatch):
    monkeypatch.chdir(tmp_path)
    for call in (
        lambda: pb.identify(PAPER_CONFIG, out=out),
        lambda: pb.tune(PAPER_CONFIG, methods=["pid"], trials=1, out=out),
        lambda: pb.robust(PAPER_CONFIG, samples=2, methods=["pid"], out=out),
    ):
        with pytest.raises(InputError, match="out '.*': empty path"):
            call()
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("address", ["bogus", "tcp://node1", "tcp://node1:0", "tcp://node1:99999", "inproc://x", ""])
def test_a_malformed_scheduler_address_is_refused_before_any_client(address):
    from pneubend_cli.experiment.workers import DaskRunner

    with pytest.raises(InputError, match="expected tcp://HOST:PORT"):
        DaskRunner(address)


# --- one CSV spelled two ways, a huge CSV time, a closed standard output -------------------------------------


def test_one_csv_named_by_two_spellings_runs_once(tmp_path, monkeypatch):
    from pneubend_cli.references.resolve import select_references

    monkeypatch.chdir(tmp_path)
    path = tmp_path / "r.csv"
    path.write_text("t_s,angle_deg\n" + "".join(f"{k * 0.002},10\n" for k in range(20)))
    (tmp_path / "x").mkdir()
    chosen = select_references([], tmp_path, ["r.csv", "./r.csv", str(path), str(tmp_path / "x" / ".." / "r.csv")])
    assert [(r.name, r.path) for r in chosen] == [("r", path)]


def test_a_csv_time_past_any_tick_count_is_refused_without_a_numeric_warning(tmp_path):
    path = tmp_path / "r.csv"
    path.write_text("t_s,angle_deg\n0,10\n1e308,10\n")
    done = pneubend("run", PAPER_CONFIG, "-t", path, "--out", tmp_path / "out")
    assert done.returncode == 2 and "1e+308 s at 500 Hz is inf ticks, more than the limit" in done.stderr
    assert "warning" not in done.stderr and not (tmp_path / "out").exists()


def test_a_closed_standard_output_does_not_change_how_a_command_ends(tmp_path):
    """`pneubend run ... | true`: the reader leaves before the summary is printed; the run still ends completed, 0."""
    config = tmp_path / "c.yaml"
    config.write_text("references:\n  - {kind: sine, name: s5, duration_s: 0.2}\n")
    process = subprocess.Popen(
        [sys.executable, "-m", "pneubend_cli", "run", str(config), "-m", "pid", "--out", str(tmp_path / "out")],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    process.stdout.close()  # before the process has printed anything
    stderr = process.stderr.read()
    assert process.wait(timeout=300) == 0, stderr
    assert "standard output was closed by its reader" in stderr and "Traceback" not in stderr
    (run_dir,) = (tmp_path / "out").iterdir()
    assert json.loads((run_dir / "manifest.json").read_text())["status"] == "completed"


# --- a plant section that is no mapping, one path set twice in one layer -----------------------------------------


@pytest.mark.parametrize("plant", ["[1]", "3", "'valve'", "[{valve: {}}]"])
def test_a_plant_fragment_whose_plant_is_no_mapping_is_bad_input_naming_it(tmp_path, plant):
    fragment = tmp_path / "fit.yaml"
    fragment.write_text(f"# fitted\nplant: {plant}\n")
    with pytest.raises(InputError, match=re.escape(f"{fragment}:2: plant: expected a mapping of plant sections")):
        load_config(PAPER_CONFIG, plant_fragments=[fragment])


def test_a_config_whose_plant_is_no_mapping_is_named_when_a_fragment_merges_over_it(tmp_path):
    config = tmp_path / "c.yaml"
    config.write_text("seed: 0\nplant: [1, 2]\nreferences:\n  - {kind: sine, name: s5, duration_s: 0.2}\n")
    fragment = tmp_path / "fit.yaml"
    fragment.write_text("plant:\n  valve: {neutral_v: 5}\n")
    with pytest.raises(
        InputError, match=re.escape(f"{config}:2: plant: expected a mapping of plant sections, got list")
    ):
        load_config(config, plant_fragments=[fragment])


@pytest.mark.parametrize(
    "params, lines",
    [
        ("controller.method: pid\ncontroller:\n  method: ff_static\n", "1 and 3"),
        ("controller:\n  outer.kp_kpa_per_deg: 0.2\ncontroller.outer:\n  kp_kpa_per_deg: 0.3\n", "2 and 4"),
    ],
)
def test_a_params_file_setting_one_path_twice_names_both_lines(tmp_path, params, lines):
    path = tmp_path / "best.yaml"
    path.write_text(params)
    with pytest.raises(InputError, match=re.escape(f"{path}: ") + r"controller\.\S+ is set twice \(lines " + lines):
        load_config(PAPER_CONFIG, params_files=[path])


def test_an_override_of_one_path_twice_is_refused_and_of_a_sub_path_is_layered():
    with pytest.raises(InputError, match=r"seed is set 2 times by the options \(seed=1, seed=2\)"):
        load_config(PAPER_CONFIG, ["seed=1", "seed=2"])
    config = load_config(
        PAPER_CONFIG, ["controller.outer={kp_kpa_per_deg: 0.2}", "controller.outer.ki_kpa_per_deg_s=0"]
    )
    assert (config.controller.outer.kp_kpa_per_deg, config.controller.outer.ki_kpa_per_deg_s) == (0.2, 0.0)


# --- distributions whose draws overflow, an empty study name ---------------------------------------------------


@pytest.mark.parametrize(
    "dist",
    ["lognormal(1e308,1e308)", "lognormal(700,1)", "lognormal(1,100)", "normal(1e308,1e307)", "normal(1e400,1)",
     "uniform(-1e308,1e308)", "uniform(0,1e400)"],
)  # fmt: skip
def test_a_distribution_whose_draws_overflow_is_bad_input(dist):
    from pneubend_cli.experiment.variation import parse_variation

    with pytest.raises(InputError, match="reach past the largest float"):
        parse_variation(f"plant.mechanics.damping_ratio={dist}")


@pytest.mark.parametrize(
    "dist", ["lognormal(-800,1)", "lognormal(600,10)", "normal(1e300,1e298)", "uniform(-1e307,1e307)"]
)
def test_a_wide_distribution_with_finite_draws_is_taken(dist):
    from pneubend_cli.experiment.variation import parse_variation

    distribution = parse_variation(f"plant.mechanics.damping_ratio={dist}").distribution
    draws = [distribution.draw(np.random.default_rng(seed), 1.0) for seed in range(200)]
    assert all(np.isfinite(draws))


def test_an_empty_study_name_is_refused_not_taken_for_the_default():
    with pytest.raises(InputError, match="--study '': expected 1-100 letters"):
        pb.tune(PAPER_CONFIG, methods=["pid"], trials=1, study="")


def test_a_robust_study_past_the_confirmation_size_needs_yes_as_a_sweep_does(tmp_path):
    """The command line asks for --yes (the library asks nothing: it refuses only past its limit, test_api)."""
    done = pneubend("robust", PAPER_CONFIG, "--samples", "401", "-t", "short_30s", "--out", tmp_path)
    assert done.returncode == 2 and "robust of 2005 runs (more than 2000): pass --yes" in done.stderr, done.stderr
    assert not list(tmp_path.iterdir())


def _model_with(path: Path, source: Path, **changes) -> Path:
    """A copy of the model file `source` with `changes` applied to its parameters (a key None: removed)."""
    content = json.loads(source.read_text())
    for key, value in changes.items():
        if key == "has_inverse":
            content[key] = value
            continue
        where = content["parameters"]
        *parents, leaf = key.split("__")
        for parent in parents:
            where = where[parent]
        where.pop(leaf) if value is None else where.__setitem__(leaf, value)
    path.write_text(json.dumps(content))
    return path


@pytest.mark.parametrize(
    "changes, message",
    [({"damping_ratio": "x"}, r"parameters.damping_ratio: .*\(got 'x'\)"),
     ({"pressure_offset": True}, r"parameters.pressure_offset: .*\(got True\)"),
     ({"hysteresis__weights": [1, None]}, r"parameters.hysteresis.weights.1: "),
     ({"damping_ratio": -1.0}, r"damping_ratio must be above 0 \(got -1.0\)"),
     ({"natural_frequency_hz": 0}, r"natural_frequency_hz must be above 0"),
     ({"hysteresis__angle_gain_deg_per_kpa": -2.0}, r"angle_gain_deg_per_kpa: Input should be greater than 0"),
     ({"bogus": 1.0}, r"parameters.bogus: "),
     ({"pressure_offset": None}, r"parameters.pressure_offset: "),
     ({"has_inverse": False}, r"has_inverse is False, but the twin family has inverse")],
)  # fmt: skip
def test_a_model_files_parameters_are_checked_as_the_family_needs_them(tmp_path, twin_model_file, changes, message):
    """Types, ranges and names, each at its path: a model reaches compiled code only as numbers it can take."""
    assert load_model(twin_model_file)[0].family == "twin"
    with pytest.raises(InputError, match=message):
        load_model(_model_with(tmp_path / "m.json", twin_model_file, **changes))
