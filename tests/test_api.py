"""The Python API (`import pneubend_cli`): in-memory runs equal the command line's, the Controller equals
the experiment loop, saved results read back, and bad input is named. Its docstring examples run here too."""

import ast
import doctest
import importlib
import inspect
import json
import math
import re
import subprocess
import sys

import numpy as np
import pandas as pd
import pytest
import yaml

import pneubend_cli as pb
from pneubend_cli.backends.sim import SimBackend
from pneubend_cli.config.controller import PAPER_METHODS
from pneubend_cli.core.errors import InputError
from pneubend_cli.core.log_schema import LOG_COLUMNS
from pneubend_cli.references.csv_io import write_reference_csv
from pneubend_cli.references.generators import generate

from conftest import PAPER_CONFIG, ROOT, only_dir, pneubend

DT_S = 0.002
# A 2 s rise and fall, 5 -> 25 -> 5 deg: U-turns for the tuner, short enough to run often.
WAVE_DEG = 15.0 - 10.0 * np.cos(np.pi * np.arange(1000) * DT_S)
API_MODULES = ("configs", "simulation", "results", "study_results", "controller", "studies", "logs")


@pytest.mark.parametrize("method", [m.value for m in PAPER_METHODS])
def test_the_controller_stepped_against_the_twin_gives_simulates_log_bit_for_bit(method):
    """The Controller in a plain Python loop around the twin, tick by tick, builds the log row by row from
    `.last`; it equals the log of `simulate` (the compiled loop), every column, exactly."""
    seed = 11
    run = pb.simulate(method=method, reference=WAVE_DEG, seed=seed)
    config = run.config
    controller = pb.Controller(config, method=method)
    twin = SimBackend(config.plant, controller.dt_s)
    reading = twin.reset(seed)
    controller.reset(WAVE_DEG[0])
    rows = []
    for k, ref_deg in enumerate(WAVE_DEG):
        valve_v = controller.step(ref_deg, reading.angle_deg, reading.pressure_kpa)
        out = controller.last
        row = [k * controller.dt_s, ref_deg, out.thd1_deg_s, out.thd2_deg_s2, reading.angle_deg,
               ref_deg - reading.angle_deg, reading.pressure_kpa, out.pressure_ref_kpa, out.dp_ff_kpa,
               out.dp_fb_kpa, valve_v, out.kp_fb, out.kff, out.direction]  # fmt: skip
        reading = twin.step(valve_v)
        rows.append(row + list(twin.extra_values()))
    stepped = np.array(rows)
    assert list(run.log.columns) == list(LOG_COLUMNS + SimBackend.extra_columns)
    assert np.array_equal(stepped, run.log.to_numpy())
    assert run.log["valve_v"].std() > 0.1  # the loop did work: the valve moved


def test_the_controller_refuses_a_method_that_needs_the_reference_in_advance():
    with pytest.raises(InputError, match="needs the reference in advance"):
        pb.Controller(method="inverse_model")


def test_reset_restarts_the_controller_exactly():
    controller = pb.Controller(method="two_dof")

    def drive() -> list[tuple[float, float]]:
        return [(controller.step(r, r - 1.0, 10.0), controller.last.kp_fb) for r in WAVE_DEG]

    first = drive()
    controller.reset()
    assert first == drive()
    assert max(kp for _, kp in first) > 0.1  # the adaptive gain moved, and reset brought it back
    with pytest.raises(ValueError, match="angle_deg = nan"):
        controller.step(10.0, math.nan, 0.0)


def test_a_saved_result_is_the_run_directory_pneubend_run_writes(tmp_path):
    """Same config, method, reference and seed: simulate().save() and `pneubend run` write the same log.csv
    (byte for byte), metrics.json, config.yaml, manifest fields and figures."""
    csv = tmp_path / "wave.csv"
    write_reference_csv(csv, np.arange(WAVE_DEG.size) * DT_S, WAVE_DEG)
    done = pneubend("run", PAPER_CONFIG, "-m", "ff_adaptive", "-t", csv, "--seed", "4", "--out", tmp_path / "cli")
    assert done.returncode == 0, done.stderr
    cli_dir = only_dir(tmp_path / "cli")
    run = pb.simulate(PAPER_CONFIG, method="ff_adaptive", reference=csv, seed=4)
    saved = run.save(tmp_path / "api")
    assert sorted(p.name for p in saved.iterdir()) == sorted(p.name for p in cli_dir.iterdir())
    assert (saved / "log.csv").read_bytes() == (cli_dir / "log.csv").read_bytes()
    assert (saved / "metrics.json").read_text() == (cli_dir / "metrics.json").read_text()
    assert (saved / "config.yaml").read_text() == (cli_dir / "config.yaml").read_text()
    api_manifest, cli_manifest = (json.loads((d / "manifest.json").read_text()) for d in (saved, cli_dir))
    assert api_manifest.keys() == cli_manifest.keys()
    same = ("status", "method", "reference", "reference_source", "seed", "backend", "ticks_logged", "version")
    assert {k: api_manifest[k] for k in same} == {k: cli_manifest[k] for k in same}
    # And the metrics are the log's own, computed here independently.
    error = run.log["ref_deg"] - run.log["angle_deg"]
    assert run.metrics.rmse_deg == pytest.approx(math.sqrt(np.mean(error**2)), rel=1e-12)
    assert run.metrics.e_abs_ave_pct == pytest.approx(np.mean(np.abs(error)) / np.mean(WAVE_DEG) * 100, rel=1e-12)


def test_load_run_reads_a_run_back_and_its_saved_config_runs_again(tmp_path):
    run = pb.simulate(method="pid", reference=WAVE_DEG, seed=2)
    saved = run.save(tmp_path / "run", figures=False)
    back = pb.load_run(saved)
    assert back.metrics == run.metrics and back.config == run.config.model_copy(
        update={"references": back.config.references}
    )
    assert back.log.drop(columns="t_s").equals(run.log.drop(columns="t_s"))
    assert np.allclose(back.log["t_s"], run.log["t_s"], rtol=0, atol=1e-12)
    assert back.log.attrs["units"]["kff"] == "kPa s/deg"
    html = run._repr_html_()
    assert "RMSE [deg]" in html and f"<td>{run.metrics.rmse_deg:.3g}</td>" in html
    # The array reference was saved beside the config, which names it: the saved config alone reruns the run.
    again = pb.simulate(saved / "config.yaml")
    assert again.log.equals(run.log)


def test_a_comparison_saves_the_compare_directory_and_loads_back(tmp_path):
    comparison = pb.compare(methods=["pid", "two_dof"], references=[WAVE_DEG], seed=5)
    table = comparison.table
    assert table["method"].tolist() == ["pid", "two_dof"]
    for (_, method), run in comparison.runs.items():
        assert run.log.equals(pb.simulate(method=method, reference=WAVE_DEG, seed=5).log)
    assert table.loc[1, "rmse_deg"] < table.loc[0, "rmse_deg"]  # the adaptive 2DoF tracks the wave better
    saved = comparison.save(tmp_path / "cmp")
    assert {"summary.csv", "summary.md", "summary.tex", "report.html", "tracking_array.png"} <= {
        p.name for p in saved.iterdir()
    }
    summary = pd.read_csv(saved / "summary.csv")
    assert np.array_equal(summary["rmse_deg"], table["rmse_deg"])
    back = pb.load_run(saved)
    assert isinstance(back, pb.Comparison) and back.table.equals(table)
    assert "<table>" in comparison._repr_html_() and "2DoF" in comparison._repr_html_()


def test_no_config_means_the_paper_defaults_and_the_shipped_references():
    config = pb.load_config()
    shipped = yaml.safe_load((ROOT / "trajectories" / "shipped.yaml").read_text())["references"]
    assert [r.model_dump(mode="json") for r in config.references] == [
        pb.load_config({"references": shipped}).references[i].model_dump(mode="json") for i in range(2)
    ]
    assert config.model_dump(exclude={"references"}) == pb.load_config(PAPER_CONFIG).model_dump(exclude={"references"})
    for reference in config.references:  # the generators give the shipped CSVs (written to 6 decimals)
        csv = pd.read_csv(ROOT / "trajectories" / f"{reference.name}.csv")
        assert np.allclose(generate(reference, DT_S), csv["angle_deg"], rtol=0, atol=5e-7)


@pytest.mark.parametrize(
    ("call", "where"),
    [
        (lambda: pb.simulate(reference=np.array([10.0, 70.0])), r"reference\[1\]"),
        (lambda: pb.simulate(reference="no_such"), "'no_such'"),
        (lambda: pb.simulate(method="pd"), "method 'pd'"),
        (lambda: pb.simulate(seed=-1), "seed=-1"),
        (lambda: pb.simulate(overrides=["controller.sample_rate_hz=abc"]), "controller.sample_rate_hz"),
        (lambda: pb.load_config("missing.yaml"), "missing.yaml"),
        (lambda: pb.Controller(method="nope"), "method 'nope'"),
        (lambda: pb.compare(methods=[]), "methods"),
    ],
)
def test_bad_input_is_named(call, where):
    with pytest.raises(InputError, match=where):
        call()


@pytest.mark.parametrize(
    ("call", "where"),
    [
        (lambda out: pb.robust(PAPER_CONFIG, samples="3", out=out), "robust: samples='3'"),
        (lambda out: pb.compare(methods="pid", out=out), "compare: methods='pid'"),  # a text is no list of names
        (lambda out: pb.simulate(overrides={"seed": 3}, out=out), "simulate: overrides="),
        (lambda out: pb.load_config(overrides="seed=3"), "load_config: overrides='seed=3'"),
        (lambda out: pb.simulate(seed=True, out=out), "simulate: seed=True"),  # a bool is no number
        (lambda out: pb.tune(trials=2.5, out=out), "tune: trials=2.5"),
        (lambda out: pb.identify(plant=3, out=out), "identify: plant=3"),
        (lambda out: pb.load_run(5), "load_run: directory=5"),  # by position, named
        (lambda out: pb.Controller(method=5), "Controller: method=5"),
        (lambda out: pb.simulate(reference=[1, "a"], out=out), "simulate: reference="),
        (lambda out: pb.simulate(reference=[10**400, 1.0] * 10, out=out), "simulate: reference="),  # beyond a float
        (lambda out: pb.simulate(nonsense=1, out=out), "simulate: nonsense=1"),
        (lambda out: pb.robust(out=out), "robust: samples"),  # missing
        (lambda out: pb.simulate(reference=np.ones(50, dtype=bool), out=out), "reference: an array of bool"),
        (lambda out: pb.simulate(reference=np.ones(50, dtype=complex), out=out), "reference: an array of complex"),
        (lambda out: pb.load_log(pd.DataFrame(), columns=3), "load_log: columns=3"),
        (lambda out: pb.simulate(reference=np.ones(50, dtype=str), out=out), "reference: an array of <U"),
        (lambda out: pb.simulate(reference=np.ones(50, dtype=object), out=out), "reference: an array of object"),
    ],
)
def test_an_argument_of_the_wrong_kind_is_refused_naming_it_before_anything_is_written(call, where, tmp_path):
    with pytest.raises(InputError, match=re.escape(where)):
        call(tmp_path / "out")
    assert not (tmp_path / "out").exists()


def test_every_public_function_validates_its_arguments():
    for name in ("simulate", "compare", "identify", "tune", "robust", "load_config", "load_run", "load_log",
                 "import_logs"):  # fmt: skip
        assert getattr(getattr(pb, name), "__wrapped__", None) is not None, name
    for method in (pb.Controller.__init__, pb.Controller.step, pb.Controller.reset, pb.RunResult.save,
                   pb.Comparison.save, pb.IdentifyResult.save, pb.TuneResult.save, pb.RobustResult.save):  # fmt: skip
        assert method.__wrapped__, method


def test_numpy_numbers_are_taken_as_the_numbers_they_hold():
    run = pb.simulate(method="pid", reference=np.full(50, 10.0), seed=np.int64(2))
    assert run.config.seed == 2 and len(run.log) == 50
    controller, reference = pb.Controller(method="two_dof"), pb.Controller(method="two_dof")
    assert controller.step(np.float32(10.0), np.int64(9), 30) == reference.step(10.0, 9.0, 30.0)


def test_saving_into_a_non_empty_directory_is_refused(tmp_path):
    (tmp_path / "taken").mkdir()
    (tmp_path / "taken" / "file").write_text("x")
    run = pb.simulate(method="pid", reference=WAVE_DEG[:10])
    with pytest.raises(InputError, match="not an empty directory"):
        run.save(tmp_path / "taken")
    with pytest.raises(InputError, match="figure kind 'nope'"):
        run.plot("nope")


def test_importing_the_package_loads_no_heavy_library_and_names_load_on_use():
    probe = (
        "import sys, json, pneubend_cli as pb\n"
        "before = [m for m in ('numba', 'pandas', 'matplotlib', 'numpy') if m in sys.modules]\n"
        "pb.load_config\n"
        "print(json.dumps([before, sorted(pb.__all__), 'numba' in sys.modules]))"
    )
    done = subprocess.run([sys.executable, "-c", probe], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    before, names, numba_after_config = json.loads(done.stdout)
    assert before == [] and not numba_after_config
    assert {"simulate", "compare", "identify", "tune", "robust", "load_config", "load_run", "Controller"} <= set(names)


@pytest.mark.parametrize("module", ["pneubend_cli", *(f"pneubend_cli.api.{m}" for m in API_MODULES)])
def test_the_docstring_examples_run(module, monkeypatch):
    monkeypatch.chdir(ROOT)  # the examples name configs/paper.yaml
    results = doctest.testmod(importlib.import_module(module), optionflags=doctest.ELLIPSIS)
    assert results.failed == 0


def test_every_public_name_has_parameters_returns_and_examples():
    for name in pb.__all__:
        value = getattr(pb, name)
        if name in ("Method", "ExperimentConfig", "TrackingMetrics", "InputError", "RigFault", "Diverged"):
            # re-exported models and errors
            continue
        doc = value.__doc__ or ""
        assert "Examples" in doc, name
        if callable(value) and not isinstance(value, type):
            assert "Parameters" in doc and "Returns" in doc, name


def test_every_public_name_is_imported_where_static_tools_read_it():
    """The ``TYPE_CHECKING`` block of the package's ``__init__`` (what IDEs and type checkers read) imports
    exactly ``__all__``, each from the module it loads from at run time."""
    tree = ast.parse((ROOT / "pneubend_cli" / "__init__.py").read_text())
    (block,) = [node for node in tree.body if isinstance(node, ast.If) and ast.unparse(node.test) == "TYPE_CHECKING"]
    static = {alias.asname: node.module for node in block.body if isinstance(node, ast.ImportFrom)
              for alias in node.names}  # fmt: skip
    assert all(alias.name == alias.asname for node in block.body if isinstance(node, ast.ImportFrom)
               for alias in node.names)  # fmt: skip
    assert static == pb._SOURCES and sorted(static) == sorted(pb.__all__)
    for name, module in static.items():
        assert getattr(pb, name) is getattr(importlib.import_module(module), name)
    assert {"Diverged", "RigFault", "InputError", "IdentifyResult", "TuneResult", "RobustResult"} <= set(pb.__all__)


API_FUNCTIONS = ("simulate", "compare", "identify", "tune", "robust")


def test_every_function_takes_the_shared_arguments_the_same_way():
    """``config`` first, None the paper's; ``seed``, ``jobs``, ``out``, ``progress`` keyword-only with one
    default each wherever they appear; a return annotation on every function; no ``yes``."""
    shared = {"config": None, "seed": None, "jobs": None, "out": None, "progress": False}
    seen = set()
    for name in (*API_FUNCTIONS, "load_config"):
        signature = inspect.signature(getattr(pb, name))
        parameters = signature.parameters
        assert next(iter(parameters)) == "config", name
        assert signature.return_annotation is not inspect.Signature.empty, name
        assert "yes" not in parameters, name
        for argument, default in shared.items():
            if argument in parameters:
                seen.add(argument)
                assert parameters[argument].default == default, (name, argument)
    assert seen == set(shared)
    assert (
        inspect.signature(pb.robust).parameters["methods"].annotation
        == inspect.signature(pb.compare).parameters["methods"].annotation
    )


def test_every_result_type_has_one_shape():
    """Each result type has ``directory``, ``table``, ``units``, ``to_pandas``, ``plot`` and ``save``; the run
    and the comparison of the same runs give the same table rows."""
    for result_type in (pb.RunResult, pb.Comparison, pb.IdentifyResult, pb.TuneResult, pb.RobustResult):
        members = {*dir(result_type), *getattr(result_type, "__dataclass_fields__", {})}
        assert {"table", "units", "to_pandas", "plot", "save"} <= members, result_type
        assert "directory" in members or "directory" in inspect.signature(result_type).parameters, result_type
    comparison = pb.compare(methods=["pid", "two_dof"], references=[WAVE_DEG])
    table = comparison.table
    for (reference, method), run in comparison.runs.items():
        assert isinstance(run.table, pd.DataFrame) and list(run.table.columns) == list(table.columns)
        row = table[(table["reference"] == reference) & (table["method"] == method)]
        assert row.reset_index(drop=True).equals(run.table)
        assert run.table["rmse_deg"].iloc[0] == run.metrics.rmse_deg
    logs = comparison.to_pandas()
    assert list(logs.columns[:2]) == ["reference", "method"] and len(logs) == 2 * WAVE_DEG.size
    assert {comparison.units[c] for c in ("rmse_deg", "angle_deg", "e_abs_ave_pct")} == {"deg", "%"}


def test_robust_takes_a_config_as_every_function_does_and_refuses_past_its_limit_naming_it(tmp_path):
    """A mapping config runs (no file needed); a study past the run limit is refused by the library with the
    limit named and nothing written, without any confirmation flag."""
    config = {"references": [{"kind": "sine", "name": "s1", "duration_s": 1}]}
    result = pb.robust(config, samples=2, methods=[pb.Method.PID], jobs=1, out=tmp_path / "ok")
    assert isinstance(result, pb.RobustResult) and result.directory.parent == tmp_path / "ok"
    assert result.table[["reference", "method"]].values.tolist() == [["s1", "pid"]]
    assert len(result.to_pandas()) == 2 and (result.directory / "summary.md").is_file()
    copy = result.save(tmp_path / "copy")  # a study's directory, copied file for file
    assert sorted(p.name for p in copy.iterdir()) == sorted(p.name for p in result.directory.iterdir())
    assert (copy / "samples.csv").read_bytes() == (result.directory / "samples.csv").read_bytes()
    with pytest.raises(InputError, match=str(copy)):
        result.save(copy)
    references = [{"kind": "sine", "name": f"s{k}", "duration_s": 1} for k in range(30)]
    with pytest.raises(InputError, match="MAX_STUDY_RUNS"):
        pb.robust({"references": references}, samples=1000, references=[f"s{k}" for k in range(30)],
                  out=tmp_path / "big")  # fmt: skip
    assert not (tmp_path / "big").exists()


def test_a_run_streamed_to_a_directory_is_the_run_in_memory_saved(tmp_path):
    """`simulate(out=...)` streams chunk by chunk into a run directory (what `pneubend run` does); its files are
    those `simulate().save()` writes of the run kept in memory, byte for byte, and its log reads back."""
    long_wave = np.tile(WAVE_DEG, 4)  # 4000 ticks: more than one chunk of the loop
    streamed = pb.simulate(method="two_dof", reference=long_wave, seed=3, out=tmp_path / "out")
    kept = pb.simulate(method="two_dof", reference=long_wave, seed=3)
    assert streamed.directory.parent == tmp_path / "out" and kept.directory is None
    saved = kept.save(tmp_path / "saved", figures=False)
    assert (streamed.directory / "log.csv").read_bytes() == (saved / "log.csv").read_bytes()
    assert (streamed.directory / "metrics.json").read_text() == (saved / "metrics.json").read_text()
    assert streamed.metrics == kept.metrics and streamed.manifest["ticks_logged"] == len(long_wave)
    assert streamed.log.drop(columns="t_s").equals(kept.log.drop(columns="t_s"))
    assert {"tracking.png", "pressure.png", "gains.png"} <= {p.name for p in streamed.directory.iterdir()}


def test_pneubend_compare_writes_what_compare_computes_in_memory(tmp_path):
    """The command's compare directory and the API's in-memory comparison: the same summary, bit for bit, and
    each run's log.csv is the one the API's saved comparison writes."""
    done = pneubend("compare", PAPER_CONFIG, "-t", "short_30s", "-m", "pid", "-m", "two_dof",
                    "--out", tmp_path / "cli")  # fmt: skip
    assert done.returncode == 0, done.stderr
    cli_dir = only_dir(tmp_path / "cli")
    comparison = pb.compare(PAPER_CONFIG, methods=["pid", "two_dof"], references=["short_30s"])
    summary = pd.read_csv(cli_dir / "summary.csv")
    assert summary[["reference", "method"]].values.tolist() == [["short_30s", "pid"], ["short_30s", "two_dof"]]
    for column in ("e_max_deg", "e_min_deg", "e_abs_ave_pct", "rmse_deg", "var_deg2"):
        assert np.array_equal(summary[column], comparison.table[column]), column
    assert (
        round(comparison.table.loc[0, "rmse_deg"], 2) == 1.98 and round(comparison.table.loc[1, "rmse_deg"], 2) == 1.18
    )
    saved = comparison.save(tmp_path / "api")
    for name in ("short_30s_pid", "short_30s_two_dof"):
        assert (saved / name / "log.csv").read_bytes() == (cli_dir / name / "log.csv").read_bytes()
    assert (saved / "summary.csv").read_bytes() == (cli_dir / "summary.csv").read_bytes()


def test_load_run_names_the_line_and_column_of_a_bad_log_cell(tmp_path):
    """load_run reads log.csv through the same line-checked reader as plot."""
    saved = pb.simulate(method="pid", reference=np.full(500, 20.0)).save(tmp_path / "run", figures=False)
    lines = (saved / "log.csv").read_text().splitlines()
    cells = lines[3].split(",")
    cells[4] = "abc"
    (saved / "log.csv").write_text("\n".join([*lines[:3], ",".join(cells), *lines[4:]]) + "\n")
    with pytest.raises(InputError, match=r"log.csv:4: angle_deg='abc' is not a number"):
        pb.load_run(saved)


@pytest.fixture(scope="module")
def saved_run(tmp_path_factory):
    run = pb.simulate(method="pid", reference=np.full(600, 20.0))
    return run.save(tmp_path_factory.mktemp("saved") / "run", figures=False)


def _edited(saved, tmp_path, edit):
    import shutil

    copy = shutil.copytree(saved, tmp_path / "copy")
    edit(copy)
    return copy


def _rewrite_json(path, **changes):
    path.write_text(json.dumps({**json.loads(path.read_text()), **changes}))


@pytest.mark.parametrize(
    "edit, message",
    [
        (lambda d: (d / "log.csv").write_text("\n".join((d / "log.csv").read_text().splitlines()[:301]) + "\n"),
         r"log.csv: 300 rows, but the manifest says 600 "),
        (lambda d: pd.read_csv(d / "log.csv")[["t_s", "ref_deg", "angle_deg"]].to_csv(d / "log.csv", index=False),
         r"log.csv: missing column\(s\) thd1_deg_s"),
        (lambda d: _rewrite_json(d / "metrics.json", rmse_deg="abc"), r"metrics.json: rmse_deg: expected a number"),
        (lambda d: _rewrite_json(d / "metrics.json", var_deg2=True), r"var_deg2: expected a number, or null"),
        (lambda d: _rewrite_json(d / "manifest.json", kind="compare", completed_runs=5), r"completed_runs: expected"),
        (lambda d: _rewrite_json(d / "manifest.json", kind="compare", completed_runs=["../run"]), "got \\['../run'\\]"),
        (lambda d: _rewrite_json(d / "manifest.json", kind="compare"), r"completed_runs: expected .* at least one"),
        (lambda d: (d / "log.csv").write_text((d / "log.csv").read_text().replace("\n0.004,", "\nnan,", 1)),
         r"log.csv:4: t_s is nan, which no completed run logs"),
        (lambda d: (d / "log.csv").write_text((d / "log.csv").read_text().replace("\n0.004,", "\n0.002,", 1)),
         r"log.csv:4: t_s does not increase from the row before"),
    ],
    ids=["cut-log", "missing-columns", "text-metric", "bool-metric", "runs-not-a-list", "runs-outside", "no-runs",
         "nan-cell", "time-back"],
)  # fmt: skip
def test_load_run_never_presents_a_cut_or_edited_directory_as_complete(saved_run, tmp_path, edit, message):
    with pytest.raises(InputError, match=message):
        pb.load_run(_edited(saved_run, tmp_path, edit))
