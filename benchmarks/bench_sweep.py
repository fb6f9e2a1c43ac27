"""A whole `pneubend sweep` process against the evaluation kernel's own time for the same runs.

    python benchmarks/bench_sweep.py

The 10 x 10 grid of natural frequency and damping, five methods, the 30 s reference (500 runs,
15,000 simulated s). Targets: the whole process at >= 5000 simulated s per wall s with --jobs 2,
--jobs 2 at most 0.6x the wall of --jobs 1, and within 2x of the kernel's own time. Each figure
is the best of REPEATS runs (the compiled code is cached by a first run); the machine's other
load shows in them.
"""

import os
import resource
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


def kernel_seconds(jobs: int) -> tuple[float, float, float]:
    """Wall and CPU time of the evaluation of the grid's runs alone, and the simulated seconds they cover."""
    _, tasks = sweep_tasks(CONFIG, [], [], [parse_axis(a) for a in GRID], list(PAPER_METHODS), ["short_30s"], 0)
    simulated_s = sum(t.evaluation.reference_deg.size * t.evaluation.controller.dt_s for t in tasks)
    list(run_tasks(tasks[:3], 1, lambda _n: None))
    wall, cpu = min(_timed(lambda: list(run_tasks(tasks, jobs, lambda _n: None))) for _ in range(REPEATS))
    return wall, cpu, simulated_s


def command_seconds(jobs: int) -> tuple[float, float]:
    """Wall and CPU time (user + system) of the whole `pneubend sweep` process: start-up, configs, runs, tables
    and figures."""
    times = []
    for _ in range(REPEATS):
        with tempfile.TemporaryDirectory() as out:
            command = [sys.executable, "-m", "pneubend_cli", "sweep", str(CONFIG), "-t", "short_30s", "--jobs",
                       str(jobs), "--out", out] + [arg for axis in GRID for arg in ("--set", axis)]  # fmt: skip
            env = {**os.environ, "PYTHONWARNINGS": "ignore"}
            times.append(_timed(lambda: subprocess.run(command, cwd=ROOT, env=env, check=True, capture_output=True)))  # noqa: B023
    return min(times)


def _timed(action) -> tuple[float, float]:
    """Wall and CPU seconds of `action`, this process's and its children's (which other load inflates less)."""
    start, cpu = time.perf_counter(), _cpu_s()
    action()
    return time.perf_counter() - start, _cpu_s() - cpu


def _cpu_s() -> float:
    mine, children = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return mine.ru_utime + mine.ru_stime + children.ru_utime + children.ru_stime


if __name__ == "__main__":
    command_seconds(1)  # compiles once, if the cache is cold
    whole = {jobs: command_seconds(jobs) for jobs in (1, 2)}
    kernel, kernel_cpu, simulated_s = kernel_seconds(2)
    print(f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")
    for jobs, (wall, cpu) in whole.items():
        print(
            f"`pneubend sweep` 10x10 x 5 methods, --jobs {jobs}: {wall:.2f} s, {simulated_s / wall:.0f} simulated s "
            f"per wall s; cpu {cpu:.2f} s"
        )
    print(f"kernel alone, same 500 runs, 2 threads: {kernel:.2f} s, {simulated_s / kernel:.0f} simulated s per wall s; "
          f"cpu {kernel_cpu:.2f} s")  # fmt: skip
    print(
        f"--jobs 2 / --jobs 1: {whole[2][0] / whole[1][0]:.2f} (target <= 0.6); whole process / kernel: "
        f"{whole[2][0] / kernel:.2f} wall (target <= 2), {whole[2][1] / kernel_cpu:.2f} cpu"
    )
