"""Model families: each recovers the parameters of data it generated, inverts itself, and survives its file."""

import json
import time

import numpy as np
import pytest

from pneubend_cli.config.identify import PlayRadiiConfig
from pneubend_cli.config.plant import HysteresisConfig, MechanicsConfig
from pneubend_cli.core.errors import InputError
from pneubend_cli.identification.families import branch_folds, choose, compare_families
from pneubend_cli.identification.modelfile import load_model, name_and_unit, write_model_file
from pneubend_cli.identification.models import FAMILIES, FitData
from pneubend_cli.identification.models.linear import LinearModel
from pneubend_cli.identification.models.prandtl_ishlinskii import (
    GeneralisedPIModel,
    PrandtlIshlinskiiModel,
    fitted_radii,
)
from pneubend_cli.identification.models.preisach import PreisachModel, relay_grid
from pneubend_cli.identification.models.twin import TwinModel
from pneubend_cli.identification.waveforms import ramps_through

ONE_RUN = np.zeros(1, dtype=np.int64)


def reversal_record(top: float = 4.0, step: float = 0.02) -> np.ndarray:
    """A major loop then nested reversals, as a rig's first-order reversal curves, sampled evenly."""
    turning = [top, 0.0, 0.6 * top, 0.2 * top, 0.9 * top, 0.4 * top, top, 0.1 * top, 0.7 * top, 0.0]
    return ramps_through(turning, rate_kpa_s=step, dt_s=1.0)


def all_fitted(u, y) -> FitData:
    return FitData(u, y, np.ones(u.size, dtype=bool), ONE_RUN, None)


def plays_by_hand(u, radii, weights, offset):
    """The PI operator computed independently: each play's state clipped into [u - r, u + r]."""
    z = np.full(len(radii), u[0])
    out = []
    for value in u:
        z = np.clip(z, value - np.asarray(radii), value + np.asarray(radii))
        out.append(offset + np.dot(weights, z))
    return np.array(out)


def test_pi_simulates_the_play_sum_and_recovers_its_weights():
    u = reversal_record()
    radii = fitted_radii(u, 10)
    weights = np.array([0.8, 0.0, 0.5, 0.3, 0.0, 0.2, 0.1, 0.0, 0.05, 0.0])
    model = PrandtlIshlinskiiModel(radii, weights, offset=1.5)
    y = model.simulate(u)
    assert y == pytest.approx(plays_by_hand(u, radii, weights, 1.5), abs=1e-12)
    fitted = PrandtlIshlinskiiModel.fit(all_fitted(u, y), PlayRadiiConfig(placement="even", count=10))
    assert fitted.model.radii == pytest.approx(radii)
    assert fitted.model.weights == pytest.approx(weights, abs=1e-6)
    assert fitted.model.offset == pytest.approx(1.5, abs=1e-6)


def test_pi_inverse_is_exact_on_what_the_model_reaches():
    u = reversal_record()
    model = PrandtlIshlinskiiModel(fitted_radii(u, 6), [0.5, 0.4, 0.3, 0.2, 0.1, 0.05], offset=-0.3)
    y = model.simulate(u)
    assert model.inverse(y) == pytest.approx(u, abs=1e-9)  # the input that produced y
    wanted = 2.0 + 1.5 * np.sin(np.linspace(0, 12, 3000))
    assert model.simulate(model.inverse(wanted)) == pytest.approx(wanted, abs=1e-9)


def test_gpi_recovers_its_threshold_envelope_and_weights():
    u = reversal_record()
    radii = fitted_radii(np.maximum(u - 1.1, 0.0), 8)  # the radii the fit lays over the shaped input
    weights = np.array([0.6, 0.5, 0.0, 0.3, 0.0, 0.1, 0.0, 0.0])
    truth = GeneralisedPIModel(threshold=1.1, radii=radii, weights=weights, saturation=2.5, offset=0.2)
    y = truth.simulate(u) + np.random.default_rng(3).normal(0.0, 0.002, u.size)
    fitted = GeneralisedPIModel.fit(all_fitted(u, y)).model
    assert fitted.threshold == pytest.approx(1.1, abs=0.02)
    assert fitted.saturation == pytest.approx(2.5, rel=0.03)
    assert fitted.offset == pytest.approx(0.2, abs=0.01)
    assert fitted.weights == pytest.approx(weights, abs=0.03)


def test_gpi_inverse_goes_through_the_dead_band_and_the_envelope():
    u = reversal_record()
    model = GeneralisedPIModel(1.0, fitted_radii(u, 4), [0.7, 0.4, 0.2, 0.1], saturation=3.0, offset=0.0)
    y = model.simulate(u)
    inverse = model.inverse(y)
    assert model.simulate(inverse) == pytest.approx(y, abs=1e-9)
    moving = u > 1.0
    assert inverse[moving] == pytest.approx(u[moving], abs=1e-9)
    assert np.all(inverse[~moving] == 1.0)  # below the threshold the least input that moves it: the band's edge
    beyond = model.inverse(np.array([0.0, 10.0]))  # past the asymptote (3.0): clipped just below it
    assert model.simulate(beyond)[-1] == pytest.approx(3.0 * (1 - 1e-3), rel=1e-9)


def test_preisach_recovers_relay_weights_and_inverts_by_bisection():
    u = reversal_record()
    levels = 8
    alphas, _ = relay_grid(float(u.min()), float(u.max()), levels)
    weights = np.zeros(alphas.size)
    weights[[0, 4, 9, 20, 30, 35]] = [0.5, 0.3, 0.4, 0.2, 0.6, 0.1]
    truth = PreisachModel(u.min(), u.max(), levels, weights, linear_weight=0.2, offset=0.4)
    y = truth.simulate(u)
    fitted = PreisachModel.fit(all_fitted(u, y), levels=levels, ridge=1e-12).model
    assert fitted.simulate(u) == pytest.approx(y, abs=1e-5)
    assert fitted.linear_weight == pytest.approx(0.2, abs=1e-4) and fitted.offset == pytest.approx(0.4, abs=1e-4)
    excited = [0, 4, 9, 20, 30, 35]
    assert fitted.relay_weights[excited] == pytest.approx(weights[excited], abs=1e-4)
    assert truth.simulate(truth.inverse(y)) == pytest.approx(y, abs=1e-9)


def test_every_family_survives_its_model_file(tmp_path):
    u = reversal_record()
    y = GeneralisedPIModel(0.5, fitted_radii(u, 4), [0.7, 0.4, 0.2, 0.1], 3.0, 0.1).simulate(u)
    for name, family in FAMILIES.items():
        model = family.fit(all_fitted(u, y)).model
        path = tmp_path / f"{name}.json"
        write_model_file(path, model, {"input": {"name": "u", "unit": "V"}})
        loaded, content = load_model(path)
        assert json.loads(path.read_text())["family"] == name == loaded.family
        assert loaded.simulate(u) == pytest.approx(model.simulate(u), abs=1e-12)
        assert content["has_inverse"]  # every family, the twin's included, has an inverse
        if loaded.has_inverse:
            assert loaded.inverse(y[:50]) == pytest.approx(model.inverse(y[:50]), abs=1e-12)


def test_a_bad_model_file_is_named(tmp_path):
    path = tmp_path / "m.json"
    path.write_text('{"family": "pi", "parameters": {"radii": [0, 1], "weights": [1]}}')
    with pytest.raises(InputError, match=r"m.json: parameters.offset: "):
        load_model(path)
    path.write_text('{"family": "bouc-wen", "parameters": {}}')
    with pytest.raises(InputError, match=r"family 'bouc-wen' unknown; expected one of twin, pi, gpi"):
        load_model(path)


def test_selection_chooses_the_lowest_held_out_error_and_cross_validates_without_held_out_data():
    u = reversal_record()
    y = GeneralisedPIModel(1.0, fitted_radii(u - 1.0, 8), [0.5, 0.4, 0.3, 0.1, 0, 0, 0, 0], 2.0, 0.0).simulate(u)
    y = y + np.random.default_rng(0).normal(0.0, 0.005, u.size)
    fitted = np.arange(u.size) < 0.6 * u.size
    data = FitData(u, y, fitted, ONE_RUN, None)
    fitters = {name: FAMILIES[name].fit for name in ("pi", "gpi", "linear")}
    results = compare_families(data, fitters, [])
    by_family = {r.family: r for r in results}
    assert choose(results).family == "gpi"  # the family that generated the data
    assert by_family["gpi"].rmse_validation < 3 * 0.005 < by_family["linear"].rmse_validation  # 3x the noise
    expected = np.sqrt(np.mean((by_family["pi"].prediction - y)[~fitted] ** 2))
    assert by_family["pi"].rmse_validation == pytest.approx(expected)
    # Nothing held out: four folds of whole branches, each predicted by a fit to the others.
    from pneubend_cli.identification.record import input_reversals

    turns = input_reversals(u, 0.02)
    folds = branch_folds(np.ones(u.size, dtype=bool), turns)
    assert sorted(np.unique(folds)) == [-1, 0, 1, 2, 3]
    assert np.all(folds[: turns[0][0] + 1] == -1)  # the loading curve from rest is always fitted
    assert all(np.unique(folds[a + 1 : b + 1]).size == 1 for (a, _), (b, _) in zip(turns[:-1], turns[1:]))
    crossed = compare_families(all_fitted(u, y), fitters, turns)
    assert {r.validation for r in crossed} == {"cross-validation (4 folds by branch)"}
    assert choose(crossed).family == "gpi"


def test_the_twins_lag_costs_samples_not_time_span():
    pressure = np.concatenate([np.linspace(0, 100, 200), np.full(5, 100.0), np.linspace(100, 0, 200)])
    twin = TwinModel(HysteresisConfig(), 0.0, MechanicsConfig().natural_frequency_hz, MechanicsConfig().damping_ratio)
    short = np.full(pressure.size, 0.002)
    paused = short.copy()
    paused[202] = 1e7  # one pause of four months
    started = time.perf_counter()
    long_pause = twin.simulate(pressure, None, paused)
    assert time.perf_counter() - started < 1.0
    settled = short.copy()
    settled[202] = 60.0  # long enough for the lag to settle: the same angles after the pause
    assert long_pause == pytest.approx(twin.simulate(pressure, None, settled), abs=1e-9)


def test_units_are_read_from_column_names():
    assert name_and_unit("stroke [mm]") == ("stroke", "mm")
    assert name_and_unit("voltage (V)") == ("voltage", "V")
    assert name_and_unit("pressure_kpa") == ("pressure", "kPa")
    assert name_and_unit("strain") == ("strain", None)


def test_linear_baseline_is_ordinary_least_squares():
    u = np.linspace(0, 1, 50)
    fitted = LinearModel.fit(all_fitted(u, 3.0 * u - 1.0)).model
    assert (fitted.gain, fitted.offset) == pytest.approx((3.0, -1.0))
    assert fitted.inverse(np.array([2.0])) == pytest.approx([1.0])
