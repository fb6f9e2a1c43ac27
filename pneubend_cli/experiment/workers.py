"""Where batches of evaluation tasks run: this process's threads, a local process pool, or a Dask cluster.

Every runner takes batches (lists of `EvaluationTask`) and yields each batch's outcomes
in the order the batches were given, whatever order they finish in. A task's outcome
depends on the task alone (its own noise generator, its own loop), so the same tasks
give bit for bit the same outcomes on every runner, however they are batched.

- `ThreadRunner`: numba's threads in this process (`sweep`'s local default).
- `ProcessRunner`: a pool of worker processes on this machine, each compiled once (it
  loads the kernel from numba's on-disk cache at its first batch) and evaluating one batch
  at a time on one thread; the Python around the kernel (noise draws, metrics) then
  runs in parallel too (`robust`'s local default).
- `DaskRunner`: an existing Dask distributed cluster (`--scheduler tcp://HOST:8786`);
  every worker must have the same pneubend installed.
"""

import concurrent.futures
import multiprocessing
import os
import re
import signal
from collections.abc import Iterable, Iterator, Sequence
from contextlib import contextmanager
from typing import Protocol

from pneubend_cli.errors import InputError
from pneubend_cli.evaluation import EvaluationTask, Outcome, evaluate

# How long to wait for a scheduler to answer before telling the user it cannot be reached.
CONNECT_TIMEOUT_S = 10.0


class Runner(Protocol):
    workers: int  # batches evaluated at the same time
    threads_per_batch: int  # threads one batch is spread over
    where: str  # for the manifest

    def outcomes(self, batches: Iterable[Sequence[EvaluationTask]]) -> Iterator[list[Outcome]]: ...

    def close(self) -> None: ...


def evaluate_batch(tasks: Sequence[EvaluationTask]) -> list[Outcome]:
    """One batch on one thread: what a pool process or a Dask worker runs."""
    return evaluate(tasks, threads=1)


class _ClosingRunner:
    """A runner is a context manager that closes it."""

    def close(self) -> None:
        pass

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.close()


class ThreadRunner(_ClosingRunner):
    """Batches one after another in this process, each spread over `threads` numba threads."""

    def __init__(self, threads: int):
        self.workers = 1
        self.threads_per_batch = threads
        self.where = f"{threads} threads in this process"

    def outcomes(self, batches: Iterable[Sequence[EvaluationTask]]) -> Iterator[list[Outcome]]:
        for batch in batches:
            yield evaluate(batch, self.threads_per_batch)


class ProcessRunner(_ClosingRunner):
    """A pool of `processes` worker processes on this machine.

    Workers are spawned, not forked (forking a process whose numba threads have run is
    unsafe with some of numba's threading layers). They are started with SIGINT blocked
    (a blocked signal stays blocked in the child, across exec), so Ctrl-C reaches only
    this process, which stops between batches; a worker that took Ctrl-C itself, say
    while still starting up, would die and break the pool.
    """

    def __init__(self, processes: int):
        self.workers = processes
        self.threads_per_batch = 1
        self.where = f"a local pool of {processes} processes"
        self._pool = concurrent.futures.ProcessPoolExecutor(processes, mp_context=multiprocessing.get_context("spawn"))

    def outcomes(self, batches: Iterable[Sequence[EvaluationTask]]) -> Iterator[list[Outcome]]:
        with _sigint_blocked():  # the pool spawns its workers as the first batches are submitted
            futures = [self._pool.submit(evaluate_batch, list(batch)) for batch in batches]
        for future in futures:
            yield future.result()

    def close(self) -> None:
        self._pool.shutdown(wait=True, cancel_futures=True)


class DaskRunner(_ClosingRunner):
    """The workers of an existing Dask distributed cluster, reached through its scheduler."""

    def __init__(self, address: str):
        try:
            from distributed import Client
        except ImportError:
            raise InputError(
                "--scheduler needs Dask distributed: pip install 'pneubend[cluster]' (on every worker too)"
            ) from None
        _check_address(address)
        try:
            self._client = Client(address, timeout=CONNECT_TIMEOUT_S, set_as_default=False)
        except (OSError, TimeoutError, ValueError) as exc:
            raise InputError(f"--scheduler {address}: cannot reach a Dask scheduler there ({exc})") from None
        self.address = address
        try:
            self._client.wait_for_workers(1, timeout=CONNECT_TIMEOUT_S)
        except TimeoutError:
            self._client.close()
            raise InputError(f"--scheduler {address}: the scheduler has no workers; start some (dask worker)") from None
        self.workers = sum(self._client.nthreads().values())
        self.threads_per_batch = 1
        self.where = f"the Dask cluster at {address} ({self.workers} worker threads when it started)"

    def outcomes(self, batches: Iterable[Sequence[EvaluationTask]]) -> Iterator[list[Outcome]]:
        # pure=False: equal batches are still evaluated (and timed) each time they are sent.
        futures = [self._client.submit(evaluate_batch, list(batch), pure=False) for batch in batches]
        try:
            for future in futures:
                try:
                    yield future.result()
                except ImportError as exc:
                    raise InputError(
                        f"--scheduler {self.address}: a worker cannot import pneubend ({exc}); "
                        "install the same pneubend on every worker"
                    ) from None
        finally:
            self._client.cancel(futures)

    def close(self) -> None:
        self._client.close()


_ADDRESS = re.compile(r"(?:(tcp|tls)://)?(\[[0-9a-fA-F:]+\]|[A-Za-z0-9.-]+):([0-9]{1,5})")


def _check_address(address: str) -> None:
    """Refuse a scheduler address that is not [tcp:// or tls://]HOST:PORT before any client is made (a client
    half-made from a malformed one lingers and prints a traceback when collected)."""
    match = _ADDRESS.fullmatch(address)
    if not match or not 1 <= int(match.group(3)) <= 65535:
        raise InputError(f"--scheduler {address!r}: expected tcp://HOST:PORT (a port 1-65535), e.g. tcp://node1:8786")


def open_runner(scheduler: str | None, jobs: int, local: type[ThreadRunner] | type[ProcessRunner]) -> Runner:
    """The Dask cluster at `scheduler` if one is given, else the `local` runner with `jobs` workers."""
    if scheduler is not None:
        return DaskRunner(scheduler)
    return local(jobs)


def check_local_jobs(jobs: int | None, scheduler: str | None) -> int:
    """Worker processes of the local pool: 1 up to this process's cores (default all); none with a scheduler."""
    if scheduler is not None:
        if jobs is not None:
            raise InputError("--jobs sizes the local pool; with --scheduler the cluster's workers run the tasks")
        return 0
    cores = len(os.sched_getaffinity(0))
    if jobs is None:
        return cores
    if not 1 <= jobs <= cores:
        raise InputError(f"--jobs {jobs}: expected 1..{cores} (the cores available to this process)")
    return jobs


@contextmanager
def _sigint_blocked() -> Iterator[None]:
    """SIGINT held back from this thread, and from the processes it starts, until the block ends (then delivered)."""
    previous = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, previous)
