"""The closed loop: controller and backend, tick by tick, in chunks so progress, signals and divergence are seen.

One tick: take the current reading, compute the valve voltage, log the row, hold the
voltage for one tick, read again. A backend with the compiled fast path
(`backends.base.CompiledChunks`, the twin) runs a chunk in compiled code; any other runs
tick by tick in Python. Both do the same thing in the same order, and a test checks that
they agree bit for bit on the sim.

A backend other than the sim may be hardware running in real time, so its chunks are
short (REALTIME_CHUNK_S): a stop signal, a fault and the progress bar are all seen within
that. However the loop ends, the backend is vented before anything else happens.
"""

import time
from collections.abc import Callable
from functools import partial
from operator import attrgetter

import numpy as np

from pneubend_cli.backends.base import Backend, CompiledChunks
from pneubend_cli.control.cascade import (
    ControllerParams,
    controller_step,
    initial_controller_state,
    pressure_loop_step,
)
from pneubend_cli.core.errors import Diverged
from pneubend_cli.core.log_schema import EXTRA_START, LOG_COLUMNS, record_tick
from pneubend_cli.core.stop_signals import StopFlag
from pneubend_cli.evaluation.divergence import column_bounds, diverged, first_bad_row

# Ticks per chunk: 5 s at 500 Hz, a few milliseconds of compiled work.
CHUNK_TICKS = 2500
# Longest chunk on a backend that may run in real time.
REALTIME_CHUNK_S = 0.1

# Called after each chunk with its rows (a view on a reused buffer: copy what you keep) and
# the ticks [start, stop) they hold.
ChunkCallback = Callable[[np.ndarray, int, int], None]
# Fills the rows of ticks [start, stop) into buffer rows [0, stop - start).
ChunkRunner = Callable[[np.ndarray, int, int], None]


def run_in_chunks(
    ticks: int,
    columns: tuple[str, ...],
    run_chunk: ChunkRunner,
    on_chunk: ChunkCallback,
    chunk_ticks: int,
    on_end: Callable[[], object],
    keep_log: bool = True,
) -> np.ndarray | None:
    """Run `ticks` ticks chunk by chunk into one reused buffer, handing each finished chunk to `on_chunk`.

    Memory stays flat whatever the run's length, unless `keep_log` collects the whole log
    (ticks x columns), which is then returned. Each chunk is checked for divergence
    (`divergence`): the rows before the first bad tick are handed on, then Diverged is
    raised. Stop signals are taken between chunks (see `stop_signals`). However the loop
    ends, `on_end` (the backend's vent) runs first, with the signals still held off;
    then the exception propagates after `on_chunk` has seen every completed row. A vent
    that raises (VentUnconfirmed) replaces the exception, which it keeps as its context.
    """
    buffer = np.full((max(1, min(chunk_ticks, ticks)), len(columns)), np.nan)
    bounds = column_bounds(columns)
    kept: list[np.ndarray] = []

    def deliver(rows: np.ndarray, start: int) -> None:
        if len(rows):
            on_chunk(rows, start, start + len(rows))
            if keep_log:
                kept.append(rows.copy())

    start, in_hand = 0, False  # in_hand: the buffer holds rows not yet handed on
    with StopFlag() as stop_flag:
        try:
            while start < ticks:
                stop = min(start + chunk_ticks, ticks)
                buffer.fill(np.nan)
                in_hand = True
                run_chunk(buffer, start, stop)
                rows, in_hand = buffer[: stop - start], False
                bad, column = first_bad_row(rows, bounds)
                if bad >= 0:
                    deliver(rows[:bad], start)
                    start += bad
                    raise diverged(columns, bounds, rows[bad], column, start)
                deliver(rows, start)
                start = stop
                stop_flag.check()
        except Diverged:
            on_end()
            raise
        except BaseException:
            try:
                on_end()
            finally:  # also when the vent itself fails (VentUnconfirmed): what ran is kept
                if in_hand:  # a tick-by-tick chunk stopped part way (a fault): keep the ticks it finished
                    deliver(buffer[: int(np.count_nonzero(~np.isnan(buffer[:, 0])))], start)
            raise
        on_end()
    return np.concatenate(kept) if keep_log else None


def run_closed_loop(
    backend: Backend,
    params: ControllerParams,
    reference_deg: np.ndarray,
    seed: int,
    on_chunk: ChunkCallback,
    chunk_ticks: int = CHUNK_TICKS,
    keep_log: bool = True,
) -> np.ndarray | None:
    """Track `reference_deg` (one value per tick); returns the log (ticks x LOG_COLUMNS + extras),
    or None with `keep_log=False` (the log then only reaches `on_chunk`, in flat memory)."""
    return run_on_backend(
        backend, params, reference_deg, seed, lambda: initial_controller_state(params, reference_deg[0]),
        attrgetter("closed_loop_chunk"), _step_ticks, LOG_COLUMNS, on_chunk, chunk_ticks, keep_log,
    )  # fmt: skip


def run_on_backend(backend: Backend, params: ControllerParams, targets: np.ndarray, seed: int,
                   initial_state: Callable[[], object], fast_chunk: Callable[[CompiledChunks], Callable],
                   step_ticks: Callable, columns: tuple[str, ...], on_chunk: ChunkCallback, chunk_ticks: int,
                   keep_log: bool = True) -> np.ndarray | None:  # fmt: skip
    """A loop on `backend` following `targets` (one per tick), logged in `columns` then the backend's extras: chunks
    through `fast_chunk(backend)` on the compiled fast path, else `step_ticks(backend, ...)` in real-time chunks.

    Reset and `initial_state()` come in the first chunk, inside the signal guard: they may vent, wait, compile.
    """
    if isinstance(backend, CompiledChunks):
        run = fast_chunk(backend)
    else:
        warm_up_tick_path(params)
        chunk_ticks = min(chunk_ticks, max(1, round(REALTIME_CHUNK_S / backend.dt_s)))
        run = partial(step_ticks, backend)
    loop: dict = {}

    def run_chunk(buffer: np.ndarray, start: int, stop: int) -> None:
        if not loop:
            loop.update(reading=backend.reset(seed), state=initial_state())
        loop["state"], loop["reading"] = run(params, loop["state"], loop["reading"], targets, buffer, start, stop)

    columns = columns + backend.extra_columns
    return run_in_chunks(targets.size, columns, run_chunk, on_chunk, chunk_ticks, backend.vent, keep_log)


def prepare_loop(backend: Backend, params: ControllerParams) -> float:
    """Compile (or load from the cache) the loop's code before a timed run; returns the seconds it took."""
    start = time.perf_counter()
    with StopFlag():  # a stop signal waits for the compiler, then is raised on leaving
        if isinstance(backend, CompiledChunks):
            backend.prepare_chunks(params)
            first_bad_row(np.zeros((1, 1)), np.zeros(1))
        else:
            warm_up_tick_path(params)
    return time.perf_counter() - start


def warm_up_tick_path(params: ControllerParams) -> None:
    """Load (or compile) every compiled function a tick-by-tick loop calls, so its first tick is on time."""
    with StopFlag():
        _, out = controller_step(params, initial_controller_state(params, 0.0), 0.0, 0.0, 0.0)
        record_tick(np.zeros(len(LOG_COLUMNS)), 0.0, 0.0, 0.0, 0.0, out)
        first_bad_row(np.zeros((1, 1)), np.zeros(1))
        pressure_loop_step(params, 0.0, 0.0, 0.0, 0.0)


def _step_ticks(backend, params, state, reading, reference_deg, log, start, stop):
    """Ticks [start, stop) through the backend's `step`, tick k logged in `log[k - start]`."""
    dt = params.dt_s
    for k in range(start, stop):
        state, out = controller_step(params, state, reference_deg[k], reading.angle_deg, reading.pressure_kpa)
        row = log[k - start]
        record_tick(row, k * dt, reference_deg[k], reading.angle_deg, reading.pressure_kpa, out)
        reading = backend.step(out.valve_v)
        row[EXTRA_START:] = backend.extra_values()
    return state, reading
