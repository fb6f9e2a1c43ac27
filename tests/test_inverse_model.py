"""Inverse-model feedforward: every inverse undoes its model, P_d = P_inv + the feedback, tracking recovers
after a clamp,
a plant that is the model is tracked by the feedforward alone, and the command line around it."""

import json

import numpy as np
import pytest

from pneubend_cli.backends.sim import SimBackend
from pneubend_cli.config.controller import Method
from pneubend_cli.config.loading import load_config
from pneubend_cli.config.plant import PlantConfig
from pneubend_cli.control.cascade import controller_params
from pneubend_cli.core.errors import InputError
from pneubend_cli.core.log_schema import LOG_COLUMNS
from pneubend_cli.evaluation.closed_loop import run_closed_loop
from pneubend_cli.experiment.inverse_model import CACHE_DIR, identification_key, with_inverse_model
from pneubend_cli.identification.inverse import configured_model, feedforward_pressure_kpa, method_feedforward
from pneubend_cli.identification.models import FAMILIES, FitData
from pneubend_cli.identification.models.prandtl_ishlinskii import GeneralisedPIModel, fitted_radii
from pneubend_cli.identification.models.twin import TwinModel
from pneubend_cli.identification.waveforms import ramps_through
from pneubend_cli.references import generators
from pneubend_cli.references.config import SineReference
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


def test_p_d_is_the_inverse_pressure_plus_the_accumulated_feedback(inverse_config):
    reference = _shipped("short_30s", inverse_config)
    log, p_inv = _log(inverse_config, Method.INVERSE_MODEL, reference)
    p_d = log[:, COL["pressure_ref_kpa"]]
    assert np.cumsum(log[:, COL["dp_ff_kpa"]]) == pytest.approx(p_inv, abs=1e-9)  # the increments sum to P_inv
    free = (p_d > 0.0) & (p_d < inverse_config.controller.outer.pressure_ref_max_kpa)  # not clamped
    both = free[1:] & free[:-1]
    feedback = p_d - p_inv  # F, positional form: P_d = P_inv + F
    assert np.diff(feedback)[both] == pytest.approx(log[1:, COL["dp_fb_kpa"]][both], abs=1e-9)
    assert np.all(log[:, COL["kff"]] == inverse_config.controller.feedforward.kff_kpa_s_per_deg)  # FF-D unused


@pytest.mark.parametrize("method", [Method.INVERSE_MODEL, Method.INVERSE_MODEL_FB_ADAPTIVE])
def test_from_a_bent_reference_the_model_pressure_is_asked_at_once(inverse_config, method):
    # A reference starting at 40 deg, where P_inv(0) is about 100 kPa: P_d starts there, plus the feedback.
    config = SineReference(kind="sine", name="s", duration_s=4.0, offset_deg=40.0, amplitude_deg=5.0, frequency_hz=0.5)
    reference = generators.sine(config, 0.002)
    log, p_inv = _log(inverse_config, method, reference)
    assert p_inv[0] > 80.0
    assert log[0, COL["dp_ff_kpa"]] == p_inv[0]
    assert log[0, COL["pressure_ref_kpa"]] == pytest.approx(p_inv[0] + log[0, COL["dp_fb_kpa"]], abs=1e-12)


def _clamp_config(inverse_config, *overrides):
    return load_config(PAPER_CONFIG, [
        f"controller.inverse_model.path={inverse_config.controller.inverse_model.path}",
        "controller.outer.pressure_ref_max_kpa=120", "identify.max_pressure_kpa=120", *overrides,
    ])  # fmt: skip


T_S = np.arange(0.0, 20.0, 0.002)
SINE_DEG = 25.0 - 5.0 * np.cos(2 * np.pi * 0.25 * T_S)  # 20-30 deg, never back to rest
BUMP = (T_S >= 8.0) & (T_S < 12.0)


def _rms_error(log, start_s, stop_s):
    window = (T_S >= start_s) & (T_S < stop_s)
    return np.sqrt(np.mean((log[window, COL["ref_deg"]] - log[window, COL["angle_deg"]]) ** 2))


def test_tracking_recovers_after_p_d_sat_at_its_clamp(inverse_config):
    """The sine, and the same sine with a bump of 25 deg in 8-12 s whose P_inv (177 kPa) is past the 120 kPa
    clamp. After the clamp the error must be that of the run without the bump (an independent run that never
    clamps past its start-up) to within 5 %, and no worse than before the clamp."""
    config = _clamp_config(inverse_config)
    bumped = SINE_DEG + np.where(BUMP, 25.0 * np.sin(np.pi * (T_S - 8.0) / 4.0) ** 2, 0.0)
    plain, _ = _log(config, Method.INVERSE_MODEL, SINE_DEG)
    clamped, p_inv = _log(config, Method.INVERSE_MODEL, bumped)
    assert p_inv.max() > 170.0 and np.mean(clamped[BUMP, COL["pressure_ref_kpa"]] == 120.0) > 0.3
    assert not np.any(plain[T_S > 2.0, COL["pressure_ref_kpa"]] == 120.0)  # only in the start-up transient
    assert _rms_error(clamped, 4.0, 8.0) == _rms_error(plain, 4.0, 8.0)  # the same ticks until the bump
    assert _rms_error(clamped, 14.0, 20.0) == pytest.approx(_rms_error(plain, 14.0, 20.0), rel=0.05)
    assert _rms_error(clamped, 16.0, 20.0) == pytest.approx(_rms_error(plain, 16.0, 20.0), rel=0.05)
    assert _rms_error(clamped, 16.0, 20.0) < 1.05 * _rms_error(clamped, 4.0, 8.0)  # back to the pre-clamp level


def test_with_feedforward_alone_a_bent_reference_keeps_the_model_offset(inverse_config):
    """Feedback 1e-9 of Table I: the model's pressure alone tracks the sine from its first tick. An increment
    form that starts bumpless from P_d = 0 would lack P_inv(0) (32 kPa) for the whole run: 13.6 deg RMSE."""
    config = _clamp_config(
        inverse_config, "controller.outer.kp_kpa_per_deg=1e-10", "controller.outer.ki_kpa_per_deg_s=0"
    )
    log, p_inv = _log(config, Method.INVERSE_MODEL, SINE_DEG)
    assert p_inv[0] > 30.0
    assert _rms_error(log, 4.0, 20.0) < 1.5  # deg: measured 0.86 in 4-8 s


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
    assert not (tmp_path / "out").exists()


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
    reference = _shipped("short_30s", config)
    feedforward = method_feedforward(config, Method.INVERSE_MODEL_FB_ADAPTIVE, reference)
    (outcome,) = evaluate([evaluation_task(config, Method.INVERSE_MODEL_FB_ADAPTIVE, reference, 3, feedforward)])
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
