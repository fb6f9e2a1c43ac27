"""The closed loop on the twin, checked against independent computations."""

import math

import numpy as np
import pytest

from pneubend_cli.analysis.metrics import tracking_metrics
from pneubend_cli.backends.sim import SimBackend
from pneubend_cli.config.controller import PAPER_METHODS, ControllerConfig, Method
from pneubend_cli.config.loading import load_config
from pneubend_cli.config.plant import HysteresisConfig, PlantConfig
from pneubend_cli.control.cascade import controller_params
from pneubend_cli.core.log_schema import LOG_COLUMNS
from pneubend_cli.evaluation.closed_loop import run_closed_loop
from pneubend_cli.references.generators import waypoint_schedule
from pneubend_cli.references.resolve import build_reference

from conftest import ROOT

COL = {name: i for i, name in enumerate(LOG_COLUMNS + SimBackend.extra_columns)}
CONTROLLER = ControllerConfig()
DT = CONTROLLER.dt_s


class TickByTick:
    """The sim behind the plain Backend protocol, so the loop cannot use its compiled path."""

    def __init__(self, sim):
        self.sim, self.name, self.dt_s, self.extra_columns = sim, "tick", sim.dt_s, sim.extra_columns

    def reset(self, seed):
        return self.sim.reset(seed)

    def step(self, valve_v):
        return self.sim.step(valve_v)

    def extra_values(self):
        return self.sim.extra_values()

    def vent(self):
        return self.sim.vent()

    def run_report(self):
        return self.sim.run_report()

    def close(self):
        self.sim.close()


def ignore(*_):
    pass


def test_compiled_loop_equals_tick_by_tick_loop(paper_config):
    reference = build_reference(paper_config.references[0], DT, 60.0, ROOT / "configs").angle_deg[:3000]
    params = controller_params(CONTROLLER, Method.TWO_DOF)
    compiled = run_closed_loop(SimBackend(PlantConfig(), DT), params, reference, 5, ignore, chunk_ticks=700)
    stepped = run_closed_loop(TickByTick(SimBackend(PlantConfig(), DT)), params, reference, 5, ignore, chunk_ticks=700)
    np.testing.assert_array_equal(compiled, stepped)


def test_same_seed_same_run_other_seed_other_noise(paper_config):
    reference = np.full(1000, 20.0)
    params = controller_params(CONTROLLER, Method.PID)
    a = run_closed_loop(SimBackend(PlantConfig(), DT), params, reference, 1, ignore)
    b = run_closed_loop(SimBackend(PlantConfig(), DT), params, reference, 1, ignore)
    c = run_closed_loop(SimBackend(PlantConfig(), DT), params, reference, 2, ignore)
    assert np.array_equal(a, b) and not np.array_equal(a, c)


def test_steady_state_pressure_is_the_inverse_static_map():
    """Without hysteresis the integral action settles the angle on the reference, so the
    chamber pressure must settle where the output map gives that angle."""
    hysteresis = HysteresisConfig(band_fractions=[0.0], weights=[1.0])
    plant = PlantConfig(hysteresis=hysteresis)
    target = 30.0
    log = run_closed_loop(
        SimBackend(plant, DT), controller_params(CONTROLLER, Method.PID), np.full(7500, target), 0, ignore
    )
    settled = log[-2500:]
    gain, scale = hysteresis.angle_gain_deg_per_kpa, hysteresis.saturation_pressure_kpa
    expected_kpa = -scale * math.log(1 - target / (gain * scale))
    assert settled[:, COL["pressure_true_kpa"]].mean() == pytest.approx(expected_kpa, abs=0.3)
    assert settled[:, COL["angle_true_deg"]].mean() == pytest.approx(target, abs=0.02)
    # The pressure sensor's zero error (0.5 kPa) shows in what the controller reads.
    offset = settled[:, COL["pressure_kpa"]].mean() - settled[:, COL["pressure_true_kpa"]].mean()
    assert offset == pytest.approx(plant.sensors.pressure_offset_kpa, abs=0.05)


@pytest.fixture(scope="module")
def shipped_runs(paper_config):
    spec = load_config(ROOT / "trajectories" / "shipped.yaml")
    runs = {}
    for ref_config, schedule_config in zip(paper_config.references, spec.references):
        reference = build_reference(ref_config, DT, 60.0, ROOT / "configs").angle_deg
        for method in (Method.PID, Method.FF_STATIC):
            log = run_closed_loop(
                SimBackend(PlantConfig(), DT), controller_params(CONTROLLER, method), reference, 0, ignore
            )
            runs[ref_config.name, method] = log
        runs[ref_config.name, "u_turns"] = waypoint_schedule(schedule_config)[0][1:-1]
    return runs


@pytest.mark.parametrize("reference, low, high", [("short_30s", 1.3, 3.9), ("long_120s", 0.9, 2.8)])
def test_pid_error_is_of_the_papers_order_and_feedforward_beats_it(shipped_runs, reference, low, high):
    pid = shipped_runs[reference, Method.PID]
    ff = shipped_runs[reference, Method.FF_STATIC]
    pid_rmse = tracking_metrics(pid[:, COL["ref_deg"]], pid[:, COL["angle_deg"]]).rmse_deg
    ff_rmse = tracking_metrics(ff[:, COL["ref_deg"]], ff[:, COL["angle_deg"]]).rmse_deg
    assert low <= pid_rmse <= high
    assert ff_rmse < pid_rmse


@pytest.mark.parametrize("reference", ["short_30s", "long_120s"])
def test_pid_error_peaks_follow_the_u_turns(shipped_runs, reference):
    log = shipped_runs[reference, Method.PID]
    error = np.abs(log[:, COL["err_deg"]])
    t = log[:, COL["t_s"]]
    after_u_turn = np.zeros(t.size, dtype=bool)
    for u_turn in shipped_runs[reference, "u_turns"]:
        after_u_turn |= (t >= u_turn) & (t <= u_turn + 0.8)
    # The largest error is just after a U-turn, and errors there are twice as large as elsewhere on average.
    assert after_u_turn[np.argmax(error)]
    assert error[after_u_turn].mean() > 2.0 * error[~after_u_turn].mean()


def paper_order(values):
    """PID > FF-static > FF-adaptive, FF-static > FB-adaptive, and both adaptive > 2DoF (paper Tables III, IV)."""
    v = values
    return (
        v[Method.PID] > v[Method.FF_STATIC] > v[Method.FF_ADAPTIVE]
        and v[Method.FF_STATIC] > v[Method.FB_ADAPTIVE]
        and min(v[Method.FF_ADAPTIVE], v[Method.FB_ADAPTIVE]) > v[Method.TWO_DOF]
    )


@pytest.mark.parametrize("reference", ["short_30s", "long_120s"])
def test_default_twin_ranks_the_methods_as_the_paper_does(paper_config, reference):
    ref_config = next(r for r in paper_config.references if r.name == reference)
    angle = build_reference(ref_config, DT, 60.0, ROOT / "configs").angle_deg
    rmse, var = {}, {}
    for method in PAPER_METHODS:
        log = run_closed_loop(SimBackend(PlantConfig(), DT), controller_params(CONTROLLER, method), angle, 0, ignore)
        metrics = tracking_metrics(log[:, COL["ref_deg"]], log[:, COL["angle_deg"]])
        rmse[method], var[method] = metrics.rmse_deg, metrics.var_deg2
    assert paper_order(rmse), rmse
    assert paper_order(var), var
