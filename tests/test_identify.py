"""Identification: the fit recovers a twin's known parameters; CSV input is checked line by line."""

import json

import numpy as np
import pandas as pd
import pytest
import yaml

from pneubend_cli.backends.sim import SimBackend
from pneubend_cli.config.experiment import ExperimentConfig
from pneubend_cli.config.identify import HysteresisFitConfig
from pneubend_cli.config.loading import load_config
from pneubend_cli.config.plant import HysteresisConfig, MechanicsConfig, PlantConfig, SensorsConfig
from pneubend_cli.core.errors import InputError
from pneubend_cli.experiment.identify import identify_on_backend
from pneubend_cli.identification.families import Signals, fit_data
from pneubend_cli.identification.models.twin import fit_hysteresis
from pneubend_cli.identification.outputs import BACKEND_COLUMNS, csv_columns
from pneubend_cli.identification.record import read_identification_csv, twin_misfit
from pneubend_cli.identification.waveforms import ramps_through

from conftest import PAPER_CONFIG

# A twin unlike the default (three operators, other scales), so a fit that merely kept its start or
# the defaults would fail.
TWIN = HysteresisConfig(
    band_fractions=[0.1, 0.3, 0.6],
    weights=[0.5, 0.3, 0.2],
    band_saturation_pressure_kpa=80.0,
    angle_gain_deg_per_kpa=0.5,
    saturation_pressure_kpa=300.0,
)
NOISE_DEG = SensorsConfig().angle_noise_rms_deg
# Stated tolerances of the recovery, from 0.05 deg rms angle noise and 0.2 kPa rms pressure noise.
BAND_TOLERANCE = 0.01  # absolute, band fraction
WEIGHT_TOLERANCE = 0.01  # absolute, normalised weight
SCALE_TOLERANCE = 0.02  # relative: p_sat, gain, S
RMSE_OVER_NOISE = 1.15  # fit RMSE at most this multiple of the angle noise


@pytest.fixture(scope="module")
def identified(tmp_path_factory):
    config = ExperimentConfig(
        plant=PlantConfig(hysteresis=TWIN),
        identify={"fit": {"operators": 3}, "dead_zone_threshold": 0.5},  # deg, absolute
        references=[{"name": "unused", "kind": "sine", "duration_s": 1.0}],
    )
    run_dir = tmp_path_factory.mktemp("identify")
    return identify_on_backend(config, SimBackend(config.plant, config.controller.dt_s), run_dir, show_progress=False)


def test_fit_recovers_the_twins_bands_weights_and_static_map(identified):
    fitted = identified.fit.hysteresis
    assert fitted.band_fractions == pytest.approx(TWIN.band_fractions, abs=BAND_TOLERANCE)
    assert fitted.weights == pytest.approx(TWIN.weights, abs=WEIGHT_TOLERANCE)
    for field in ("band_saturation_pressure_kpa", "angle_gain_deg_per_kpa", "saturation_pressure_kpa"):
        assert getattr(fitted, field) == pytest.approx(getattr(TWIN, field), rel=SCALE_TOLERANCE)
    # The pressure sensor's zero error (0.5 kPa) and the lag's delay 2 zeta / omega_n are found too.
    assert identified.fit.pressure_offset_kpa == pytest.approx(0.5, abs=0.1)
    assert identified.fit.natural_frequency_hz == pytest.approx(MechanicsConfig().natural_frequency_hz, rel=0.1)


def test_fit_rmse_is_the_sensor_noise_on_fitted_and_held_out_data(identified):
    fit = identified.fit
    assert NOISE_DEG * 0.95 < fit.rmse_fitted_deg < NOISE_DEG * RMSE_OVER_NOISE
    assert NOISE_DEG * 0.95 < fit.rmse_held_out_deg < NOISE_DEG * RMSE_OVER_NOISE
    table = pd.read_csv(identified.run_dir / "fit.csv")
    residual = table["model_deg"] - table["angle_deg"]
    held_out = table["segment"] > 0
    assert np.sqrt(np.mean(residual[~held_out] ** 2)) == pytest.approx(fit.rmse_fitted_deg, rel=1e-3)
    assert np.sqrt(np.mean(residual[held_out] ** 2)) == pytest.approx(fit.rmse_held_out_deg, rel=1e-3)


def test_the_record_is_the_major_loop_then_reversal_curves_at_each_rate(identified):
    log = pd.read_csv(identified.run_dir / "log.csv")
    assert list(np.unique(log["segment"])) == [0, 1, 2]
    major = log[log["segment"] == 0]
    assert major["pressure_ref_kpa"].max() == pytest.approx(200.0)
    assert len(major) == 2 * 2 * 200 / 10.0 / 0.002 + 1  # two cycles 0 -> 200 -> 0 kPa at 10 kPa/s
    assert np.allclose(np.diff(log["t_s"]), 0.002, atol=1e-6)
    # The 20 kPa/s curves take half as long as the 10 kPa/s ones, through the same turning points.
    assert (log["segment"] == 1).sum() == pytest.approx(2 * (log["segment"] == 2).sum(), rel=1e-3)


def test_dead_zone_table_has_a_row_per_reversal_and_the_twins_asymmetry(identified):
    table = pd.read_csv(identified.run_dir / "deadzones.csv")
    assert list(table.columns) == ["direction", "angle_deg", "pressure_kpa", "width_kpa", "rate_kpa_s"]
    reference = pd.read_csv(identified.run_dir / "log.csv")
    # Per run (the backend is reset before the reversal curves): each maximum and minimum of the reference.
    expected = 0
    for _, part in reference.groupby(reference["segment"] > 0):
        slope = np.sign(np.diff(part["pressure_ref_kpa"].to_numpy()))
        slope = slope[slope != 0]
        expected += int(np.count_nonzero(slope[1:] != slope[:-1]))
    assert len(table) == expected
    # At each reversal-curve angle, the dead zone after pressurising -> depressurising is the wider.
    for angle in (15.0, 30.0, 45.0):
        near = table[(table["angle_deg"] - angle).abs() < 2.5]
        widths = near.groupby("direction")["width_kpa"].mean()
        assert widths["up_to_down"] > widths["down_to_up"]


def test_plant_fit_is_a_fragment_run_and_compare_accept(identified, tmp_path):
    fragment = identified.run_dir / "plant_fit.yaml"
    content = yaml.safe_load(fragment.read_text())
    assert set(content) == {"plant", "identified_from"}  # and the units it was identified in
    assert content["identified_from"] == {"input": {"name": "pressure", "unit": "kPa"},
                                          "output": {"name": "angle", "unit": "deg"}}  # fmt: skip
    config = load_config(PAPER_CONFIG, [], [fragment])
    fitted = identified.fit.hysteresis
    assert config.plant.hysteresis.band_fractions == pytest.approx(fitted.band_fractions, rel=1e-5)
    assert config.plant.hysteresis.weights == pytest.approx(fitted.weights, rel=1e-5)
    assert config.plant.sensors.pressure_offset_kpa == pytest.approx(identified.fit.pressure_offset_kpa, rel=1e-5)
    assert config.plant.mechanics.natural_frequency_hz == pytest.approx(identified.fit.natural_frequency_hz, rel=1e-5)
    assert config.plant.valve == PlantConfig().valve  # everything else is the config's
    summary = json.loads((identified.run_dir / "fit.json").read_text())
    assert summary["twin_hysteresis"]["band_fractions"] == TWIN.band_fractions
    manifest = json.loads((identified.run_dir / "manifest.json").read_text())
    assert manifest["status"] == "completed" and manifest["kind"] == "identify"
    assert manifest["rmse_held_out_deg"] == pytest.approx(identified.fit.rmse_held_out_deg)


# A loop computed here, independently of the project: two pressure-widening play operators and the
# saturating map, no lag, sampled without a time column.
def independent_loop(pressure, bands, weights, saturation_kpa, gain, scale):
    z = np.zeros(len(bands))
    out = []
    for p in pressure:
        r = np.asarray(bands) * p / (1 + p / saturation_kpa)
        z = np.clip(z, p - r, p + r)
        out.append(gain * scale * (1 - np.exp(-np.dot(weights, z) / scale)))
    return np.array(out)


def write_csv(tmp_path, text, name="rec.csv"):
    path = tmp_path / name
    path.write_text(text)
    return path


def test_a_csv_pair_without_time_is_fitted_rate_independently(tmp_path):
    pressure = ramps_through([3.0, 0.5, 3.0, 1.2, 2.6, 0.0, 2.0, 1.0, 3.0, 0.0], rate_kpa_s=0.01, dt_s=0.5)
    output = independent_loop(pressure, [0.15, 0.5], [0.6, 0.4], 2.0, 12.0, 20.0)
    rng = np.random.default_rng(1)
    noisy = output + rng.normal(0.0, 0.02, output.size)
    rows = "".join(f"{p:.6f},{y:.6f}\n" for p, y in zip(pressure, noisy))
    path = write_csv(tmp_path, "p_bar,tip_mm\n" + rows)
    record = read_identification_csv(path, "p_bar", "tip_mm", None, held_out_from=2000, min_swing_fraction=0.02)
    assert record.time_s is None and record.held_out.sum() == pressure.size - 2000
    fit = fit_hysteresis(fit_data(record, 1), HysteresisFitConfig(operators=2), MechanicsConfig())
    assert fit.mechanical_lag == "none" and fit.natural_frequency_hz is None
    assert fit.hysteresis.band_fractions == pytest.approx([0.15, 0.5], abs=0.01)
    assert fit.hysteresis.weights == pytest.approx([0.6, 0.4], abs=0.01)
    assert fit.hysteresis.angle_gain_deg_per_kpa == pytest.approx(12.0, rel=0.02)
    assert fit.pressure_offset_kpa == pytest.approx(0.0, abs=0.01)
    assert 0.019 < fit.rmse_fitted_deg < 0.022 and 0.019 < fit.rmse_held_out_deg < 0.023


ONE_TURN = "0,0\n2,1\n4,2\n2,1\n0,0\n"  # up, then down: a single reversal
TWO_TURNS = "0,0\n2,1\n4,2\n2,1\n0,0\n2,1\n4,2\n"


def _scaled(rows: str, input_scale: float, output_scale: float | None = None) -> str:
    pairs = [line.split(",") for line in rows.split()]
    scale_out = input_scale if output_scale is None else output_scale
    return "".join(f"{float(p) * input_scale!r},{float(y) * scale_out!r}\n" for p, y in pairs)


@pytest.mark.parametrize(
    "text, columns, message",
    [
        ("t,p\n0,1\n1,2\n", ("p", "y", "t"), r"rec.csv:1: missing column\(s\) y; header is t,p"),
        ("t,p,y\n0,1,1\n1,nan,2\n", ("p", "y", "t"), r"rec.csv:3: p='nan' is not finite"),
        ("t,p,y\n0,1,1\n1,2,x\n", ("p", "y", "t"), r"rec.csv:3: y='x' is not a number"),
        ("t,p,y\n0,1,1\n2,2,2\n1,3,3\n", ("p", "y", "t"), r"rec.csv:4: t=1 is not after the previous 2; t must"),
        ("p,y\n0,0\n1,1\n2,2\n3,3\n", ("p", "y", None), r"rec.csv: column 'p' never turns back"),
        ("p,y\n0,1\n", ("p", "y", None), r"needs at least two data rows"),
        ("p,y\n0,1\n1,1\n", ("p", "p", None), r"must be different columns"),
        (f"p,y\n{ONE_TURN}", ("p", "y", None), r"rec.csv: column 'p' turns back 1 time\(s\)"),
        (f"p,y\n0,0\n{ONE_TURN}3e300,1\n", ("p", "y", None), r"rec.csv:8: p=3e\+300 is beyond 1e\+12"),
        (f"p,y\n{_scaled(TWO_TURNS, 1e-300)}", ("p", "y", None), r"rec.csv: column 'p' spans 4e-300, below"),
        (f"p,y\n{_scaled(TWO_TURNS, 1.0, 1e-300)}", ("p", "y", None), r"rec.csv: column 'y' spans 2e-300, below"),
    ],
)
def test_bad_csv_is_named_by_file_line_and_column(tmp_path, text, columns, message):
    with pytest.raises(InputError, match=message):
        read_identification_csv(write_csv(tmp_path, text), *columns, None, 0.02)


@pytest.mark.parametrize(
    "held_out_from, message",
    [
        (float("nan"), r"--held-out-from nan: expected a finite number in the 0-based row index"),
        (10.0, r"--held-out-from 10 holds nothing out \(the 0-based row index ends at 4\)"),
        (0.0, r"--held-out-from 0 leaves no data to fit"),
    ],
)
def test_held_out_from_must_leave_data_to_fit_and_to_hold_out(tmp_path, held_out_from, message):
    path = write_csv(tmp_path, "p,y\n0,0\n1,1\n2,2\n1,1\n0,0\n")
    with pytest.raises(InputError, match=message):
        read_identification_csv(path, "p", "y", None, held_out_from, 0.02)


def test_a_time_column_in_ms_is_read_in_seconds(tmp_path):
    path = write_csv(tmp_path, "t_ms,p,y\n0,0,0\n500,1,1\n1000,2,2\n1500,1,1\n2000,0,0\n2500,1,1\n")
    record = read_identification_csv(path, "p", "y", "t_ms", 2000.0, 0.02, time_unit="ms")
    assert record.time_s == pytest.approx([0.0, 0.5, 1.0, 1.5, 2.0, 2.5])
    assert record.segment.tolist() == [0, 0, 0, 0, 1, 1]


def test_the_twin_family_says_which_data_it_cannot_describe():
    rising = np.array([0.0, 1.0, 2.0, 1.0, 0.0])
    assert twin_misfit("p", "y", rising, rising) is None
    assert "'y' falls as 'p' rises" in twin_misfit("p", "y", rising, -rising)
    assert "'p' goes down to -5" in twin_misfit("p", "y", rising - 5.0, rising)


def test_the_pi_radii_are_a_setting():
    from pneubend_cli.config.identify import PlayRadiiConfig
    from pneubend_cli.identification.models.base import FitData
    from pneubend_cli.identification.models.prandtl_ishlinskii import PrandtlIshlinskiiModel

    u = ramps_through([0.0, 10.0, 3.0, 8.0, 0.0], rate_kpa_s=0.05, dt_s=1.0)
    data = FitData(u, 2.0 * u, np.ones(u.size, dtype=bool), np.zeros(1, dtype=np.int64), None)
    even = PrandtlIshlinskiiModel.fit(data, PlayRadiiConfig(placement="even", count=4)).model
    assert even.radii.tolist() == [0.0, 2.5, 5.0, 7.5]  # range / count
    spaced = PlayRadiiConfig(placement="even", spacing_input_units=1.5)
    assert PrandtlIshlinskiiModel.fit(data, spaced).model.radii == pytest.approx(np.arange(0.0, 10.0, 1.5))
    with pytest.raises(InputError, match="identify.fit.pi_radii.spacing_input_units"):
        PrandtlIshlinskiiModel.fit(data, PlayRadiiConfig(placement="even", spacing_input_units=0.1))
    with pytest.raises(InputError, match="identify.fit.pi_radii.spacing_input_units"):
        load_config(PAPER_CONFIG, ["identify.fit.pi_radii.spacing_input_units=0.5"])  # data placement: no spacing


def test_each_dead_zone_carries_the_rate_of_the_sweep_into_it(identified):
    """The major loop and the first reversal curves run at 10 kPa/s, the second at 20 kPa/s: each reversal's
    rate (the pressure's mean rate from the extreme before) is its segment's, within the pressure loop's
    rounding of the turns."""
    segment = pd.read_csv(identified.run_dir / "log.csv")["segment"].to_numpy()
    rates = pd.read_csv(identified.run_dir / "deadzones.csv")["rate_kpa_s"].to_numpy()
    protocol = {0: 10.0, 1: 10.0, 2: 20.0}
    extremes = [0, *(zone.index for zone in identified.dead_zones)]
    expected = [protocol[int(segment[(before + at) // 2])] for before, at in zip(extremes[:-1], extremes[1:])]
    assert 20.0 in expected and 10.0 in expected
    assert rates == pytest.approx(expected, rel=0.15)


def test_the_printed_tables_name_every_unit(identified):
    """Rich would take a bare ``[deg]`` in a heading for a style and drop it: every unit is printed."""
    from rich.console import Console

    from pneubend_cli.identification.outputs import dead_zone_console_table, family_console_table

    console = Console(record=True, width=240)
    console.print(dead_zone_console_table(identified.dead_zones, identified.dead_zone_threshold, identified.signals))
    console.print(family_console_table(identified.fitting, identified.signals))
    text = console.export_text()
    for heading in ("angle [deg]", "pressure [kPa]", "width [kPa]", "rate [kPa/s]", "fit RMSE [deg]",
                    "val. max [deg]"):  # fmt: skip
        assert heading in text, heading


def test_the_held_out_run_starts_at_rest_so_its_first_samples_set_no_error_peak(identified):
    """The backend is reset before the reversal curves; smoothing the pressure across that reset blended the
    major loop's last samples into the curves' first ones and started the model away from rest there, one
    residual spike that alone set the held-out maximum (1.27 deg against 0.28 on the paper's config).
    Smoothed within each run, the start's error is of the order of the rest's."""
    record = identified.record
    start = int(record.run_starts[1])
    from pneubend_cli.core.smoothing import moving_average

    smoothed = record.smoothed_pressure_kpa(11)
    assert np.array_equal(smoothed[start:], moving_average(np.asarray(record.pressure_kpa[start:], float), 11))
    table = pd.read_csv(identified.run_dir / "fit.csv")
    residual = (table["model_deg"] - table["angle_deg"]).abs().to_numpy()
    # What is left at the start is the model centred on the first measured pressure (its noise and the
    # sensor's offset), not at rest: about 0.1 deg, of the order of the largest noise peak elsewhere.
    assert residual[start : start + 50].max() < 1.5 * residual[start + 50 :].max()


def test_a_csvs_tables_are_headed_in_its_units_and_read_back_in_the_backends_names():
    signals = Signals("voltage", "V", "stroke", "mm")
    columns = csv_columns(signals, "time", "ms")
    table = pd.DataFrame({"t_s": [0.0, 0.02, 4.02], "pressure_kpa": [0.0, 1.0, 2.0], "angle_deg": [0.0, 2.5, 5.0],
                          "model_deg": [0.1, 2.4, 5.1], "segment": [0, 0, 1], "model_pi": [0.1, 2.4, 5.1]})  # fmt: skip
    written = columns.to_files(table)
    assert list(written.columns) == ["time [ms]", "voltage [V]", "stroke [mm]", "model stroke [mm]", "segment",
                                     "model_pi [mm]"]  # fmt: skip
    assert written["time [ms]"].tolist() == [0.0, 20.0, 4020.0]  # the CSV's own times, not 4020.0000000000005
    back = columns.from_files(written)
    assert list(back.columns) == list(table.columns)
    np.testing.assert_allclose(back.to_numpy(dtype=float), table.to_numpy(dtype=float), rtol=1e-15)
    assert BACKEND_COLUMNS.to_files(table).equals(table)  # a backend's tables keep the twin's names
    exact = table.assign(t_s=[0.0, 0.1 + 0.2, 4.02])  # and its times, to the last digit
    assert BACKEND_COLUMNS.to_files(exact)["t_s"].tolist() == [0.0, 0.30000000000000004, 4.02]
    assert columns.units(signals)["rate [V/s]"] == "V/s"


def test_two_quantities_headed_alike_are_refused():
    with pytest.raises(InputError, match=r"would name two columns 'width \[V\]'"):
        csv_columns(Signals("width", "V", "stroke", "mm"), None, "s")
