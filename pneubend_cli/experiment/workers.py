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
import gc
import logging
import multiprocessing
import os
import re
import signal
import threading
import time
from collections.abc import Iterable, Iterator, Sequence
from contextlib import contextmanager
from typing import Protocol

from pneubend_cli.core.errors import InputError, RigFault
from pneubend_cli.core.stop_signals import STOP_SIGNALS, StopFlag
from pneubend_cli.evaluation import EvaluationTask, Outcome, evaluate
from pneubend_cli.experiment.scheduler_probe import probe_scheduler

# How long to wait for a scheduler to answer (connecting, and every question asked of it) before giving up.
CONNECT_TIMEOUT_S = 10.0
# How often a wait for a batch looks at the stop signals and, on a cluster, at the cluster.
POLL_S = 0.5
# How often a wait on a cluster asks the scheduler for its workers; how long it may have none before the study
# ends (a worker's nanny restarts a worker that died well within this).
WORKER_CHECK_S = 2.0
NO_WORKERS_DEADLINE_S = 15.0


class Runner(Protocol):
    workers: int  # batches evaluated at the same time
    threads_per_batch: int  # threads one batch is spread over
    where: str  # for the manifest

    def outcomes(
        self, batches: Iterable[Sequence[EvaluationTask]], stop: StopFlag | None = None
    ) -> Iterator[list[Outcome]]: ...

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

    def outcomes(
        self, batches: Iterable[Sequence[EvaluationTask]], stop: StopFlag | None = None
    ) -> Iterator[list[Outcome]]:
        for batch in batches:
            yield evaluate(batch, self.threads_per_batch)


class ProcessRunner(_ClosingRunner):
    """A pool of `processes` worker processes on this machine.

    Workers are spawned, not forked (forking a process whose numba threads have run is
    unsafe with some of numba's threading layers). They are started with the stop signals
    blocked (a blocked signal stays blocked in the child, across exec), so Ctrl-C, or a
    SIGTERM to the whole process group, reaches only this process, which stops between
    batches and records the ending; a worker that took the signal itself would die and
    break the pool (a `failed` study instead of `interrupted` or `terminated`).
    """

    def __init__(self, processes: int):
        self.workers = processes
        self.threads_per_batch = 1
        self.where = f"a local pool of {processes} processes"
        self._pool = concurrent.futures.ProcessPoolExecutor(
            processes, mp_context=multiprocessing.get_context("spawn"), initializer=_end_with, initargs=(os.getpid(),)
        )

    def outcomes(
        self, batches: Iterable[Sequence[EvaluationTask]], stop: StopFlag | None = None
    ) -> Iterator[list[Outcome]]:
        with _stop_signals_blocked():  # the pool spawns its workers as the first batches are submitted
            futures = [self._pool.submit(evaluate_batch, list(batch)) for batch in batches]
        try:
            for future in futures:
                while not concurrent.futures.wait([future], timeout=POLL_S).done:
                    _check(stop)
                yield future.result()
        finally:
            for future in futures:
                future.cancel()

    def close(self) -> None:
        self._pool.shutdown(wait=True, cancel_futures=True)


def _end_with(parent_pid: int) -> None:
    """(In a pool's worker.) End when the study's process has gone, however it went (an exit after its ending
    was recorded, SIGKILL): the worker ignores stop signals, and its queue's pipe never closes on it."""

    def watch() -> None:
        while os.getppid() == parent_pid:
            time.sleep(POLL_S)
        os._exit(0)

    threading.Thread(target=watch, name="parent-watch", daemon=True).start()


class DaskRunner(_ClosingRunner):
    """The workers of an existing Dask distributed cluster, reached through its scheduler.

    Every wait is bounded: the address is probed first (`scheduler_probe`: a service that
    never speaks Dask or answers garbage is refused within its timeout), every question to
    the scheduler has `CONNECT_TIMEOUT_S`, and a wait for a batch ends the study as a
    `fault` (kind `cluster`) when the scheduler is lost or stops answering, or has had no
    worker for `NO_WORKERS_DEADLINE_S`. The stop signals are looked at every `POLL_S`.
    """

    def __init__(self, address: str):
        try:
            from distributed import Client
        except ImportError:
            raise InputError(
                "--scheduler needs Dask distributed: pip install 'pneubend[cluster]' (on every worker too)"
            ) from None
        scheme, host, port = _check_address(address)
        security = _security(address) if scheme == "tls" else None
        probe_scheduler(
            address, host, port, security.get_connection_args("client")["ssl_context"] if security else None
        )
        self.address = address
        # A lost scheduler is this study's ending, told once; Dask's own log would add a traceback per retry.
        self._log_levels = {name: logging.getLogger(name).level for name in _DASK_LOGS}
        for name in _DASK_LOGS:
            logging.getLogger(name).setLevel(logging.CRITICAL + 1)
        try:
            self._client = Client(address, timeout=CONNECT_TIMEOUT_S, set_as_default=False, security=security)
            self._client.wait_for_workers(1, timeout=CONNECT_TIMEOUT_S)
            self.workers = sum(self._ask(self._client.nthreads).values())
        except (OSError, TimeoutError, ValueError, RigFault) as exc:
            self.close()
            if isinstance(exc, TimeoutError) and hasattr(self, "_client"):
                raise InputError(
                    f"--scheduler {address}: the scheduler has no workers; start some (dask worker)"
                ) from None
            raise InputError(f"--scheduler {address}: cannot reach a Dask scheduler there ({exc})") from None
        except BaseException:
            self.close()
            raise
        self.threads_per_batch = 1
        self.where = f"the Dask cluster at {address} ({self.workers} worker threads when it started)"

    def outcomes(
        self, batches: Iterable[Sequence[EvaluationTask]], stop: StopFlag | None = None
    ) -> Iterator[list[Outcome]]:
        # pure=False: equal batches are still evaluated (and timed) each time they are sent.
        futures = [self._client.submit(evaluate_batch, list(batch), pure=False) for batch in batches]
        try:
            for future in futures:
                yield self._result(future, stop)
        finally:
            if self._client.status == "running":
                self._client.cancel(futures)

    def _result(self, future, stop: StopFlag | None) -> list[Outcome]:
        from distributed.client import FutureCancelledError
        from distributed.scheduler import KilledWorker

        finished = threading.Event()
        future.add_done_callback(lambda _: finished.set())
        asked = without_workers = time.monotonic()
        while True:
            _check(stop)
            # Polling the future's own status starts no gather on the client's loop: a timed-out
            # `result(timeout=...)` leaves one behind, which prints a traceback when it fails later.
            finished.wait(POLL_S)
            try:
                if future.done():
                    return future.result(timeout=CONNECT_TIMEOUT_S)
            except TimeoutError:
                pass  # its data was lost with a worker after it finished: the scheduler computes it again
            except ImportError as exc:
                raise InputError(
                    f"--scheduler {self.address}: a worker cannot import pneubend ({exc}); "
                    "install the same pneubend on every worker"
                ) from None
            except KilledWorker as exc:
                lost = f"the Dask cluster at {self.address} lost the workers of a batch ({exc})"
                raise RigFault("cluster", lost) from None
            except (FutureCancelledError, OSError) as exc:
                raise self._lost(f"a batch was lost ({type(exc).__name__})") from None
            if self._client.status != "running":
                raise self._lost(f"the client is {self._client.status}")
            now = time.monotonic()
            if now - asked >= WORKER_CHECK_S:
                asked = now
                if self._ask(self._client.nthreads):
                    without_workers = now
                elif now - without_workers >= NO_WORKERS_DEADLINE_S:
                    raise RigFault(
                        "cluster",
                        f"the Dask cluster at {self.address} has had no worker for {NO_WORKERS_DEADLINE_S:g} s; "
                        "what finished is kept",
                    )

    def _ask(self, question):
        """The scheduler's answer to `question` (a client method), or a fault if none comes in CONNECT_TIMEOUT_S."""
        try:
            return question(callback_timeout=CONNECT_TIMEOUT_S)
        except (TimeoutError, OSError) as exc:
            raise self._lost(f"it did not answer within {CONNECT_TIMEOUT_S:g} s ({type(exc).__name__})") from None

    def _lost(self, why: str) -> RigFault:
        return RigFault("cluster", f"lost the Dask scheduler at {self.address}: {why}; what finished is kept")

    def close(self) -> None:
        try:
            if hasattr(self, "_client"):
                self._client.close(timeout=CONNECT_TIMEOUT_S)
        except (TimeoutError, OSError):
            pass  # a scheduler already gone: nothing is left to close
        finally:
            gc.collect()  # a gather the lost cluster left unfinished reports itself when collected: while still quiet
            for name, level in self._log_levels.items():
                logging.getLogger(name).setLevel(level)


# Dask's loggers that print on their own (each has its handler and level), tornado's under them, and asyncio's,
# which prints a traceback for each of the client's gathers that a lost worker or scheduler ended unheard.
_DASK_LOGS = ("distributed", "distributed.client", "tornado", "asyncio")
_ADDRESS = re.compile(r"(?:(tcp|tls)://)?(\[[0-9a-fA-F:]+\]|[A-Za-z0-9.-]+):([0-9]{1,5})")


def _check_address(address: str) -> tuple[str, str, int]:
    """Refuse a scheduler address that is not [tcp:// or tls://]HOST:PORT before any client is made (a client
    half-made from a malformed one lingers and prints a traceback when collected); else its scheme, host, port."""
    match = _ADDRESS.fullmatch(address)
    if not match or not 1 <= int(match.group(3)) <= 65535:
        raise InputError(f"--scheduler {address!r}: expected tcp://HOST:PORT (a port 1-65535), e.g. tcp://node1:8786")
    return match.group(1) or "tcp", match.group(2), int(match.group(3))


def _security(address: str):
    """Dask's TLS settings (its config's distributed.comm.tls), refused unless they give this client a certificate
    authority and a certificate (Dask makes no TLS context without both)."""
    from distributed.security import Security

    security = Security()
    if security.get_connection_args("client").get("ssl_context") is None:
        raise InputError(
            f"--scheduler {address}: tls:// needs Dask's TLS settings: distributed.comm.tls.ca-file and "
            "distributed.comm.tls.client.cert (and .key) in the Dask config, or DASK_DISTRIBUTED__COMM__TLS__CA_FILE, "
            "DASK_DISTRIBUTED__COMM__TLS__CLIENT__CERT"
        )
    return security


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


def _check(stop: StopFlag | None) -> None:
    if stop is not None:
        stop.check()


@contextmanager
def _stop_signals_blocked() -> Iterator[None]:
    """The stop signals held back from this thread, and from the processes it starts, until the block ends (then
    delivered)."""
    previous = signal.pthread_sigmask(signal.SIG_BLOCK, set(STOP_SIGNALS))
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, previous)
