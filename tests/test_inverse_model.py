"""Inverse-model feedforward: every inverse undoes its model, eq. 2 carries P_inv, the start is bumpless,
a plant that is the model is tracked by the feedforward alone, and the command line around it."""

import json

import numpy as np
import pytest

from pneubend_cli.backends.sim import SimBackend
from pneubend_cli.config.controller import Method
from pneubend_cli.config.loading import load_config
from pneubend_cli.config.plant import PlantConfig
from pneubend_cli.config.references import SineReference
from pneubend_cli.control.cascade import controller_params
from pneubend_cli.control.inverse_feedforward import configured_model, feedforward_pressure_kpa
from pneubend_cli.errors import InputError
from pneubend_cli.experiment.closed_loop import run_closed_loop
from pneubend_cli.experiment.inverse_model import CACHE_DIR, identification_key, with_inverse_model
from pneubend_cli.experiment.log_schema import LOG_COLUMNS
from pneubend_cli.identification.models import FAMILIES, FitData
from pneubend_cli.identification.models.generalised_pi import GeneralisedPIModel
from pneubend_cli.identification.models.prandtl_ishlinskii import fitted_radii
from pneubend_cli.identification.models.twin import TwinModel
from pneubend_cli.identification.waveforms import ramps_through
from pneubend_cli.references import generators
from pneubend_cli.references.resolve import build_reference

from conftest import PAPER_CONFIG, only_dir, pneubend

COL = {name: i for i, name in enumerate(LOG_COLUMNS)}
PRESSURE_TRUE = len(LOG_COLUMNS) + 1  # the sim's extra column pressure_true_kpa


def _shipped(name, config):
    ref = next(r for r in config.references if r.name == name)
    return build_reference(ref, config.controller.dt_s, 60.0, PAPER_CONFIG.parent).angle_deg


@pytest.mark.parametrize("reference", ["short_30s", "long_120s"])
def test_the_twin_family_inverse_gives_back_each_shipped_reference(paper_config, reference):
    angle = _shipped(reference, paper_config)
    model = TwinModel(PlantConfig().hysteresis, 0.5, None, None)
    pressure = model.inverse(angle)
    assert pressure[0] == 0.5  # at rest: the sensor's zero error, nothing more
    assert np.max(np.abs(model.simulate(pressure) - angle)) < 1e-9  # deg; bisection to double rounding


def _reversal_record():
    turning = [4.0, 0.0, 2.4, 0.8, 3.6, 1.6, 4.0, 0.4, 2.8, 0.0]
    u = ramps_through(turning, rate_kpa_s=0.02, dt_s=1.0)
    y = GeneralisedPIModel(0.5, fitted_radii(u, 4), [0.7, 0.4, 0.2, 0.1], 3.0, 0.1).simulate(u)
    return u, y


@pytest.mark.parametrize("family", [name for name, f in FAMILIES.items() if f.has_inverse and name != "twin"])
def test_every_fitted_inverse_composed_with_its_model_gives_back_the_output(family):
    """Tolerance 1e-6 of the output's range: analytic inverses (pi, gpi, linear) reach rounding, preisach's
    bisection its own tolerance. Outputs are the model's own, so every one is reachable.

    The input is the record's, scaled off the grid of 0.02 kPa steps: there samples fall exactly on Preisach
    relay thresholds (1.7 kPa), where an inverse one unit in the last place off (which the CPU's dot product
    decides: AMD and Intel differ) flips a relay and moves the output by its weight. Away from every threshold
    by far more than rounding, the composition holds on any CPU."""
    u, y = _reversal_record()
    fits = np.ones(u.size, dtype=bool)
    model = FAMILIES[family].fit(FitData(u, y, fits, np.zeros(1, dtype=np.int64), None)).model
    inputs = 0.0037 + 0.9871 * u
    if hasattr(model, "alphas"):
        thresholds = np.concatenate([model.alphas, model.betas])
        assert np.min(np.abs(inputs[:, None] - thresholds)) > 1e-6
    wanted = model.simulate(inputs)
    assert np.max(np.abs(model.simulate(model.inverse(wanted)) - wanted)) < 1e-6 * np.ptp(wanted)


def _log(config, method, reference, seed=0):
    backend = SimBackend(config.plant, config.controller.dt_s)
    pressure_ff = feedforward_pressure_kpa(configured_model(config), reference) if method.inverse_feedforward else None
    return run_closed_loop(backend, controller_params(config.controller, method, pressure_ff), reference, seed,
                           lambda *_: None), pressure_ff  # fmt: skip


def test_eq2_carries_the_inverse_pressure_and_the_pid_corrects_around_it(inverse_config):
    reference = _shipped("short_30s", inverse_config)
    log, p_inv = _log(inverse_config, Method.INVERSE_MODEL, reference)
    p_d = log[:, COL["pressure_ref_kpa"]]
    assert log[1:, COL["dp_ff_kpa"]] == pytest.approx(np.diff(p_inv), abs=1e-12)
    free = (p_d[1:] > 0.0) & (p_d[1:] < inverse_config.controller.outer.pressure_ref_max_kpa)  # not clamped
    assert free.mean() > 0.9
    increments = log[1:, COL["dp_ff_kpa"]] + log[1:, COL["dp_fb_kpa"]]
    assert np.diff(p_d)[free] == pytest.approx(increments[free], abs=1e-9)  # eq. 2
    assert np.all(log[:, COL["kff"]] == inverse_config.controller.feedforward.kff_kpa_s_per_deg)  # FF-D unused


@pytest.mark.parametrize("method", [Method.INVERSE_MODEL, Method.INVERSE_MODEL_FB_ADAPTIVE])
def test_the_start_is_bumpless_even_from_a_bent_reference(inverse_config, method):
    # A reference starting at 40 deg, where P_inv(0) is about 100 kPa: the first increment is 0, not a jump.
    config = SineReference(kind="sine", name="s", duration_s=4.0, offset_deg=40.0, amplitude_deg=5.0, frequency_hz=0.5)
    reference = generators.sine(config, 0.002)
    log, p_inv = _log(inverse_config, method, reference)
    assert p_inv[0] > 80.0
    assert log[0, COL["dp_ff_kpa"]] == 0.0
    p_d = log[:50, COL["pressure_ref_kpa"]]
    assert p_d[0] == pytest.approx(log[0, COL["dp_fb_kpa"]], abs=1e-12)  # the feedback's first increment alone
    assert p_d[0] < 0.05 * p_inv[0]
    # Every early step is the feedback's plus the model's own (small) increment: never P_inv(0) at once.
    assert np.diff(p_d) == pytest.approx(log[1:50, COL["dp_fb_kpa"]] + np.diff(p_inv[:50]), abs=1e-9)
    assert log[1:50, COL["dp_ff_kpa"]] == pytest.approx(np.diff(p_inv[:50]), abs=1e-12)


def test_on_a_plant_that_is_the_model_the_feedforward_alone_tracks(twin_model_file):
    """No noise, no creep, a mechanical lag 50 times faster than the twin's, feedback gains 1e-9 of Table I.

    The inverse itself is exact (round trip 1e-9 deg, above); what remains is the inner
    pressure loop's error. Computed independently of the controller, the model driven by the
    pressure the plant actually had must give the measured angle (the plant is the model), and
    the tracking error must be the model's response to that pressure, within the fast lag's
    and the 1/64 deg quantisation's share.
    """
    overrides = [
        f"controller.inverse_model.path={twin_model_file}", "controller.outer.kp_kpa_per_deg=1e-10",
        "controller.outer.ki_kpa_per_deg_s=0", "plant.sensors.angle_noise_rms_deg=0",
        "plant.sensors.pressure_noise_rms_kpa=0", "plant.mechanics.natural_frequency_hz=200",
        "plant.mechanics.damping_ratio=1.0", "plant.sensors.pressure_offset_kpa=0.5",
    ]  # fmt: skip
    config = load_config(PAPER_CONFIG, overrides)
    slow = SineReference(kind="sine", name="s", duration_s=40.0, offset_deg=25.0, amplitude_deg=20.0,
                         frequency_hz=0.05)  # fmt: skip
    reference = generators.sine(slow, 0.002)
    reference = np.clip(reference - reference[0], 0.0, None)  # from rest, 0 -> 40 deg and back
    log, p_inv = _log(config, Method.INVERSE_MODEL, reference)
    model = configured_model(config)
    angle = log[:, COL["angle_deg"]]
    measured_scale_pressure = log[:, PRESSURE_TRUE] + 0.5
    model_angle = model.simulate(np.concatenate([[0.5], measured_scale_pressure[:-1]]))  # reading after tick k-1
    assert np.max(np.abs(model_angle - angle)) < 0.05  # the plant is the model (1/64 deg quantisation, fast lag)
    error = reference - angle
    predicted = reference - model_angle  # the model's response to the inner loop's pressure error
    assert np.sqrt(np.mean((error - predicted) ** 2)) < 0.02
    rmse = np.sqrt(np.mean(error**2))
    assert rmse < 1.5  # deg: measured 1.33, most of it where the exhaust is slow near atmosphere
    # The feedforward does the tracking: without it (the same near-zero feedback) the error is the reference.
    unfed, _ = _log(config, Method.PID, reference)
    assert np.sqrt(np.mean((reference - unfed[:, COL["angle_deg"]]) ** 2)) > 10 * rmse


def test_the_cache_key_follows_the_plant_and_a_cached_model_is_used(tmp_path, paper_config, twin_model_file):
    varied = load_config(PAPER_CONFIG, ["plant.mechanics.damping_ratio=0.7"])
    assert identification_key(paper_config) == identification_key(load_config(PAPER_CONFIG))
    assert identification_key(varied) != identification_key(paper_config)
    cached = tmp_path / CACHE_DIR / identification_key(paper_config)
    cached.mkdir(parents=True)
    (cached / "hysteresis_model.json").write_text(twin_model_file.read_text())
    told = []
    config = with_inverse_model(paper_config, tmp_path, told.append)
    assert config.controller.inverse_model.path == (cached / "hysteresis_model.json").resolve()
    assert "cached" in told[0]


def test_compare_with_a_model_adds_the_inverse_rows(tmp_path, twin_model_file):
    done = pneubend("compare", PAPER_CONFIG, "-t", "short_30s", "--model", twin_model_file, "--out", tmp_path)
    assert done.returncode == 0, done.stderr
    summary = (only_dir(tmp_path) / "summary.csv").read_text().splitlines()
    methods = [line.split(",")[1] for line in summary[1:]]
    assert methods == [m.value for m in Method]  # the five, then the inverse-model two
    assert "Inverse-FF+FB-adaptive" in done.stdout


@pytest.mark.parametrize("content", [None, "{not json", '{"family": "pi"}'])
def test_a_missing_or_invalid_model_file_is_named_with_exit_2(tmp_path, content):
    path = tmp_path / "model.json"
    if content is not None:
        path.write_text(content)
    done = pneubend("compare", PAPER_CONFIG, "-t", "short_30s", "--model", path, "--out", tmp_path / "out")
    assert done.returncode == 2 and str(path) in done.stderr.replace("\n", "")
    assert "Traceback" not in done.stderr and not (tmp_path / "out").exists()


def test_run_with_a_bad_configured_model_is_refused(tmp_path):
    bad = tmp_path / "m.json"
    bad.write_text(json.dumps({"family": "nope", "parameters": {}}))
    done = pneubend("run", PAPER_CONFIG, "-m", "inverse_model", "--set", f"controller.inverse_model.path={bad}",
                    "--out", tmp_path / "out")  # fmt: skip
    assert done.returncode == 2 and "family 'nope' unknown" in done.stderr
    with pytest.raises(InputError, match="controller.inverse_model.path"):
        configured_model(load_config(PAPER_CONFIG))


def test_run_and_the_evaluation_path_agree_for_the_inverse_model(tmp_path, twin_model_file):
    from pneubend_cli.evaluation import evaluate, evaluation_task

    done = pneubend("run", PAPER_CONFIG, "-m", "inverse_model_fb_adaptive", "-t", "short_30s", "--seed", "3",
                    "--set", f"controller.inverse_model.path={twin_model_file}", "--out", tmp_path)  # fmt: skip
    assert done.returncode == 0, done.stderr
    metrics = json.loads((only_dir(tmp_path) / "metrics.json").read_text())
    config = load_config(PAPER_CONFIG, [f"controller.inverse_model.path={twin_model_file}"])
    (outcome,) = evaluate([evaluation_task(config, Method.INVERSE_MODEL_FB_ADAPTIVE, _shipped("short_30s", config), 3)])
    # The run sums its metrics chunk by chunk, the evaluation path over the whole run: the sums group the same
    # ticks differently, so they agree to 1e-12 relative (design reference §7); a maximum is exact either way.
    assert metrics["rmse_deg"] == pytest.approx(outcome.metrics.rmse_deg, rel=1e-12)
    assert metrics["e_max_deg"] == outcome.metrics.e_max_deg


def test_compare_of_inverse_model_methods_alone_on_a_paper_reference(tmp_path, twin_model_file):
    """The paper published no row for this project's inverse-model methods: the tables have no paper block
    then, rather than an empty one (which used to fail the whole compare)."""
    done = pneubend("compare", PAPER_CONFIG, "-m", "inverse_model", "--model", twin_model_file, "-t", "short_30s",
                    "--out", tmp_path)  # fmt: skip
    assert done.returncode == 0, done.stderr
    summary = (only_dir(tmp_path) / "summary.md").read_text()
    assert "| Inverse-FF |" in summary and "paper" not in summary.split("reference `short_30s`")[1].lower()
