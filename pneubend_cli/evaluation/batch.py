"""Tasks to metrics: the evaluation path shared by `sweep` and `tune` (design reference §6).

A task is one closed loop on the twin: controller parameters (a method, gains), plant
parameters, a reference sampled at the control rate, and a noise seed. `evaluate` runs
a batch of tasks on threads and returns each task's tracking metrics, the fractions of
ticks at the pressure clamp and with the valve saturated, and whether it diverged;
nothing is written. `Evaluation` does the same in pieces (a tuner stops hopeless
trials early on the metrics so far).

Noise: like the sim backend, each task draws two standard normals per reading from
`np.random.default_rng(seed)` (one pair at reset, then one per tick), so a task's
metrics equal those of `pneubend run` with the same config, method, reference and seed.

Threads: tasks that run the same ticks at one control period go in pairs, one kernel
call each (`kernel.advance_pair`, the two plants interleaved, each bit for bit as
alone). A pair's or a single task's piece (noise draws, compiled loop, metrics) runs on
one thread, and all three release the GIL, so the threads of a batch run side by side.
"""

import os
from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from functools import cache
from typing import NamedTuple

import numpy as np

from pneubend_cli.analysis.metrics import TrackingMetrics, check_skip, settling_ticks, tracking_metrics
from pneubend_cli.config.controller import Method
from pneubend_cli.config.experiment import ExperimentConfig
from pneubend_cli.control.cascade import ControllerParams, controller_params, initial_controller_state
from pneubend_cli.core.errors import Divergence
from pneubend_cli.evaluation import kernel
from pneubend_cli.evaluation.divergence import column_bounds
from pneubend_cli.plant import actuator
from pneubend_cli.plant.sensors import draw_noise

# The unit in which processor cores share memory: two threads writing into one line take turns.
CACHE_LINE_BYTES = 64


@dataclass(frozen=True)
class EvaluationTask:
    controller: ControllerParams
    plant: actuator.PlantParams
    noise_rms: tuple[float, float]  # angle deg, pressure kPa
    reference_deg: np.ndarray  # one value per control tick
    seed: int
    skip_ticks: int = 0  # the settling window left out of the metrics (config metrics.skip_s)


class Outcome(NamedTuple):
    """One task's result over the ticks it ran; `metrics` is None if it diverged."""

    metrics: TrackingMetrics | None
    ticks: int
    clamp_fraction: float  # ticks with the pressure reference at its upper clamp
    valve_saturated_fraction: float  # ticks with the valve command at either end of its range
    diverged: Divergence | None


def evaluation_task(
    config: ExperimentConfig,
    method: Method,
    reference_deg: np.ndarray,
    seed: int,
    feedforward_pressure_kpa: np.ndarray | None = None,
) -> EvaluationTask:
    """The task of running `method` from a validated config on `reference_deg` with `seed`.

    An inverse-model method takes its P_inv on this reference as `feedforward_pressure_kpa`
    (`identification.inverse.method_feedforward`, computed once where many tasks share a model and
    reference).
    """
    sensors = config.plant.sensors
    skip = settling_ticks(config)
    check_skip(skip, len(reference_deg), "of this task", config.metrics.skip_s)
    return EvaluationTask(
        controller=controller_params(config.controller, method, feedforward_pressure_kpa),
        plant=actuator.plant_params(config.plant),
        noise_rms=(sensors.angle_noise_rms_deg, sensors.pressure_noise_rms_kpa),
        reference_deg=np.ascontiguousarray(reference_deg, dtype=float),
        seed=seed,
        skip_ticks=skip,
    )


def evaluate(tasks: Sequence[EvaluationTask], threads: int | None = None) -> list[Outcome]:
    """Run every task to the end of its reference; one outcome per task, in order."""
    evaluation = Evaluation(tasks)
    evaluation.advance(1.0, threads)
    return evaluation.outcomes()


class Evaluation:
    """A batch of tasks in flight, advanced in pieces by the fraction of each reference run so far."""

    def __init__(self, tasks: Sequence[EvaluationTask]):
        self.tasks = list(tasks)
        n = len(self.tasks)
        self._rngs = [np.random.default_rng(t.seed) for t in self.tasks]
        self._ticks = np.array([t.reference_deg.size for t in self.tasks], dtype=np.int64)
        self._done = np.zeros(n, dtype=np.int64)
        self._angles = [np.full(t.reference_deg.size, np.nan) for t in self.tasks]
        # A task's small state arrays, written tick by tick, each on cache lines of its own: threads running
        # neighbouring tasks would otherwise fight over a shared line at every sub-step.
        self._plant_states = [_own_lines(actuator.initial_state(t.plant)) for t in self.tasks]
        self._controller_states = [
            _own_lines(np.array(initial_controller_state(t.controller, t.reference_deg[0]), dtype=float))
            for t in self.tasks
        ]
        self._readings = [_own_lines(np.zeros(2)) for _ in self.tasks]
        for i, task in enumerate(self.tasks):  # the reading at reset, as SimBackend.reset takes it
            noise = self._draw_noise(i, 1)[0]
            self._readings[i][:] = actuator.read_sensors(task.plant, self._plant_states[i], noise[0], noise[1])
        self._counters = [_own_lines(np.array([0, 0, -1, 0], dtype=np.int64)) for _ in self.tasks]  # DIVERGED_TICK -1
        self._rows = [_own_lines(np.zeros(len(kernel.COLUMNS))).reshape(1, -1) for _ in self.tasks]  # scratch rows
        self._bounds = column_bounds(kernel.COLUMNS)
        self._outcomes = [self._outcome(i) for i in range(n)]

    def advance(self, fraction: float, threads: int | None = None, active: Sequence[bool] | None = None) -> None:
        """Run each (active) task up to `fraction` (0..1] of its reference, on `threads` threads."""
        stops = np.maximum(self._done, np.round(self._ticks * min(fraction, 1.0)).astype(np.int64))
        if active is not None:
            stops = np.where(np.asarray(active, dtype=bool), stops, self._done)
        running = [counters[kernel.DIVERGED_TICK] < 0 for counters in self._counters]
        todo = [i for i in range(len(self.tasks)) if stops[i] > self._done[i] and running[i]]
        groups = _pairs(todo, [(int(self._done[i]), int(stops[i]), self.tasks[i].controller.dt_s) for i in todo])

        def run(group: tuple[int, ...]) -> None:
            # All of a group's piece on one thread: the noise (NumPy draws without the GIL), the ticks
            # and the metrics (compiled, without the GIL too), so threads share no serial work.
            start, stop = int(self._done[group[0]]), int(stops[group[0]])
            noises = {i: self._draw_noise(i, stop - start) for i in group}
            ran = start
            if len(group) == 2:
                ran = kernel.advance_pair(*(self._lane(i, noises[i]) for i in group), start, stop)
            for i in group:  # alone: a single task, or the one left running when its pair's other diverged
                if ran < stop and self._counters[i][kernel.DIVERGED_TICK] < 0:
                    kernel.advance_task(self._lane(i, noises[i][ran - start :]), ran, stop)
                diverged_tick = self._counters[i][kernel.DIVERGED_TICK]
                self._done[i] = diverged_tick if diverged_tick >= 0 else stop  # a run's log keeps the rows before
                self._outcomes[i] = self._outcome(i)

        workers = min(threads or max_threads(), max_threads(), max(len(groups), 1))
        if workers == 1:
            for group in groups:
                run(group)
        else:
            list(_pool(workers).map(run, groups))

    def outcomes(self) -> list[Outcome]:
        """Each task's outcome over the ticks run so far."""
        return list(self._outcomes)

    def _outcome(self, i: int) -> Outcome:
        task, done = self.tasks[i], int(self._done[i])
        clamp, saturated, tick, column = (int(c) for c in self._counters[i])
        fractions = (clamp / done, saturated / done) if done else (0.0, 0.0)
        if tick >= 0:
            return Outcome(
                None, done, *fractions, Divergence(tick, tick * task.controller.dt_s, kernel.COLUMNS[column])
            )
        if done <= task.skip_ticks:  # nothing past the settling window yet
            return Outcome(None, done, *fractions, None)
        metrics = tracking_metrics(task.reference_deg[:done], self._angles[i][:done], task.skip_ticks)
        return Outcome(metrics, done, *fractions, None)

    def _lane(self, i: int, noise: np.ndarray) -> tuple:
        """Task i as the kernel takes it: its parameters, reference, noise and state arrays (updated in place)."""
        task = self.tasks[i]
        return (task.controller, task.plant, task.reference_deg, noise, self._plant_states[i],
                self._controller_states[i], self._readings[i], self._angles[i], self._counters[i], self._rows[i],
                self._bounds)  # fmt: skip

    def _draw_noise(self, i: int, ticks: int) -> np.ndarray:
        return draw_noise(self._rngs[i], self.tasks[i].noise_rms, ticks)


def _own_lines(values: np.ndarray) -> np.ndarray:
    """A copy of `values` alone on its cache lines: aligned to a line, and no other array in its last line."""
    per_line = CACHE_LINE_BYTES // values.itemsize
    raw = np.zeros(values.size + 2 * per_line, dtype=values.dtype)
    start = (-raw.ctypes.data % CACHE_LINE_BYTES) // values.itemsize
    own = raw[start : start + values.size]
    own[:] = values
    return own


def _pairs(tasks: list[int], keys: list[tuple]) -> list[tuple[int, ...]]:
    """The tasks in pairs of one key (the same ticks to run, at the same control period), in order; the odd ones alone.

    A pair runs in one kernel call, its two plants interleaved (`kernel.advance_pair`).
    """
    waiting: dict[tuple, int] = {}
    groups: list[tuple[int, ...]] = []
    for task, key in zip(tasks, keys):
        if key in waiting:
            groups.append((waiting.pop(key), task))
        else:
            waiting[key] = task
    return groups + [(task,) for task in waiting.values()]


@cache
def _pool(workers: int) -> ThreadPoolExecutor:
    """One pool per size, kept for the process: starting threads for every piece would cost more than a piece."""
    return ThreadPoolExecutor(max_workers=workers, thread_name_prefix="evaluation")


def max_threads() -> int:
    """The most threads `evaluate` uses: one per core available to this process."""
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
