"""A whole `pneubend sweep` process against the evaluation kernel's own time for the same runs.

    python benchmarks/bench_sweep.py

The 10 x 10 grid of natural frequency and damping, five methods, the 30 s reference (500 runs,
15,000 simulated s). Targets: the whole process at >= 5000 simulated s per wall s with --jobs 2,
--jobs 2 at most 0.6x the wall of --jobs 1, and within 2x of the kernel's own time. Each figure
is the best of REPEATS runs (the compiled code is cached by a first run); the machine's other
load shows in them.
"""

import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from pneubend_cli.config.controller import PAPER_METHODS
from pneubend_cli.experiment.sweep import parse_axis, run_tasks, sweep_tasks

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / "configs" / "paper.yaml"
REPEATS = 3
FREQUENCIES_HZ = ",".join(f"{3.0 + 0.2 * i:.1f}" for i in range(10))
DAMPING = ",".join(f"{0.45 + 0.05 * i:.2f}" for i in range(10))
GRID = [f"plant.mechanics.natural_frequency_hz={FREQUENCIES_HZ}", f"plant.mechanics.damping_ratio={DAMPING}"]


def kernel_seconds(jobs: int) -> tuple[float, float]:
    """Wall time of the evaluation of the grid's runs alone, and the simulated seconds they cover."""
    _, tasks = sweep_tasks(CONFIG, [], [], [parse_axis(a) for a in GRID], list(PAPER_METHODS), ["short_30s"], 0)
    simulated_s = sum(t.evaluation.reference_deg.size * t.evaluation.controller.dt_s for t in tasks)
    list(run_tasks(tasks[:3], 1, lambda _n: None))
    best = min(_timed(lambda: list(run_tasks(tasks, jobs, lambda _n: None))) for _ in range(REPEATS))
    return best, simulated_s


def command_seconds(jobs: int) -> float:
    """Wall time of the whole `pneubend sweep` process: start-up, configs, runs, tables and figures."""
    walls = []
    for _ in range(REPEATS):
        with tempfile.TemporaryDirectory() as out:
            command = [sys.executable, "-m", "pneubend_cli", "sweep", str(CONFIG), "-t", "short_30s", "--jobs",
                       str(jobs), "--out", out] + [arg for axis in GRID for arg in ("--set", axis)]  # fmt: skip
            env = {**os.environ, "PYTHONWARNINGS": "ignore"}
            start = time.perf_counter()
            subprocess.run(command, cwd=ROOT, env=env, check=True, capture_output=True)
            walls.append(time.perf_counter() - start)
    return min(walls)


def _timed(action) -> float:
    start = time.perf_counter()
    action()
    return time.perf_counter() - start


if __name__ == "__main__":
    command_seconds(1)  # compiles once, if the cache is cold
    whole = {jobs: command_seconds(jobs) for jobs in (1, 2)}
    kernel, simulated_s = kernel_seconds(2)
    for jobs, wall in whole.items():
        print(
            f"`pneubend sweep` 10x10 x 5 methods, --jobs {jobs}: {wall:.2f} s, {simulated_s / wall:.0f} simulated s "
            "per wall s"
        )
    print(f"kernel alone, same 500 runs, 2 threads: {kernel:.2f} s, {simulated_s / kernel:.0f} simulated s per wall s")
    print(
        f"--jobs 2 / --jobs 1: {whole[2] / whole[1]:.2f} (target <= 0.6); whole process / kernel: "
        f"{whole[2] / kernel:.2f} (target <= 2)"
    )
