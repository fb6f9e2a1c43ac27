"""Speed of writing log.csv: simulated seconds per wall second of the loop alone, and of the loop writing its log.

    python benchmarks/bench_log.py

Target (issue: trustworthy endings, item 6): writing the exact log (every value
round-trips float64) no slower than the compiled loop itself (about 2800x real time
on a quiet 2-core machine): "writer alone" at least "loop alone".
Both runs stream chunks from the same reused buffer, as `pneubend run` does. The
writer formats on its own thread beside the loop, so "loop writing log.csv" needs a
second free core; "writer alone" formats the rows of a real run.
"""

import tempfile
import time
from pathlib import Path

from pneubend_cli.backends.sim import SimBackend
from pneubend_cli.config.loading import load_config
from pneubend_cli.control.cascade import controller_params
from pneubend_cli.experiment.closed_loop import prepare_loop, run_closed_loop
from pneubend_cli.experiment.log_schema import LOG_COLUMNS
from pneubend_cli.experiment.logfile import CsvLog, tick_decimals
from pneubend_cli.references.resolve import build_reference

ROOT = Path(__file__).resolve().parents[1]
DURATION_S = 600
REPEATS = 3


def main() -> None:
    config = load_config(ROOT / "configs" / "paper.yaml")
    dt_s = config.controller.dt_s
    reference_config = {"name": "sine", "kind": "sine", "duration_s": DURATION_S, "offset_deg": 25,
                        "amplitude_deg": 15, "frequency_hz": 0.3}  # fmt: skip
    config = config.model_validate({**config.model_dump(by_alias=True), "references": [reference_config]})
    reference = build_reference(config.references[0], dt_s, 60.0, ROOT).angle_deg
    params = controller_params(config.controller)
    prepare_loop(SimBackend(config.plant, dt_s), params)
    columns = LOG_COLUMNS + SimBackend.extra_columns

    def loop(on_chunk) -> float:
        start = time.perf_counter()
        run_closed_loop(SimBackend(config.plant, dt_s), params, reference, 0, on_chunk, keep_log=False)
        return time.perf_counter() - start

    alone = min(loop(lambda *_: None) for _ in range(REPEATS))
    with tempfile.TemporaryDirectory() as tmp:
        writing = []
        for _ in range(REPEATS):
            with CsvLog(Path(tmp) / "log.csv", columns, tick_decimals(dt_s)) as log:
                writing.append(loop(lambda rows, *_: log.append(rows)))
            size_mib = (Path(tmp) / "log.csv").stat().st_size / 2**20
        rows = run_closed_loop(SimBackend(config.plant, dt_s), params, reference[:2500], 0, lambda *_: None)
        writer_alone = min(write(Path(tmp) / "w.csv", columns, tick_decimals(dt_s), rows) for _ in range(REPEATS))
    with_log = min(writing)
    print(f"{DURATION_S} s simulated on the sim, best of {REPEATS}; log.csv {size_mib:.0f} MiB")
    print(f"  loop alone:           {DURATION_S / alone:7.0f} s simulated per wall s")
    print(f"  loop writing log.csv: {DURATION_S / with_log:7.0f} s simulated per wall s")
    print(f"  writer alone:         {2500 * dt_s / writer_alone:7.0f} s of log per wall s")


def write(path: Path, columns: tuple[str, ...], time_decimals: int, rows) -> float:
    """Wall seconds per chunk of writing `rows` 200 times to `path` through the log's writer, on disk at the end."""
    with CsvLog(path, columns, time_decimals) as log:
        start = time.perf_counter()
        for _ in range(200):
            log.append(rows)
    return (time.perf_counter() - start) / 200


if __name__ == "__main__":
    main()
