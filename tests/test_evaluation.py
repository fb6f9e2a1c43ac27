"""The evaluation path: metrics equal to the closed loop's, bit for bit, in pieces and on threads; divergence."""

import numpy as np
import pytest

from pneubend_cli.analysis.metrics import tracking_metrics
from pneubend_cli.backends.sim import SimBackend
from pneubend_cli.config.controller import Method
from pneubend_cli.config.loading import load_config
from pneubend_cli.control.cascade import controller_params
from pneubend_cli.core.errors import Diverged
from pneubend_cli.core.log_schema import LOG_COLUMNS
from pneubend_cli.evaluation import Evaluation, evaluate, evaluation_task
from pneubend_cli.evaluation.closed_loop import run_closed_loop
from pneubend_cli.identification.inverse import method_feedforward
from pneubend_cli.references import generators
from pneubend_cli.references.config import SineReference

from conftest import PAPER_CONFIG

COL = {name: i for i, name in enumerate(LOG_COLUMNS)}


def _sine(seconds=6.0, amplitude_deg=20.0, frequency_hz=0.5):
    config = SineReference(kind="sine", name="s", duration_s=seconds, offset_deg=30.0, amplitude_deg=amplitude_deg,
                           frequency_hz=frequency_hz)  # fmt: skip
    return generators.sine(config, 0.002)


def _logged(config, method, reference, seed):
    backend = SimBackend(config.plant, config.controller.dt_s)
    params = controller_params(config.controller, method, method_feedforward(config, method, reference))
    return run_closed_loop(backend, params, reference, seed, lambda *_: None)


@pytest.mark.parametrize("method", list(Method))
def test_metrics_equal_the_logged_closed_loop_bit_for_bit(inverse_config, method):
    reference = _sine()
    log = _logged(inverse_config, method, reference, 7)
    feedforward = method_feedforward(inverse_config, method, reference)
    (outcome,) = evaluate([evaluation_task(inverse_config, method, reference, 7, feedforward)])
    assert outcome.diverged is None and outcome.ticks == reference.size
    assert outcome.metrics == tracking_metrics(log[:, COL["ref_deg"]], log[:, COL["angle_deg"]])


def test_clamp_and_saturation_fractions_count_the_logged_ticks():
    # A low pressure limit and a stiff inner loop: the clamp and the valve's ends are both reached.
    limits = ["controller.outer.pressure_ref_max_kpa=60", "identify.max_pressure_kpa=50"]
    config = load_config(PAPER_CONFIG, [*limits, "controller.inner.kp_v_per_kpa=2"])
    reference = _sine(amplitude_deg=28.0, frequency_hz=2.0)
    log = _logged(config, Method.TWO_DOF, reference, 1)
    (outcome,) = evaluate([evaluation_task(config, Method.TWO_DOF, reference, 1)])
    at_clamp = np.mean(log[:, COL["pressure_ref_kpa"]] >= 60.0)
    saturated = np.mean((log[:, COL["valve_v"]] <= 0.0) | (log[:, COL["valve_v"]] >= 10.0))
    assert 0.05 < at_clamp < 0.95 and 0.01 < saturated < 0.95
    assert outcome.clamp_fraction == at_clamp
    assert outcome.valve_saturated_fraction == saturated


def test_pieces_threads_and_batch_neighbours_change_nothing(paper_config):
    short, long = _sine(3.0), _sine(8.0)
    tasks = [evaluation_task(paper_config, m, r, s) for m in (Method.PID, Method.TWO_DOF) for r in (short, long)
             for s in (0, 1)]  # fmt: skip
    whole = evaluate(tasks, threads=1)
    assert whole == evaluate(tasks, threads=2)
    assert [evaluate([t])[0] for t in tasks[:2]] == whole[:2]
    pieces = Evaluation(tasks)
    for fraction in (0.25, 0.5, 0.9, 1.0):
        pieces.advance(fraction, threads=2)
    assert pieces.outcomes() == whole


def test_partial_metrics_are_those_of_the_ticks_run_so_far(paper_config):
    reference = _sine(6.0)
    task = evaluation_task(paper_config, Method.FB_ADAPTIVE, reference, 4)
    evaluation = Evaluation([task])
    evaluation.advance(0.5)
    (half,) = evaluation.outcomes()
    log = _logged(paper_config, Method.FB_ADAPTIVE, reference, 4)
    assert half.ticks == reference.size // 2
    assert half.metrics == tracking_metrics(log[: half.ticks, COL["ref_deg"]], log[: half.ticks, COL["angle_deg"]])


def test_only_active_tasks_advance(paper_config):
    reference = _sine(2.0)
    tasks = [evaluation_task(paper_config, Method.PID, reference, s) for s in (0, 1)]
    evaluation = Evaluation(tasks)
    evaluation.advance(0.5)
    evaluation.advance(1.0, active=[False, True])
    first, second = evaluation.outcomes()
    assert first.ticks == reference.size // 2 and second.ticks == reference.size


@pytest.mark.parametrize(
    "override, method, quantity",
    [("plant.mechanics.natural_frequency_hz=900", Method.PID, "angle_deg"),  # the twin's mechanics
     ("controller.tuner.feedback.m1_kpa_per_deg_s=1e12", Method.FB_ADAPTIVE, "dp_fb_kpa"),  # a controller output
     ("controller.tuner.feedforward.m2_kpa_per_deg=1e12", Method.TWO_DOF, "dp_ff_kpa")],
)  # fmt: skip
def test_a_diverging_loop_is_reported_with_its_tick_not_as_metrics(paper_config, override, method, quantity):
    reference = _sine(4.0)
    config = load_config(PAPER_CONFIG, [override])
    fine, diverged = evaluate(
        [evaluation_task(paper_config, method, reference, 0), evaluation_task(config, method, reference, 0)]
    )
    assert fine.metrics is not None and fine.diverged is None
    assert diverged.metrics is None and diverged.diverged.quantity == quantity
    # One rule on both paths: the logged loop stops at the same log row, naming the same quantity.
    with pytest.raises(Diverged) as stopped:
        _logged(config, method, reference, 0)
    assert (stopped.value.tick, stopped.value.quantity) == (diverged.diverged.tick, diverged.diverged.quantity)
    assert 0 < stopped.value.tick < reference.size
    assert stopped.value.time_s == pytest.approx(diverged.diverged.time_s)
    assert diverged.ticks == diverged.diverged.tick  # the rows before the bad one, as the run's log keeps
    assert evaluate([evaluation_task(config, method, reference, 0)], threads=1) == [diverged]  # alone as paired


def test_a_pair_runs_each_task_as_alone_even_when_one_diverges(paper_config):
    # Tasks of one length and period run in pairs, their plants interleaved: each must end as it would alone,
    # the partner of a diverged task included (it goes on alone from the tick the pair stopped at).
    reference = _sine(4.0)
    diverging = load_config(PAPER_CONFIG, ["plant.mechanics.natural_frequency_hz=900"])
    coarse = load_config(PAPER_CONFIG, ["plant.max_substep_s=0.001"])  # fewer sub-steps than its partner
    runs = [(paper_config, Method.TWO_DOF, 3), (diverging, Method.PID, 0), (coarse, Method.FB_ADAPTIVE, 5),
            (paper_config, Method.PID, 1)]  # fmt: skip
    tasks = [evaluation_task(config, method, reference, seed) for config, method, seed in runs]
    paired = evaluate(tasks, threads=1)
    alone = [evaluate([task], threads=1)[0] for task in tasks]
    assert paired == alone
    assert paired[1].diverged is not None and paired[0].ticks == paired[2].ticks == reference.size
    log = _logged(paper_config, Method.TWO_DOF, reference, 3)
    assert paired[0].metrics == tracking_metrics(log[:, COL["ref_deg"]], log[:, COL["angle_deg"]])
