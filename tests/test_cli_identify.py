"""`identify` and `plot` as a user meets them: real files, exit codes, no tracebacks; Ctrl-C sent to a real process."""

import json
import signal
import subprocess
import sys

import numpy as np
import pandas as pd
import pytest
import yaml

from conftest import PAPER_CONFIG, ROOT, only_dir, pneubend, wait_for_log

IDENTIFY_FILES = {
    "config.yaml", "manifest.json", "log.csv", "deadzones.csv", "fit.csv", "fit.json", "plant_fit.yaml",
    "families.csv", "hysteresis_model.json", "hysteresis.png", "deadzones.png", "fit.png",
}  # fmt: skip


@pytest.fixture(scope="module")
def identify_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("identify")
    done = pneubend("identify", PAPER_CONFIG, "--out", out)
    assert done.returncode == 0, done.stderr
    return only_dir(out), done.stdout


def test_identify_writes_a_run_directory_and_prints_dead_zones_and_fit(identify_dir):
    run_dir, stdout = identify_dir
    assert IDENTIFY_FILES <= {p.name for p in run_dir.iterdir()}
    header = (run_dir / "deadzones.csv").read_text().splitlines()[0]
    assert header == "direction,angle_deg,pressure_kpa,width_kpa,rate_kpa_s"
    zones = pd.read_csv(run_dir / "deadzones.csv")
    assert set(zones["direction"]) == {"up_to_down", "down_to_up"}
    manifest = json.loads((run_dir / "manifest.json").read_text())
    assert manifest["status"] == "completed" and manifest["backend"] == "sim" and manifest["seed"] == 0
    assert manifest["reversals"] == len(zones)
    assert "dead zones" in stdout and "up_to_down" in stdout and "twin (true)" in stdout
    rmse = f"twin fit RMSE: fitted {manifest['rmse_fitted_deg']:.3g}, held out {manifest['rmse_held_out_deg']:.3g}"
    assert rmse in stdout
    # Every family is fitted and judged on the held-out reversal curves; the twin's own family wins.
    families = pd.read_csv(run_dir / "families.csv")
    assert list(families["family"]) == ["twin", "pi", "gpi", "preisach", "linear"]
    assert set(families["validation"]) == {"held-out"}
    best = families.loc[families["rmse_validation"].idxmin()]
    assert best["family"] == "twin" and families.loc[families["chosen"], "family"].tolist() == ["twin"]
    linear = families.set_index("family").loc["linear"]
    assert linear["rmse_validation"] > 10 * best["rmse_validation"]  # hysteresis modelling buys this much
    model = json.loads((run_dir / "hysteresis_model.json").read_text())
    assert model["family"] == "twin" and model["input"] == {"name": "pressure", "unit": "kPa"}
    assert model["fit"]["rmse_held_out"] == pytest.approx(manifest["rmse_held_out_deg"], rel=1e-9)
    assert model["data"]["rows"] == len(pd.read_csv(run_dir / "log.csv"))
    assert "chosen family: twin" in stdout
    resolved = yaml.safe_load((run_dir / "config.yaml").read_text())
    assert resolved["identify"]["reversal_curves"]["angles_deg"] == [15.0, 30.0, 45.0]


def test_compare_runs_on_the_fitted_twin(identify_dir, tmp_path):
    run_dir, _ = identify_dir
    fragment = run_dir / "plant_fit.yaml"
    done = pneubend("compare", PAPER_CONFIG, "-t", "short_30s", "-m", "pid", "--plant", fragment, "--out", tmp_path)
    assert done.returncode == 0, done.stderr
    resolved = yaml.safe_load((only_dir(tmp_path) / "short_30s_pid" / "config.yaml").read_text())
    fitted = yaml.safe_load(fragment.read_text())["plant"]
    assert resolved["plant"]["hysteresis"] == fitted["hysteresis"]
    assert resolved["plant"]["sensors"]["pressure_offset_kpa"] == fitted["sensors"]["pressure_offset_kpa"]


def test_plot_regenerates_identify_figures_in_vector_formats(identify_dir, tmp_path):
    run_dir, _ = identify_dir
    done = pneubend("plot", run_dir, "--out", tmp_path, "--format", "svg")
    assert done.returncode == 0, done.stderr
    assert {p.name for p in tmp_path.iterdir()} == {
        f"{kind}.svg" for kind in ("hysteresis", "loop", "pressure", "deadzones", "fit")
    }
    assert (tmp_path / "loop.svg").read_text().lstrip().startswith("<?xml")


def test_plot_overlays_runs_of_a_reference_and_writes_every_kind(tmp_path):
    config = tmp_path / "sine.yaml"
    config.write_text("references:\n  - {name: sine5, kind: sine, duration_s: 5, frequency_hz: 0.4}\n")
    for method in ("pid", "two_dof"):
        done = pneubend("run", config, "-m", method, "--out", tmp_path / "runs")
        assert done.returncode == 0, done.stderr
    runs = sorted((tmp_path / "runs").iterdir())
    done = pneubend("plot", *runs, "--kind", "all", "--out", tmp_path / "figs", "--format", "pdf")
    assert done.returncode == 0, done.stderr
    assert {p.name for p in (tmp_path / "figs").iterdir()} == {
        f"{kind}_sine5.pdf" for kind in ("tracking", "error", "pressure", "gains", "loop")
    }
    # One run, drawn in place, under the names `run` gives its figures.
    single = pneubend("plot", runs[0], "--kind", "tracking", "--kind", "loop")
    assert single.returncode == 0, single.stderr
    assert (runs[0] / "loop.png").is_file() and f"wrote {runs[0] / 'tracking.png'}" in single.stdout


@pytest.mark.parametrize(
    "args, message",
    [
        (["--kind", "deadzones"], "--kind deadzones is drawn from identify directories only"),
        (["--kind", "gains"], "missing column(s) kff, needed for --kind gains"),
    ],
)
def test_plot_refuses_what_a_log_cannot_give(tmp_path, args, message):
    run_dir = tmp_path / "run"
    run_dir.mkdir()
    (run_dir / "manifest.json").write_text(json.dumps({"status": "completed", "method": "pid", "reference": "r"}))
    (run_dir / "log.csv").write_text("t_s,ref_deg,angle_deg,err_deg,kp_fb\n0,1,1,0,0.1\n0.002,1,1,0,0.1\n")
    done = pneubend("plot", run_dir, *args, "--out", tmp_path / "figs")
    assert done.returncode == 2 and message in done.stderr
    assert "Traceback" not in done.stderr
    assert not (tmp_path / "figs").exists()


def test_plot_of_something_else_is_an_error(tmp_path):
    done = pneubend("plot", tmp_path)
    assert done.returncode == 2 and "manifest.json: not found" in done.stderr
    done = pneubend("plot", tmp_path, tmp_path)
    assert done.returncode == 2 and "pass --out DIR" in done.stderr


def test_identify_from_csv_fits_a_recorded_pair(identify_dir, tmp_path):
    run_dir, _ = identify_dir
    log = pd.read_csv(run_dir / "log.csv").iloc[::2]  # a rig logging at 250 Hz
    csv = tmp_path / "rig.csv"
    pd.DataFrame({"time": log["t_s"], "p_kpa": log["pressure_kpa"], "bend [deg]": log["angle_deg"]}).to_csv(
        csv, index=False
    )
    args = ["--input-col", "p_kpa", "--output-col", "bend [deg]", "--time-col", "time", "--held-out-from", 80]
    done = pneubend("identify", PAPER_CONFIG, "--from-csv", csv, *args, "--out", tmp_path / "out")
    assert done.returncode == 0, done.stderr
    csv_dir = only_dir(tmp_path / "out")
    assert IDENTIFY_FILES <= {p.name for p in csv_dir.iterdir()}
    from_csv = json.loads((csv_dir / "fit.json").read_text())
    from_backend = json.loads((run_dir / "fit.json").read_text())
    # The same data at half the rate gives the same fit.
    assert from_csv["hysteresis"]["band_fractions"] == pytest.approx(
        from_backend["hysteresis"]["band_fractions"], abs=5e-3
    )
    assert from_csv["rmse_fitted_deg"] < 1.1 * 0.05  # the angle noise, 0.05 deg rms
    labels = json.loads((csv_dir / "manifest.json").read_text())["axis_labels"]
    assert labels == {"pressure": "p [kPa]", "angle": "bend [deg]", "time": "time [s]", "input_name": "p",
                      "output_name": "bend", "time_unit": "s"}  # fmt: skip
    fragment = yaml.safe_load((csv_dir / "plant_fit.yaml").read_text())  # a pressure in kPa to an angle in deg
    assert fragment["identified_from"] == {"input": {"name": "p", "unit": "kPa"},
                                           "output": {"name": "bend", "unit": "deg"}}  # fmt: skip
    assert pneubend("plot", csv_dir, "--kind", "fit", "--out", tmp_path / "figs").returncode == 0


@pytest.mark.parametrize(
    "body, args, message",
    [
        ("t,p\n0,1\n", ["--input-col", "p", "--output-col", "y"], "rec.csv:1: missing column(s) y"),
        ("t,p,y\n0,1,1\n1,NaN,2\n", ["--input-col", "p", "--output-col", "y"], "rec.csv:3: p='NaN' is not finite"),
        (
            "t,p,y\n0,0,0\n2,1,1\n1,0,0\n",
            ["--input-col", "p", "--output-col", "y", "--time-col", "t"],
            "rec.csv:4: t=1 is not after the previous 2",
        ),
        ("p,y\n0,0\n1,1\n2,2\n", ["--input-col", "p", "--output-col", "y"], "column 'p' never turns back"),
        ("p,y\n0,0\n2,1\n4,2\n2,1\n0,0\n", ["--input-col", "p", "--output-col", "y"], "'p' turns back 1 time"),
        # Values past what the fits square without overflow, and below the resolution they work at: named by
        # file and line, or file and column.
        ("p,y\n0,0\n2,1\n4e300,2\n2,1\n0,0\n2,1\n", ["--input-col", "p", "--output-col", "y"], "rec.csv:4:"),
        (
            "p,y\n0,0\n2e-300,1e-300\n4e-300,2e-300\n2e-300,1e-300\n0,0\n2e-300,1e-300\n",
            ["--input-col", "p", "--output-col", "y"],
            "rec.csv: column 'p'",
        ),
        ("p,y\n0,0\n", ["--input-col", "p"], "--from-csv needs --input-col NAME and --output-col NAME"),
    ],
)
def test_identify_bad_csv_exits_2_and_writes_nothing(tmp_path, body, args, message):
    csv = tmp_path / "rec.csv"
    csv.write_text(body)
    done = pneubend("identify", PAPER_CONFIG, "--from-csv", csv, *args, "--out", tmp_path / "out")
    assert done.returncode == 2 and message in done.stderr, done.stderr
    assert "Traceback" not in done.stderr + done.stdout
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize(
    "args, message",
    [
        (
            ["--backend", "daq", "--set", "daq.library_path=/nonexistent/libcaio.so"],
            "daq.library_path: cannot load '/nonexistent/libcaio.so'",
        ),
        (["--input-col", "p"], "--input-col: only with --from-csv FILE"),
        (["--set", "identify.max_pressure_kpa=300"], "exceeds controller.outer.pressure_ref_max_kpa (250)"),
        (["--set", "identify.reversal_curves.rates_kpa_s=[]"], "identify.reversal_curves.rates_kpa_s: List should"),
    ],
)
def test_identify_bad_input_exits_2(tmp_path, args, message):
    done = pneubend("identify", PAPER_CONFIG, *args, "--out", tmp_path)
    assert done.returncode == 2 and message in done.stderr, done.stderr
    assert not any(tmp_path.iterdir())


def test_identify_ctrl_c_keeps_the_log_and_says_interrupted(tmp_path):
    process = subprocess.Popen(
        [sys.executable, "-m", "pneubend_cli", "identify", str(PAPER_CONFIG), "--set", "identify.rate_kpa_s=0.25",
         "--out", str(tmp_path)],
        cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    log_path = wait_for_log(tmp_path, rows=1000)
    process.send_signal(signal.SIGINT)
    _, stderr = process.communicate(timeout=60)
    assert process.returncode == 130 and "interrupted" in stderr and "Traceback" not in stderr
    manifest = json.loads((log_path.parent / "manifest.json").read_text())
    assert manifest["status"] == "interrupted"
    log = pd.read_csv(log_path)
    assert len(log) == manifest["ticks_logged"] > 0 and not log.isna().any().any()
    assert not (log_path.parent / "plant_fit.yaml").exists()


def sma_like_csv(path):
    """A voltage-stepped record, one sample per step and no time column: a major loop then reversal
    curves, from an actuation threshold (1.7 V) and a saturating stroke, computed here from a play
    operator (no project code), with 0.02 mm of noise."""
    levels = [4.0, 0.0, 2.5, 0.0, 3.0, 0.0, 3.5, 0.0, 4.0, 2.5, 4.0, 3.0, 4.0]
    volts = [0.0]
    for target in levels:
        volts += list(np.linspace(volts[-1], target, int(abs(target - volts[-1]) / 0.025) + 1)[1:])
    volts = np.array(volts)
    state, stroke = 0.0, []
    for v in volts:
        state = min(max(state, max(v - 1.7, 0.0) - 0.3), max(v - 1.7, 0.0) + 0.3)
        stroke.append(6.0 * (1.0 - np.exp(-state / 1.2)))
    stroke = np.array(stroke) + np.random.default_rng(2).normal(0.0, 0.02, volts.size)
    pd.DataFrame({"voltage [V]": volts, "stroke [mm]": stroke}).to_csv(path, index=False)
    return volts, stroke


def test_identify_a_sparse_record_by_cross_validation_and_draw_its_model_over_new_data(tmp_path):
    csv = tmp_path / "sma.csv"
    volts, stroke = sma_like_csv(csv)
    args = ["--from-csv", csv, "--input-col", "voltage [V]", "--output-col", "stroke [mm]", "--out", tmp_path / "out"]
    done = pneubend("identify", PAPER_CONFIG, *args)
    assert done.returncode == 0, done.stderr
    run_dir = only_dir(tmp_path / "out")
    families = pd.read_csv(run_dir / "families.csv").set_index("family")
    assert set(families["validation"]) == {"cross-validation (4 folds by branch)"}
    model = json.loads((run_dir / "hysteresis_model.json").read_text())
    assert families.loc[model["family"], "chosen"] and model["family"] != "linear"
    assert model["fit"]["rmse_cross_validation_percent"] == pytest.approx(families["rmse_validation_percent"].min())
    assert model["fit"]["rmse_cross_validation_percent"] < 5.0 < families.loc["linear", "rmse_validation_percent"]
    assert model["input"] == {"name": "voltage", "unit": "V"} and model["output"] == {"name": "stroke", "unit": "mm"}
    assert model["data"]["rows"] == volts.size
    assert f"chosen family: {model['family']}" in done.stdout and "dead zones (stroke moved back" in done.stdout
    # Dead zones at each reversal curve's own peak: the voltage levels, within 1 % of the range.
    zones = pd.read_csv(run_dir / "deadzones.csv")
    tops = zones[zones["direction"] == "up_to_down"]["voltage [V]"].to_numpy()
    assert tops == pytest.approx([4.0, 2.5, 3.0, 3.5, 4.0, 4.0], abs=0.04)  # the last rise ends the record
    # The model file alone, driven by another record's input, drawn over that record's loop.
    other = tmp_path / "other"
    other.mkdir()
    (other / "manifest.json").write_text(json.dumps({"status": "completed", "method": "pid", "reference": "r"}))
    pd.DataFrame({"t_s": np.arange(volts.size) * 0.1, "pressure_kpa": volts, "angle_deg": stroke}).to_csv(
        other / "log.csv", index=False
    )
    drawn = pneubend("plot", other, "--kind", "loop", "--model", run_dir / "hysteresis_model.json")
    assert drawn.returncode == 0, drawn.stderr
    assert (other / "loop.png").is_file()


@pytest.mark.parametrize(
    "args, message",
    [
        (["--held-out-from", "nan"], "--held-out-from nan: expected a finite number in the 0-based row index"),
        (["--held-out-from", "1e6"], "--held-out-from 1e+06 holds nothing out"),
        (["--time-unit", "ms"], "--time-unit gives the unit of --time-col NAME"),
        (["--smoothing", "0"], "--smoothing 0: identify.smoothing_samples: a moving-average width is at least 1"),
        (["--model", "twin", "--output-col", "falling"], "--model twin: column 'falling' falls as 'voltage [V]' rises"),
    ],
)
def test_identify_options_are_checked_before_anything_is_written(tmp_path, args, message):
    csv = tmp_path / "sma.csv"
    volts, stroke = sma_like_csv(csv)
    frame = pd.read_csv(csv)
    frame["falling"] = -stroke
    frame.to_csv(csv, index=False)
    output = [] if "--output-col" in args else ["--output-col", "stroke [mm]"]  # an option is given once
    base = ["--from-csv", csv, "--input-col", "voltage [V]", *output]
    done = pneubend("identify", PAPER_CONFIG, *base, *args, "--out", tmp_path / "out")
    assert done.returncode == 2 and message in done.stderr, done.stderr
    assert "Traceback" not in done.stderr and not (tmp_path / "out").exists()


def single_play_csv(path, radius_v, gain_mm_per_v=2.5):
    """A voltage-in, stroke-out record with time in ms: one play operator of radius `radius_v` (half its band),
    computed here (no project code), through reversals of many amplitudes, 0.005 mm of noise."""
    turns = [0.0, 10.0, 2.0, 8.0, 4.0, 9.0, 0.5, 6.0, 3.0, 10.0, 0.0]
    volts = [0.0]
    for start, stop in zip(turns[:-1], turns[1:]):
        volts += list(np.linspace(start, stop, int(abs(stop - start) / 0.01) + 1)[1:])
    volts = np.array(volts)
    state, stroke = 0.0, []
    for v in volts:
        state = min(max(state, v - radius_v), v + radius_v)
        stroke.append(gain_mm_per_v * state)
    stroke = np.array(stroke) + np.random.default_rng(0).normal(0.0, 0.005, volts.size)
    time_ms = np.arange(volts.size) * 20.0
    pd.DataFrame({"time_ms": time_ms, "voltage_V": volts, "stroke_mm": stroke}).to_csv(path, index=False)
    return time_ms


@pytest.fixture(scope="module")
def single_play_dir(tmp_path_factory):
    """identify --from-csv of a single 0.83 V play (between the 1 V points of the former fixed grid)."""
    out = tmp_path_factory.mktemp("play")
    single_play_csv(out / "play.csv", 0.83)
    done = pneubend("identify", PAPER_CONFIG, "--from-csv", out / "play.csv", "--input-col", "voltage_V",
                    "--output-col", "stroke_mm", "--time-col", "time_ms", "--held-out-from", "100000",
                    "--model", "pi", "--out", out / "out")  # fmt: skip
    assert done.returncode == 0, done.stderr
    return only_dir(out / "out"), done


def test_a_single_play_is_recovered_to_5_percent_of_its_radius(single_play_dir):
    run_dir, _ = single_play_dir
    model = json.loads((run_dir / "hysteresis_model.json").read_text())
    assert model["family"] == "pi"
    radii, weights = np.array(model["parameters"]["radii"]), np.array(model["parameters"]["weights"])
    heaviest = int(np.argmax(weights))
    assert radii[heaviest] == pytest.approx(0.83, rel=0.05)
    assert weights[heaviest] == pytest.approx(2.5, rel=0.05) and weights[heaviest] > 0.95 * weights.sum()


def test_a_voltage_and_stroke_record_keeps_its_units_and_writes_no_plant_fragment(single_play_dir):
    run_dir, done = single_play_dir
    model = json.loads((run_dir / "hysteresis_model.json").read_text())
    assert model["input"] == {"name": "voltage", "unit": "V"} and model["output"] == {"name": "stroke", "unit": "mm"}
    manifest = json.loads((run_dir / "manifest.json").read_text())
    assert not (run_dir / "plant_fit.yaml").exists() and manifest["plant_fit"] is None
    assert "voltage [V]" in manifest["plant_fit_not_written"] and "stroke [mm]" in manifest["plant_fit_not_written"]
    assert "plant_fit.yaml not written" in done.stdout and "stroke [mm]" in done.stdout
    assert manifest["time_unit"] == "ms"  # from the column's name
    # The tables keep the CSV's names, units and times: 20 ms a row, as the CSV gives it.
    recorded = pd.read_csv(run_dir.parents[1] / "play.csv")
    log, fit = pd.read_csv(run_dir / "log.csv"), pd.read_csv(run_dir / "fit.csv")
    assert list(log.columns) == ["time [ms]", "voltage [V]", "stroke [mm]", "segment"]
    assert list(fit.columns[:5]) == ["time [ms]", "voltage [V]", "stroke [mm]", "model stroke [mm]", "segment"]
    assert {"model_pi [mm]", "model_linear [mm]"} <= set(fit.columns)
    assert list(pd.read_csv(run_dir / "deadzones.csv").columns) == [
        "direction", "stroke [mm]", "voltage [V]", "width [V]", "rate [V/s]"
    ]  # fmt: skip
    for table in (log, fit):
        for header, given in (("time [ms]", "time_ms"), ("voltage [V]", "voltage_V"), ("stroke [mm]", "stroke_mm")):
            assert np.array_equal(table[header].to_numpy(dtype=float), recorded[given].to_numpy()), header
    assert pneubend("plot", run_dir, "--out", run_dir / "redrawn").returncode == 0  # plot reads these headers


def _texts(fig) -> list[str]:
    texts = [t.get_text() for legend in fig.legends for t in legend.get_texts()]
    for ax in fig.axes:
        texts += [ax.get_xlabel(), ax.get_ylabel()]
    return [t for t in texts if t]


def test_identify_figures_name_the_csv_units_and_its_time_in_ms(single_play_dir):
    """The figures as identify draws them from its tables and the manifest's labels."""
    from pneubend_cli.identification.outputs import TableColumns
    from pneubend_cli.plots.hysteresis import deadzones_figure, fit_figure, hysteresis_figure
    from pneubend_cli.plots.style import AxisLabels, Trace

    run_dir, _ = single_play_dir
    manifest = json.loads((run_dir / "manifest.json").read_text())
    labels = AxisLabels(**manifest["axis_labels"])
    columns = TableColumns(**manifest["table_columns"])
    log = columns.from_files(pd.read_csv(run_dir / "log.csv"))
    record = hysteresis_figure(Trace("identification", None, log), labels=labels)
    zones = deadzones_figure(columns.from_files(pd.read_csv(run_dir / "deadzones.csv")), labels=labels)
    fit_table = columns.from_files(pd.read_csv(run_dir / "fit.csv"))
    fit = fit_figure(fit_table, labels=labels)
    texts = _texts(record) + _texts(zones) + _texts(fit)
    assert {"voltage", "stroke", "voltage [V]", "stroke [mm]", "time [ms]"} <= set(texts)
    assert "stroke at the reversal [mm]" in texts and "dead-zone width [V]" in texts
    assert not [t for t in texts if "pressur" in t or "angle" in t or "[s]" in t or "_ms" in t], texts
    held_out = fit_table["segment"] > 0
    rmse = np.sqrt(np.mean((fit_table["model_deg"] - fit_table["angle_deg"])[held_out] ** 2))
    assert f"model, held out (RMSE {rmse:.3g} mm)" in texts
    # Time drawn in ms: the axis spans the record's 134 s as 134000.
    assert record.axes[0].get_xlim()[1] == pytest.approx(log["t_s"].iloc[-1] * 1e3, rel=0.1)
    # No dead-zone marker sits on the frame (equal widths once gave no range above them).
    widths = pd.read_csv(run_dir / "deadzones.csv")["width [V]"].dropna()
    bottom, top = zones.axes[0].get_ylim()
    assert bottom == 0.0 and top > 1.05 * widths.max()


def test_time_unit_given_against_the_column_name_is_refused(tmp_path):
    single_play_csv(tmp_path / "play.csv", 0.5)
    done = pneubend("identify", PAPER_CONFIG, "--from-csv", tmp_path / "play.csv", "--input-col", "voltage_V",
                    "--output-col", "stroke_mm", "--time-col", "time_ms", "--time-unit", "s",
                    "--out", tmp_path / "out")  # fmt: skip
    assert done.returncode == 2 and "--time-unit" in done.stderr and "time_ms" in done.stderr, done.stderr
    assert "Traceback" not in done.stderr and not (tmp_path / "out").exists()


def test_run_refuses_a_plant_fragment_identified_in_other_units(tmp_path):
    fragment = tmp_path / "plant_fit.yaml"
    fragment.write_text(
        "plant:\n  hysteresis: {angle_gain_deg_per_kpa: 2.47}\n"
        "identified_from:\n  input: {name: voltage, unit: V}\n  output: {name: stroke, unit: mm}\n"
    )
    done = pneubend("run", PAPER_CONFIG, "-t", "short_30s", "--plant", fragment, "--out", tmp_path / "out")
    assert done.returncode == 2 and f"{fragment}:3" in done.stderr and "identified_from" in done.stderr
    assert "Traceback" not in done.stderr and not (tmp_path / "out").exists()
    fragment.write_text(fragment.read_text().replace("unit: V}", "unit: kPa}").replace("unit: mm}", "unit: deg}"))
    from pneubend_cli.config.loading import load_config

    assert load_config(PAPER_CONFIG, [], [fragment]).plant.hysteresis.angle_gain_deg_per_kpa == 2.47


def test_identify_analysis_options_set_the_identify_section(tmp_path):
    """--dead-zone-fraction, --smoothing and --model set their identify fields over the config's; the fraction
    replaces an absolute threshold the config gives; both thresholds at once are refused."""
    csv = tmp_path / "sma.csv"
    sma_like_csv(csv)
    config = tmp_path / "config.yaml"
    config.write_text("references: [{kind: sine, name: s, duration_s: 2}]\nidentify: {dead_zone_threshold: 0.5}\n")
    base = ["--from-csv", csv, "--input-col", "voltage [V]", "--output-col", "stroke [mm]"]
    options = ["--dead-zone-fraction", "0.05", "--smoothing", "3", "--model", "pi"]
    done = pneubend("identify", config, *base, *options, "--out", tmp_path / "out")
    assert done.returncode == 0, done.stderr
    identify = yaml.safe_load((only_dir(tmp_path / "out") / "config.yaml").read_text())["identify"]
    assert (identify["dead_zone_threshold"], identify["dead_zone_threshold_fraction"]) == (None, 0.05)
    assert (identify["smoothing_samples"], identify["model"]) == (3, "pi")
    both = pneubend("identify", config, *base, "--dead-zone-threshold", "1", "--dead-zone-fraction", "0.1",
                    "--out", tmp_path / "both")  # fmt: skip
    assert both.returncode == 2 and "--dead-zone-threshold and --dead-zone-fraction" in both.stderr, both.stderr
    assert not (tmp_path / "both").exists()
