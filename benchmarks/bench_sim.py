"""Speed of the sim: real-time factor of the compiled loop per method; cold and warm `pneubend compare`, and the
size of a compare with Parquet logs.

    python benchmarks/bench_sim.py

Targets (issue: core): the control loop with the plant at >= 1000x real time on one
core after warm-up (a 120 s run in <= 120 ms); a cold `pneubend compare` of the ten
runs, start-up and compilation included, in <= 20 s. Issue 19: a warm compare under 5 s
and a cold one under 25 s on two cores; `--set log.format=parquet` under 15 MB on disk.
Each compare is a whole process: its CPU seconds (user and system, every thread) and its
wall time, beside the machine's load average.
"""

import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from pneubend_cli.backends.sim import SimBackend
from pneubend_cli.config.controller import PAPER_METHODS
from pneubend_cli.config.loading import load_config
from pneubend_cli.control.cascade import controller_params
from pneubend_cli.evaluation.closed_loop import prepare_loop, run_closed_loop
from pneubend_cli.references.resolve import build_reference

ROOT = Path(__file__).resolve().parents[1]
REPEATS = 5


def loop_realtime_factors() -> None:
    config = load_config(ROOT / "configs" / "paper.yaml")
    dt_s = config.controller.dt_s
    reference = build_reference(config.references[1], dt_s, 60.0, ROOT / "configs")
    simulated_s = reference.angle_deg.size * dt_s
    print(f"compiled loop, {reference.name} ({simulated_s:.0f} s simulated), best of {REPEATS}:")
    for method in PAPER_METHODS:
        backend = SimBackend(config.plant, dt_s)
        params = controller_params(config.controller, method)
        prepare_loop(backend, params)
        best = min(
            _timed(lambda b=backend, p=params: run_closed_loop(b, p, reference.angle_deg, 0, _ignore))
            for _ in range(REPEATS)
        )
        print(
            f"  {method.label:12s} {best * 1e3:7.1f} ms   {simulated_s / best:7.0f}x real time   "
            f"{best / reference.angle_deg.size * 1e6:.2f} us/tick"
        )


def compare_times_and_size() -> None:
    cases = {
        "cold (empty compilation cache)": (),
        "warm (cache filled)": (),
        "warm, --set log.format=parquet": ("--set", "log.format=parquet"),
    }
    with tempfile.TemporaryDirectory() as tmp:
        env = {**os.environ, "NUMBA_CACHE_DIR": str(Path(tmp) / "numba-cache")}
        for index, (label, options) in enumerate(cases.items()):
            out = Path(tmp) / f"results{index}"
            command = [sys.executable, "-m", "pneubend_cli", "compare", *options, "--out", str(out)]
            cpu_s, wall_s = _process_times(command, env)
            print(f"pneubend compare, 10 runs, {label}: {cpu_s:.1f} s CPU, {wall_s:.1f} s wall "
                  f"(load average {os.getloadavg()[0]:.1f})")  # fmt: skip
        (compare_dir,) = out.iterdir()
        files = [path for path in compare_dir.rglob("*") if path.is_file()]
        logs = sum(path.stat().st_size for path in files if path.name.startswith("log."))
        total = sum(path.stat().st_size for path in files)
        print(f"  its directory: {total / 1e6:.1f} MB on disk, {logs / 1e6:.1f} MB of it logs, "
              f"{(total - logs) / 1e6:.1f} MB figures, report, tables and configs")  # fmt: skip


def _process_times(command: list[str], env: dict) -> tuple[float, float]:
    """CPU seconds (user and system) and wall seconds of `command`, a child process run to its end."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    wall_s = _timed(lambda: subprocess.run(command, cwd=ROOT, env=env, check=True, capture_output=True))
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return after.ru_utime - before.ru_utime + after.ru_stime - before.ru_stime, wall_s


def _timed(action) -> float:
    start = time.perf_counter()
    action()
    return time.perf_counter() - start


def _ignore(*_args) -> None:
    pass


if __name__ == "__main__":
    print(f"python {sys.version.split()[0]}, {os.cpu_count()} cores visible")
    loop_realtime_factors()
    compare_times_and_size()
