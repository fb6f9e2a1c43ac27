"""What the rig holds after its board stalls or dies mid-run or mid-vent, and what a second opener meets.

    python benchmarks/bench_rig_safety.py [--work DIR] [--case NAME ...]

Each case is the command line as a user runs it, against the rig emulator in its own
process:

    pneubend emulate-rig configs/paper.yaml --shm SHM
    PNEUBEND_RIG_SHM=SHM pneubend run configs/paper.yaml --backend daq -m pid -t short_30s \\
        --set daq.library_path=LIB --set daq.input.valve_readback_channel=15 \\
        --set daq.pacing.max_overruns=1000      (or, for the vent cases:)
        --set daq.limits.pressure_max_kpa=60 --set daq.pacing.max_overruns=1000000

The emulator is stopped (SIGSTOP, then SIGCONT after the stall) or killed (SIGKILL)
2 s into the run, or the moment the output board is told the vent after filling (the
pressure limit of 60 kPa ends those runs). Printed per case: the run's exit code and
ending, how its vent went, and what the board holds afterwards, read from the board's
side: the valve command (the shared file), the valve's driven voltage (looped back on
input 15) and the chamber pressure through the input board, polled until it reads
below 5 kPa (at most 20 s) once the board answers. Then a second run and a second
emulator while the first ones run.
"""

import argparse
import ctypes
import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from pneubend_cli.hil import board
from pneubend_cli.hil.library import build_library

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / "configs" / "paper.yaml"
# The valve's 0 V through the ±10 V, 16-bit output board.
VENT_ON_BOARD_V = ctypes.c_float(-10.0 + 32768 * 20.0 / 65535).value
# A valve command this far above the vent's 0 V: the loop is driving (it fills near 5 V, the valve's neutral).
FILLING_V = 2.0
ATTEMPTS = 3  # of a case whose run ends before its stall or kill
CASES = {  # name: (when, action, stall s)
    "stall 0.5 s during run": ("run", "stall", 0.5),
    "stall 2 s during run": ("run", "stall", 2.0),
    "stall 10 s during run": ("run", "stall", 10.0),
    "stall 0.5 s during vent": ("vent", "stall", 0.5),
    "stall 2 s during vent": ("vent", "stall", 2.0),
    "stall 10 s during vent": ("vent", "stall", 10.0),
    "killed during run (frozen readings)": ("run", "kill", 0.0),
    "killed during vent": ("vent", "kill", 0.0),
}


def pneubend(*args: object) -> list[str]:
    return [sys.executable, "-m", "pneubend_cli", *map(str, args)]


class Emulator:
    def __init__(self, shm: Path, library_dir: Path):
        self.shm = shm
        self.summary: str | None = None
        self.process = subprocess.Popen(
            pneubend("emulate-rig", CONFIG, "--shm", shm, "--library-dir", library_dir),
            cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        )  # fmt: skip
        banner = self.process.stdout.readline()
        if "rig emulator running" not in banner:
            raise RuntimeError(f"the emulator did not start: {banner}{self.process.stderr.read()}")

    def stop(self) -> str:
        """Ctrl-C it (if still running); its last line, the summary. Harmless twice."""
        if self.summary is None:
            if self.process.poll() is None:
                self.process.send_signal(signal.SIGINT)
            out, _ = self.process.communicate(timeout=60)
            last = out.strip().splitlines()[-1] if out.strip() else ""
            self.summary = last if last.startswith("rig emulator stopped") else "(killed: no summary)"
        return self.summary


def valve_command(library: Path, shm: Path) -> float:
    return board.valve_command(library, shm)[0]


def board_after(library: Path, shm: Path, alive: bool) -> str:
    if not alive:
        return f"valve command {valve_command(library, shm):.4f} V; board dead, pressure unreadable"
    after = board.read_board(library, shm)
    return (
        f"valve command {after.valve_command_v:.4f} V, driven {after.valve_driven_v:.4f} V, "
        f"chamber {after.pressure_kpa:.2f} kPa"
    )


class EndedEarly(Exception):
    """The run ended before the case's stall or kill (on a machine too loaded to keep the emulator's time)."""


def wait_until(condition, run: subprocess.Popen, timeout_s: float = 120.0) -> None:
    deadline = time.monotonic() + timeout_s
    while not condition():
        if run.poll() is not None:
            raise EndedEarly(run.communicate()[1].strip().splitlines()[0])
        if time.monotonic() > deadline:
            raise RuntimeError("timed out")
        time.sleep(0.001)


def logged_rows(out: Path) -> int:
    logs = list(out.glob("*/log.csv"))
    return logs[0].read_text().count("\n") - 1 if logs else 0


def run_case(name: str, work: Path, library: Path) -> str:
    when, action, stall_s = CASES[name]
    case_dir = Path(tempfile.mkdtemp(dir=work))
    shm, out = case_dir / "rig.shm", case_dir / "out"
    emulator = Emulator(shm, library.parent)
    try:
        return _run_case(when, action, stall_s, name, emulator, shm, out, library)
    finally:
        emulator.stop()


def _run_case(when, action, stall_s, name, emulator, shm, out, library) -> str:
    options = [
        "--set",
        f"daq.library_path={library}",
        "--set",
        f"daq.input.valve_readback_channel={board.LOOPBACK_CHANNEL}",
    ]
    if when == "vent":  # to the pressure limit, however many deadlines this machine misses on the way
        options += ["--set", "daq.limits.pressure_max_kpa=60", "--set", "daq.pacing.max_overruns=1000000"]
    else:
        options += ["--set", "daq.pacing.max_overruns=1000"]
    run = subprocess.Popen(
        pneubend("run", CONFIG, "--backend", "daq", "-m", "pid", "-t", "short_30s", "--out", out, *options),
        cwd=ROOT, env={**os.environ, "PNEUBEND_RIG_SHM": str(shm)},
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    if when == "run":
        wait_until(lambda: logged_rows(out) > 1000, run)
    else:
        filled = [False]

        def vented() -> bool:
            command = valve_command(library, shm)
            filled[0] = filled[0] or command > FILLING_V
            return filled[0] and command == VENT_ON_BOARD_V

        wait_until(vented, run)
    if action == "kill":
        emulator.process.kill()
    else:
        emulator.process.send_signal(signal.SIGSTOP)
        time.sleep(stall_s)
        emulator.process.send_signal(signal.SIGCONT)
    _, stderr = run.communicate(timeout=180)
    (manifest_path,) = out.glob("*/manifest.json")
    manifest = json.loads(manifest_path.read_text())
    vent, ending = manifest["vent"], manifest.get("ending", {})
    fault = (manifest["safety"]["fault"] or {}).get("kind")
    kind = ending.get("kind", fault)
    vent_text = (
        f"reached in {vent['waited_s']:.2f} s at {vent['pressure_kpa']:.2f} kPa"
        if vent["reached"]
        else f"NOT reached ({vent['reason']}), last pressure {vent['pressure_kpa']}"
    )
    after = board_after(library, shm, action != "kill")
    summary = emulator.stop()
    warned = "warning:" in stderr
    return (
        f"| {name} | {run.returncode} | {manifest['status']} ({kind}; fault {fault}) | {vent_text}, "
        f"{vent['writes']} vent writes | {after} | {'yes' if warned else 'no'} | {summary.split('; ', 1)[-1]} |"
    )


def contention(work: Path, library: Path) -> list[str]:
    case_dir = Path(tempfile.mkdtemp(dir=work))
    shm = case_dir / "rig.shm"
    emulator = Emulator(shm, library.parent)
    env = {**os.environ, "PNEUBEND_RIG_SHM": str(shm)}
    sets = ["--set", f"daq.library_path={library}", "--set", "daq.pacing.max_overruns=1000000"]
    first = subprocess.Popen(
        pneubend("run", CONFIG, "--backend", "daq", "-m", "pid", "-t", "short_30s", "--out", case_dir / "a", *sets),
        cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    wait_until(lambda: logged_rows(case_dir / "a") > 500, first)
    lines = []
    for label, command in (
        ("second run", pneubend("run", CONFIG, "--backend", "daq", "--out", case_dir / "b", *sets)),
        ("check-daq", pneubend("check-daq", CONFIG, *sets)),
        ("second emulate-rig", pneubend("emulate-rig", CONFIG, "--shm", shm, "--library-dir", library.parent)),
    ):
        done = subprocess.run(command, cwd=ROOT, env=env, capture_output=True, text=True, timeout=120)
        written = (case_dir / "b").exists() and any((case_dir / "b").iterdir())
        lines.append(f"{label} (first run: pid {first.pid}, emulator: pid {emulator.process.pid}): exit "
                     f"{done.returncode}, run directory written: {written}; {done.stderr.strip()}")  # fmt: skip
    first.send_signal(signal.SIGINT)
    first.communicate(timeout=120)
    emulator.process.kill()
    emulator.process.communicate()
    successor = Emulator(shm, library.parent)  # on the dead emulator's file
    done = subprocess.run(pneubend("check-daq", CONFIG, *sets), cwd=ROOT, env=env, capture_output=True, text=True)
    lines.append(f"emulate-rig on a killed emulator's file: started; check-daq through it: exit {done.returncode}")
    successor.stop()
    return lines


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--work", type=Path, default=None, help="Scratch directory (default: a new temporary one).")
    parser.add_argument("--case", action="append", choices=sorted(CASES), help="Only these cases (repeatable).")
    args = parser.parse_args()
    work = args.work or Path(tempfile.mkdtemp(prefix="rig-safety-"))
    library = build_library(work / "lib")
    print("| case | exit | status (kind; fault) | vent | board afterwards | warning | emulator at its end |")
    print("|---|---|---|---|---|---|---|")
    for name in args.case or CASES:
        for attempt in range(ATTEMPTS):
            try:
                print(run_case(name, work, library), flush=True)
                break
            except EndedEarly as exc:
                print(f"({name}: the run ended before the {CASES[name][1]}, attempt {attempt + 1}: {exc})", flush=True)
    print()
    for line in contention(work, library):
        print(line)


if __name__ == "__main__":
    main()
