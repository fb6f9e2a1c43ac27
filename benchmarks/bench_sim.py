"""Speed of the sim: real-time factor of the compiled loop per method, cold and warm `pneubend compare`.

    python benchmarks/bench_sim.py

Targets (issue: core): the control loop with the plant at >= 1000x real time on one
core after warm-up (a 120 s run in <= 120 ms); a cold `pneubend compare` of the ten
runs, start-up and compilation included, in <= 20 s.
"""

import os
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


def compare_wall_times() -> None:
    with tempfile.TemporaryDirectory() as tmp:
        env = {**os.environ, "NUMBA_CACHE_DIR": str(Path(tmp) / "numba-cache")}
        command = [sys.executable, "-m", "pneubend_cli", "compare", "--out", str(Path(tmp) / "results")]
        for label in ("cold (empty compilation cache)", "warm (cache filled)"):
            wall = _timed(lambda: subprocess.run(command, cwd=ROOT, env=env, check=True, capture_output=True))
            print(f"pneubend compare, 10 runs, {label}: {wall:.1f} s")


def _timed(action) -> float:
    start = time.perf_counter()
    action()
    return time.perf_counter() - start


def _ignore(*_args) -> None:
    pass


if __name__ == "__main__":
    print(f"python {sys.version.split()[0]}, {os.cpu_count()} cores visible")
    loop_realtime_factors()
    compare_wall_times()
