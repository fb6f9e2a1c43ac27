"""Start-up time of the command line: how long before a user sees help or an input error.

    python benchmarks/bench_startup.py [--repeats 7]

Times, as subprocesses of a fresh interpreter each (the median and the fastest of
`--repeats` runs, after one warm-up run that fills the OS file cache):

- `pneubend --help`
- `pneubend run <config with an unknown key>` (must fail validation, exit 2)
- `python -c "import pneubend_cli.cli"`
- `python -c "pass"`, the interpreter alone, as the floor

and, in this process, the cost of keying the compiled-code cache (hashing every .py
file of the package, done once per process on import).

Target (issue 8, item 7): `--help` and the config error well under a second on a warm
machine. For where the time goes: `python -X importtime -c "import pneubend_cli.cli"`.
"""

import argparse
import statistics
import subprocess
import sys
import tempfile
import time
import timeit
from pathlib import Path

from pneubend_cli.core.compiled_cache import source_key

TARGET_S = 1.0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=7)
    args = parser.parse_args()

    with tempfile.TemporaryDirectory() as tmp:
        bad_config = Path(tmp) / "unknown_key.yaml"
        bad_config.write_text("seed: 1\ncontroller:\n  sample_rate_hz: 500\n  no_such_key: 3\n")
        cli = [str(Path(sys.executable).parent / "pneubend")]  # the installed entry point, as a user runs it
        cases = {
            "pneubend --help": (cli + ["--help"], 0),
            "pneubend run <unknown key>": (cli + ["run", str(bad_config), "--out", tmp], 2),
            "import pneubend_cli.cli": ([sys.executable, "-c", "import pneubend_cli.cli"], 0),
            "python (interpreter alone)": ([sys.executable, "-c", "pass"], 0),
        }
        print(f"{'command':<30} {'median s':>9} {'min s':>7}   (of {args.repeats}, target < {TARGET_S:g} s)")
        for label, (command, expected_code) in cases.items():
            times = [_timed(command, expected_code) for _ in range(args.repeats + 1)][1:]
            print(f"{label:<30} {statistics.median(times):9.3f} {min(times):7.3f}")
    key_s = [timeit.timeit(source_key, number=1) for _ in range(args.repeats)]
    print(f"{'source key (in process)':<30} {statistics.median(key_s):9.4f} {min(key_s):7.4f}")


def _timed(command: list[str], expected_code: int) -> float:
    start = time.perf_counter()
    done = subprocess.run(command, capture_output=True, text=True)
    elapsed = time.perf_counter() - start
    if done.returncode != expected_code:
        raise SystemExit(f"{' '.join(command)} exited {done.returncode}, expected {expected_code}:\n{done.stderr}")
    return elapsed


if __name__ == "__main__":
    main()
