"""Speed and size of a run's log: the loop alone, the loop writing its log in each format, and whole runs.

    python benchmarks/bench_log.py

Targets (issues 17 and 19): a logged 120 s run at least 1000x real time; a whole
3600 s `pneubend run` (start-up, loop, log, metrics, figures) well under a minute.
The Parquet writer's settings are measured against others on the same rows (size, and
write and read CPU, each read back bit for bit); a whole compare's size is printed by
bench_sim.py.

The loop streams chunks from one reused buffer, as `pneubend run` does; the writer
(pyarrow, without the interpreter lock) writes on its own thread beside the loop, so
"loop writing" needs a second free core to reach "loop alone". Each figure is the best
of REPEATS; the load of the machine is printed with them.
"""

import gzip
import io
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pyarrow as pa
import pyarrow.csv as pa_csv
import pyarrow.parquet as pq
import yaml

from pneubend_cli.backends.sim import SimBackend
from pneubend_cli.config.loading import load_config
from pneubend_cli.control.cascade import controller_params
from pneubend_cli.core.log_formats import LOG_FILES
from pneubend_cli.core.log_schema import LOG_COLUMNS
from pneubend_cli.core.logfile import (
    CSV_OPTIONS,
    GZIP_LEVEL,
    ROW_GROUP_ROWS,
    LogWriter,
    parquet_options,
    record_batch,
)
from pneubend_cli.evaluation.closed_loop import CHUNK_TICKS, prepare_loop, run_closed_loop
from pneubend_cli.references.config import SineReference
from pneubend_cli.references.resolve import build_reference

ROOT = Path(__file__).resolve().parents[1]
DURATION_S = 120
LONG_RUN_S = 3600
REPEATS = 3


def main() -> None:
    config = load_config(ROOT / "configs" / "paper.yaml")
    dt_s = config.controller.dt_s
    reference = build_reference(SineReference(**_sine(DURATION_S)), dt_s, 60.0, ROOT).angle_deg
    params = controller_params(config.controller)
    prepare_loop(SimBackend(config.plant, dt_s), params)
    columns = LOG_COLUMNS + SimBackend.extra_columns

    def loop(on_chunk) -> None:
        run_closed_loop(SimBackend(config.plant, dt_s), params, reference, 0, on_chunk, keep_log=False)

    print(f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")
    print(f"{DURATION_S} s simulated on the sim ({reference.size} ticks, {len(columns)} columns), best of {REPEATS}")
    alone = min(_timed(lambda: loop(lambda *_: None)) for _ in range(REPEATS))
    alone_cpu = min(_timed(lambda: loop(lambda *_: None), time.thread_time) for _ in range(REPEATS))
    print(f"  loop alone:                     {DURATION_S / alone:7.0f} s simulated per wall s, "
          f"{DURATION_S / alone_cpu:7.0f} per CPU s")  # fmt: skip
    rows = run_closed_loop(SimBackend(config.plant, dt_s), params, reference, 0, lambda *_: None)
    for fmt in LOG_FILES:  # the writer's own CPU time (one thread), on the rows of the run
        cpu_s = min(_timed(lambda: _written(rows, columns, fmt), time.thread_time) for _ in range(REPEATS))  # noqa: B023
        print(f"  writer alone, {fmt + ':':<17} {DURATION_S / cpu_s:7.0f} s of log per CPU s, "
              f"{cpu_s / rows.size * 1e9:5.0f} ns a value")  # fmt: skip
    _parquet_settings(rows, columns)
    with tempfile.TemporaryDirectory() as tmp:
        for fmt, every in (("csv", 1), ("csv.gz", 1), ("parquet", 1), ("csv", 10)):
            path = Path(tmp) / LOG_FILES[fmt]
            best = min(_timed(lambda: _logged(loop, path, columns, fmt, every)) for _ in range(REPEATS))  # noqa: B023
            name = f"{fmt}{'' if every == 1 else f', every {every}'}"
            print(f"  loop writing {name + ':':<18} {DURATION_S / best:7.0f} s simulated per wall s, "
                  f"{path.stat().st_size / 2**20:6.2f} MiB")  # fmt: skip
        print(f"whole `pneubend run` of {LONG_RUN_S} s (start-up, loop, log, metrics, figures), warm cache:")
        for fmt in ("csv", "parquet"):
            wall_s = _whole_run(Path(tmp), fmt)
            print(f"  log {fmt + ':':<8} {wall_s:5.1f} s wall")


def _logged(loop, path: Path, columns: tuple[str, ...], fmt: str, every: int) -> None:
    """The loop writing its log, until the log is closed (every row in the file)."""
    with LogWriter(path, columns, fmt, every) as log:
        loop(lambda rows, *_: log.append(rows))


def _parquet_settings(rows, columns: tuple[str, ...]) -> None:
    """The log's Parquet settings against others, on `rows`: size, write and read CPU (every thread, best of
    REPEATS)."""
    table = pa.Table.from_batches([record_batch(rows, pa.schema([(name, pa.float64()) for name in columns]))])
    log = {**parquet_options(columns), "row_group_size": ROW_GROUP_ROWS}
    settings = {
        "the log's (zstd 1, split, dictionary)": log,
        "zstd level 3": {**log, "compression_level": 3},
        "zstd level 9": {**log, "compression_level": 9},
        "zstd level 19": {**log, "compression_level": 19},
        "one row group": {**log, "row_group_size": len(rows)},
        "split every column, no dictionary": {**log, "use_dictionary": False, "use_byte_stream_split": True},
        "no split (plain), zstd": {"compression": "zstd", "row_group_size": ROW_GROUP_ROWS},
    }
    print(f"  Parquet settings on these rows ({rows.size * 8 / 2**20:.1f} MiB of float64):")
    for name, options in settings.items():
        sink = pa.BufferOutputStream()
        write_s = min(_timed(lambda o=options: pq.write_table(table, pa.BufferOutputStream(), **o), time.process_time)
                      for _ in range(REPEATS))  # fmt: skip
        pq.write_table(table, sink, **options)
        data = sink.getvalue()
        read_s = min(_timed(lambda: pq.read_table(pa.BufferReader(data)), time.process_time) for _ in range(REPEATS))  # noqa: B023
        if not pq.read_table(pa.BufferReader(data)).equals(table):
            raise SystemExit(f"{name}: the file does not read back as written")
        print(f"    {name + ':':<38} {data.size / 2**20:6.2f} MiB, write {write_s * 1e3:6.0f} ms, "
              f"read {read_s * 1e3:4.0f} ms CPU")  # fmt: skip


def _timed(work, clock=time.perf_counter) -> float:
    start = clock()
    work()
    return clock() - start


def _written(rows, columns: tuple[str, ...], fmt: str) -> None:
    """`rows` through the log's writer, formatted on this thread, into memory."""
    schema = pa.schema([(name, pa.float64()) for name in columns])
    sink = pa.BufferOutputStream()
    if fmt == "parquet":
        writer = pq.ParquetWriter(sink, schema, **parquet_options(columns))
    else:
        stream = gzip.GzipFile(fileobj=io.BytesIO(), mode="wb", compresslevel=GZIP_LEVEL) if fmt == "csv.gz" else sink
        writer = pa_csv.CSVWriter(stream, schema, write_options=CSV_OPTIONS)
    for start in range(0, len(rows), CHUNK_TICKS):
        writer.write_batch(record_batch(rows[start : start + CHUNK_TICKS], schema))
    writer.close()


def _whole_run(tmp: Path, fmt: str) -> float:
    config = tmp / f"long_{fmt}.yaml"
    config.write_text(yaml.safe_dump({"references": [_sine(LONG_RUN_S)], "log": {"format": fmt}}))
    command = [sys.executable, "-m", "pneubend_cli", "run", str(config), "--out", str(tmp / f"out_{fmt}")]
    start = time.perf_counter()
    subprocess.run(command, check=True, capture_output=True)
    return time.perf_counter() - start


def _sine(duration_s: float) -> dict:
    return {"name": "sine", "kind": "sine", "duration_s": duration_s, "offset_deg": 25, "amplitude_deg": 15,
            "frequency_hz": 0.3}  # fmt: skip


if __name__ == "__main__":
    main()
