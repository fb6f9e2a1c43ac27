"""Real-time quality of the daq loop: a hardware-in-the-loop run against the rig emulator, timed per tick.

    python benchmarks/bench_loop.py [--duration-s 60] [--realtime-priority N]

Builds the emulator's CAIO library, starts `pneubend emulate-rig` on the paper's
config, and runs `pneubend run --backend daq` for `--duration-s` seconds of a 0.3 Hz
sine, exactly as a user would. Prints the manifest's lateness p50/p99/max, missed
deadlines and per-tick compute time, with the machine's load before and during the
run (a real-time figure means little without it).

Target (issue 5): p99 lateness <= 200 us and no missed deadline in 60 s, without
real-time priority. Missed deadlines do not stop this run (pacing.max_overruns is
lifted), so the whole run is measured.

First, as a yardstick for the machine itself, the same pacing (TickClock, same period
and spin) runs for 10 s with no work and no I/O: lateness there is the operating
system's and the hypervisor's, not the loop's.
"""

import argparse
import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from pneubend_cli.backends.realtime import RealtimeProcess, TickClock
from pneubend_cli.config.daq import PacingConfig
from pneubend_cli.hil.library import SHM_ENV, build_library

ROOT = Path(__file__).resolve().parents[1]
TARGET_P99_US = 200.0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration-s", type=float, default=60.0)
    parser.add_argument("--realtime-priority", type=int, default=None, help="SCHED_FIFO priority (default: none)")
    args = parser.parse_args()
    baseline = _bare_pacing(seconds=10.0)
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        library = build_library(tmp / "lib")
        env = {**os.environ, SHM_ENV: str(tmp / "rig.shm")}
        config = _write_config(tmp, library, args.duration_s, args.realtime_priority)
        emulator = _start_emulator(tmp, env)
        try:
            load_before, busy = os.getloadavg(), _CpuBusy()
            run = subprocess.run(
                [sys.executable, "-m", "pneubend_cli", "run", str(config), "--out", str(tmp / "out")],
                cwd=ROOT,
                env=env,
                capture_output=True,
                text=True,
            )
            machine_busy = busy.fraction()
            load_after = os.getloadavg()
        finally:
            emulator.send_signal(signal.SIGINT)
            emulator_out, _ = emulator.communicate(timeout=30)
        if run.returncode != 0:
            sys.exit(f"the run failed (exit {run.returncode}):\n{run.stderr}\nemulator:\n{emulator_out}")
        (manifest_path,) = (tmp / "out").glob("*/manifest.json")
        _report(json.loads(manifest_path.read_text()), load_before, load_after, machine_busy, emulator_out, baseline)


def _bare_pacing(seconds: float) -> dict:
    """Lateness of the daq backend's own pacing with nothing to do, under the loop's process settings."""
    pacing = PacingConfig()
    clock = TickClock(1.0 / 500.0, pacing.spin_us * 1e-6)
    process = RealtimeProcess(pacing)
    process.enter()
    try:
        clock.start()
        for _ in range(round(seconds * 500)):
            clock.end_tick()
            clock.wait_next()
        clock.end_tick()
    finally:
        process.leave()
    return clock.summary()


def _write_config(tmp: Path, library: Path, duration_s: float, priority: int | None) -> Path:
    pacing = "{max_overruns: 1000000" + ("" if priority is None else f", realtime_priority: {priority}") + "}"
    path = tmp / "bench.yaml"
    path.write_text(
        f"backend: daq\ndaq:\n  library_path: {library}\n  pacing: {pacing}\nreferences:\n"
        f"  - {{name: sine, kind: sine, duration_s: {duration_s:g}, offset_deg: 25, amplitude_deg: 15, "
        "frequency_hz: 0.3}\n"
    )
    return path


def _start_emulator(tmp: Path, env: dict) -> subprocess.Popen:
    command = [
        sys.executable,
        "-m",
        "pneubend_cli",
        "emulate-rig",
        str(ROOT / "configs" / "paper.yaml"),
        "--library-dir",
        str(tmp / "lib"),
    ]
    emulator = subprocess.Popen(command, cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    deadline = time.monotonic() + 60
    while not (tmp / "rig.shm").exists():
        if emulator.poll() is not None or time.monotonic() > deadline:
            sys.exit(f"the rig emulator did not start:\n{emulator.communicate()[0]}")
        time.sleep(0.05)
    return emulator


class _CpuBusy:
    """Fraction of all CPUs' time spent busy (by anything) since construction, from /proc/stat."""

    def __init__(self):
        self._start = self._sample()

    def fraction(self) -> float:
        (busy0, total0), (busy1, total1) = self._start, self._sample()
        return (busy1 - busy0) / max(1, total1 - total0)

    @staticmethod
    def _sample() -> tuple[int, int]:
        fields = [int(x) for x in Path("/proc/stat").read_text().split("\n")[0].split()[1:]]
        idle = fields[3] + fields[4]
        return sum(fields) - idle, sum(fields)


def _report(manifest: dict, load_before, load_after, machine_busy: float, emulator_out: str, baseline: dict) -> None:
    realtime = manifest["realtime"]
    lateness, compute = realtime["lateness_us"], realtime["compute_us"]
    print(f"python {sys.version.split()[0]}, {os.cpu_count()} cores visible, {manifest['platform']}")
    bare = baseline["lateness_us"]
    print(
        f"bare pacing, no work ({baseline['ticks']} ticks): lateness p50 {bare['p50']:.1f} us, "
        f"p99 {bare['p99']:.1f} us, max {bare['max']:.1f} us, missed deadlines {baseline['missed_deadlines']}"
    )
    print(
        f"machine load average {load_before[0]:.2f} before, {load_after[0]:.2f} after; "
        f"CPUs {machine_busy:.0%} busy during the run (all processes, this benchmark included)"
    )
    print(f"process settings: {realtime['process']}")
    print(
        f"HIL run, {realtime['ticks']} ticks ({realtime['ticks'] * realtime['period_us'] * 1e-6:.0f} s) at "
        f"{1e6 / realtime['period_us']:g} Hz, spin {realtime['spin_us']:g} us:"
    )
    print(
        f"  lateness      p50 {lateness['p50']:8.1f} us   p99 {lateness['p99']:8.1f} us   max {lateness['max']:9.1f} us"
    )
    print(
        f"  compute/tick  p50 {compute['p50']:8.1f} us   p99 {compute['p99']:8.1f} us   max {compute['max']:9.1f} us"
        f"   mean {compute['mean']:.1f} us"
    )
    print(f"  missed deadlines {realtime['missed_deadlines']}")
    print(f"  emulator: {emulator_out.strip().splitlines()[-1]}")
    ok = lateness["p99"] <= TARGET_P99_US and realtime["missed_deadlines"] == 0
    print(f"target p99 <= {TARGET_P99_US:g} us and no missed deadline: {'met' if ok else 'NOT met'}")


if __name__ == "__main__":
    main()
