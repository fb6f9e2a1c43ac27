"""Speed of the evaluation path shared by sweep and tune.

    python benchmarks/bench_tune.py [--against PYTHON ...]

Targets (issue: tune): the 5x5x5 sweep (5 x 5 points, five methods, 125 runs of 30 s,
3750 simulated s) at >= 4000 simulated s per wall s on two cores, i.e. its evaluation
in under 1 s; two threads >= 1.7x one; a 200-trial tuning of one method on two 30 s
training references (the default SQLite storage, pruning on, the config's gains as trial 0) in under 6 s, its
trials asked in batches (`study.batch_trials`) with the same best value over SEEDS sampler seeds as sequential
TPE (a Mann-Whitney U test). The figures are best of REPEATS, after a warm-up that loads the compiled code; the
machine's other load shows in them (and less in the CPU seconds).

--against PYTHON (repeatable): the same 2DoF tuning under PYTHON, an interpreter with another version of the
package (the issue's 16.0 s was measured on commit e0f6164), and under this one, each in a process of its own,
REPEATS times in turn so that all see the same load; the ratio of the best of each states the target on any
machine: 6 s of 16.0 s is 0.375. Another version runs this script's `_tuned`, so this script imports only what
that commit had.
"""

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import optuna
from scipy import stats

from pneubend_cli.config.controller import PAPER_METHODS, Method
from pneubend_cli.config.loading import load_config
from pneubend_cli.experiment.sweep import parse_axis, run_tasks, sweep_tasks
from pneubend_cli.references.resolve import build_reference
from pneubend_cli.tuning.space import config_values
from pneubend_cli.tuning.study import Budget, create_study, open_storage, optimise

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / "configs" / "paper.yaml"
REPEATS = 3
SEEDS = 5  # sampler seeds of the batched-against-sequential comparison
GRID = ["plant.mechanics.damping_ratio=0.5,0.6,0.7,0.8,0.9", "controller.outer.kp_kpa_per_deg=0.06,0.08,0.1,0.12,0.14"]


def sweep_evaluation() -> None:
    _, tasks = sweep_tasks(CONFIG, [], [], [parse_axis(a) for a in GRID], list(PAPER_METHODS), ["short_30s"], 0)
    simulated_s = sum(t.evaluation.reference_deg.size * t.evaluation.controller.dt_s for t in tasks)
    list(run_tasks(tasks[:3], 1, lambda _n: None))  # load the compiled code: a pair's kernel and a single task's
    walls = {}
    for jobs in (1, 2):
        run = lambda j=jobs: list(run_tasks(tasks, j, lambda _n: None))  # noqa: E731
        wall, cpu = min(_wall_and_cpu(run) for _ in range(REPEATS))
        walls[jobs] = wall
        # cpu / wall shows how many cores the machine actually gave (about 1 under other load, whatever --jobs).
        print(f"5x5x5 sweep evaluation, {len(tasks)} runs, {simulated_s:.0f} simulated s, --jobs {jobs}: "
              f"{wall:.2f} s, {simulated_s / wall:.0f} simulated s per wall s; cpu {cpu:.2f} s, "
              f"{simulated_s / cpu:.0f} simulated s per cpu s, cores used {cpu / wall:.2f}")  # fmt: skip
    print(f"two threads vs one: {walls[1] / walls[2]:.2f}x (target >= 1.7x; >= 4000 simulated s per wall s)")


def tuning(method: Method, trials: int = 200) -> None:
    from pneubend_cli.tuning.study import batch_trials

    wall, cpu, best, pruned = _tuned(method, trials, threads=2, seed=0)
    print(f"{trials}-trial tuning of {method.value} on two 30 s references, "
          f"2 threads ({batch_trials(2, 2)} trials a batch): {wall:.1f} s (cpu {cpu:.1f} s, cores used "
          f"{cpu / wall:.2f}), {pruned} pruned, best {best:.3g} (target < 6 s)")  # fmt: skip


def batch_quality(method: Method, trials: int = 200, seeds: int = SEEDS) -> None:
    """The best objective over `seeds` sampler seeds, batched (2 threads) against sequential TPE (one trial a
    batch), and a two-sided Mann-Whitney U test of the two samples (same distribution unless p < 0.05)."""
    from pneubend_cli.tuning.study import batch_trials

    best = {}
    for threads in (1, 2):
        best[threads] = [_tuned(method, trials, threads, seed)[2] for seed in range(seeds)]
        print(f"{method.value}, {batch_trials(threads, 2)} trial(s) a batch, best over seeds 0-{seeds - 1}: "
              f"{' '.join(f'{v:.4f}' for v in best[threads])}; mean {np.mean(best[threads]):.4f}, "
              f"sd {np.std(best[threads], ddof=1):.4f}")  # fmt: skip
    test = stats.mannwhitneyu(best[2], best[1], alternative="two-sided")
    print(f"Mann-Whitney U, batched vs sequential: U = {test.statistic:.1f}, p = {test.pvalue:.3f}")


def _tuned(method: Method, trials: int, threads: int, seed: int) -> tuple[float, float, float, int]:
    """A tuning of `method` on two 30 s training references into an SQLite file, as `pneubend tune` runs one:
    its wall and CPU seconds, the best objective and the number of pruned trials in the file."""
    config = load_config(CONFIG)
    train = config.tune.train[0]  # the 30 s training kind, with two other seeds
    references = [
        build_reference(train.model_copy(update={"seed": s}), config.controller.dt_s, 60.0, ROOT).angle_deg
        for s in (201, 202)
    ]
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    space = config.tune.search_space[method]
    initial = config_values(config, space)
    with tempfile.TemporaryDirectory() as out:
        study, _ = create_study("bench", open_storage(None, Path(out)), "tpe", seed, parallel=threads > 1)
        wall, cpu = _wall_and_cpu(
            lambda: optimise(
                study,
                config,
                method,
                space,
                references,
                config.tune,
                Budget(trials=trials),
                threads,
                0,
                False,
                lambda *_: None,
                initial,
            )  # fmt: skip
        )
        pruned = sum(t.state == optuna.trial.TrialState.PRUNED for t in study.trials)
        return wall, cpu, study.best_value, pruned


def against(pythons: list[str], method: Method = Method.TWO_DOF, trials: int = 200) -> None:
    """The 2DoF tuning under each of `pythons` (other versions of the package) and under this one, in turn,
    REPEATS times; each version's runs, and this one's best over the other's best."""
    versions = {**{python: python for python in pythons}, "this version": sys.executable}
    runs: dict[str, list[dict]] = {label: [] for label in versions}
    for _ in range(REPEATS):
        for label, interpreter in versions.items():
            command = [interpreter, __file__, "--tuned", method.value, str(trials)]
            done = subprocess.run(command, cwd=ROOT, check=True, capture_output=True, text=True)
            runs[label].append(json.loads(done.stdout.splitlines()[-1]))
    for label, made in runs.items():
        figures = ", ".join(f"{r['wall']:.1f} s (cpu {r['cpu']:.1f} s, best {r['best']:.3g})" for r in made)
        print(f"{trials}-trial tuning of {method.value}, 2 threads, {label}: {figures}")
    this = runs.pop("this version")
    for label, made in runs.items():
        wall = min(r["wall"] for r in this) / min(r["wall"] for r in made)
        cpu = min(r["cpu"] for r in this) / min(r["cpu"] for r in made)
        print(
            f"this version / {label}, best of {REPEATS}: wall {wall:.3f}, cpu {cpu:.3f} (target wall < 0.375 of "
            "the issue's commit)"
        )


def sweep_command() -> None:
    with tempfile.TemporaryDirectory() as out:
        command = [sys.executable, "-m", "pneubend_cli", "sweep", str(CONFIG), "-t", "short_30s", "--jobs", "2",
                   "--out", out] + [arg for axis in GRID for arg in ("--set", axis)]  # fmt: skip
        env = {**os.environ, "PYTHONWARNINGS": "ignore"}
        wall = _timed(lambda: subprocess.run(command, cwd=ROOT, env=env, check=True, capture_output=True))
    print(f"`pneubend sweep` of the same grid, --jobs 2, start-up and figures included: {wall:.2f} s")


def _wall_and_cpu(action) -> tuple[float, float]:
    wall, cpu = time.perf_counter(), time.process_time()
    action()
    return time.perf_counter() - wall, time.process_time() - cpu


def _timed(action) -> float:
    start = time.perf_counter()
    action()
    return time.perf_counter() - start


if __name__ == "__main__":
    parser = argparse.ArgumentParser()
    parser.add_argument("--against", metavar="PYTHON", action="append", default=[],
                        help="compare the 2DoF tuning with another version's (repeatable)")  # fmt: skip
    parser.add_argument("--tuned", nargs=2, metavar=("METHOD", "TRIALS"), help=argparse.SUPPRESS)  # one `against` run
    options = parser.parse_args()
    if options.tuned:
        method, trials = Method(options.tuned[0]), int(options.tuned[1])
        _tuned(method, 5, threads=2, seed=0)  # the compiled code loaded
        wall, cpu, best, pruned = _tuned(method, trials, threads=2, seed=0)
        print(json.dumps({"wall": wall, "cpu": cpu, "best": best, "pruned": pruned}))
        sys.exit()
    print(f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")
    if options.against:
        against(options.against)
    sweep_evaluation()
    sweep_command()
    tuning(Method.PID)
    tuning(Method.TWO_DOF)
    batch_quality(Method.TWO_DOF)
