"""--scheduler: robust and sweep on a real Dask cluster (a scheduler and two workers on localhost) equal the local runs.

The cluster is started once for the module, each process in its own process group
with this interpreter and this source tree, and stopped afterwards; the teardown
checks that no process of the cluster is left.
"""

import json
import os
import re
import signal
import socket
import subprocess
import sys
import threading
import time
from contextlib import contextmanager

import pytest
from typer.testing import CliRunner

from pneubend_cli.cli import app
from pneubend_cli.core.errors import InputError

from conftest import ROOT, pneubend

distributed = pytest.importorskip("distributed")

SHORT_CONFIG = """\
seed: 5
references:
  - {name: sine_4s, kind: sine, duration_s: 4.0, frequency_hz: 0.5}
"""
START_TIMEOUT_S = 120


def _free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


def _start(*args: str, log) -> subprocess.Popen:
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    return subprocess.Popen(
        [sys.executable, "-m", "dask", *args], cwd=ROOT, env=env, stdout=log, stderr=subprocess.STDOUT,
        start_new_session=True,
    )  # fmt: skip


@pytest.fixture(scope="module")
def cluster(tmp_path_factory):
    """The address of a scheduler with two single-threaded workers, all on this machine."""
    with _local_cluster(tmp_path_factory.mktemp("cluster"), workers=2) as (address, _processes):
        yield address


@pytest.fixture
def small_cluster(tmp_path_factory):
    """A scheduler and its one worker, each a process group of its own, for a test to kill: (address, scheduler,
    worker)."""
    with _local_cluster(tmp_path_factory.mktemp("small_cluster"), workers=1) as (address, processes):
        yield address, *processes


@contextmanager
def _local_cluster(logs, workers: int):
    address = f"tcp://127.0.0.1:{_free_port()}"
    processes = []
    try:
        with open(logs / "scheduler.log", "w") as log:
            processes.append(_start("scheduler", "--host", "127.0.0.1", "--port", address.rsplit(":", 1)[1],
                                    "--no-dashboard", log=log))  # fmt: skip
        for i in range(workers):
            with open(logs / f"worker{i}.log", "w") as log:
                processes.append(_start("worker", address, "--nworkers", "1", "--nthreads", "1", "--no-dashboard",
                                        "--name", f"w{i}", log=log))  # fmt: skip
        with distributed.Client(address, timeout=START_TIMEOUT_S) as client:
            client.wait_for_workers(workers, timeout=START_TIMEOUT_S)
            assert sorted(client.nthreads().values()) == [1] * workers
        yield address, processes
    finally:
        for process in processes:
            _stop_group(process)
        _assert_groups_gone([p.pid for p in processes])


def _stop_group(process: subprocess.Popen, signum: int = signal.SIGTERM) -> None:
    """Stop `process` and its group (a worker's nanny and the worker it started)."""
    try:
        os.killpg(process.pid, signum)
    except ProcessLookupError:
        pass
    try:
        process.wait(timeout=30)
    except subprocess.TimeoutExpired:
        os.killpg(process.pid, signal.SIGKILL)
        process.wait()


def _assert_groups_gone(groups: list[int]) -> None:
    deadline = time.monotonic() + 30
    for group in groups:
        while True:
            try:
                os.killpg(group, 0)
            except ProcessLookupError:
                break
            if time.monotonic() > deadline:
                os.killpg(group, signal.SIGKILL)
                raise AssertionError(f"a process of the cluster (group {group}) was still running")
            time.sleep(0.1)


@pytest.fixture
def short_config(tmp_path):
    path = tmp_path / "short.yaml"
    path.write_text(SHORT_CONFIG)
    return path


def _only_dir(parent):
    (child,) = parent.iterdir()
    return child


def test_robust_on_the_cluster_equals_the_local_run_bit_for_bit(cluster, short_config, tmp_path):
    common = ["robust", short_config, "--samples", "6", "-m", "pid", "-m", "two_dof"]  # 6: the least with a CI
    local = pneubend(*common, "--jobs", "2", "--out", tmp_path / "local")
    assert local.returncode == 0, local.stderr
    remote = pneubend(*common, "--scheduler", cluster, "--out", tmp_path / "cluster")
    assert remote.returncode == 0, remote.stderr
    local_dir, cluster_dir = _only_dir(tmp_path / "local"), _only_dir(tmp_path / "cluster")
    for name in ("samples.csv", "summary.csv", "ratios.csv", "summary.md"):
        assert (local_dir / name).read_bytes() == (cluster_dir / name).read_bytes(), name
    assert local.stdout.replace(str(local_dir), "") == remote.stdout.replace(str(cluster_dir), "")


def test_sweep_on_the_cluster_equals_the_local_run_bit_for_bit(cluster, short_config, tmp_path):
    common = ["sweep", short_config, "--set", "plant.mechanics.damping_ratio=0.6,0.8,1.0", "-m", "pid", "-m", "two_dof"]
    local = pneubend(*common, "--out", tmp_path / "local")
    assert local.returncode == 0, local.stderr
    remote = pneubend(*common, "--scheduler", cluster, "--out", tmp_path / "cluster")
    assert remote.returncode == 0, remote.stderr
    local_dir, cluster_dir = _only_dir(tmp_path / "local"), _only_dir(tmp_path / "cluster")
    assert (local_dir / "summary.csv").read_bytes() == (cluster_dir / "summary.csv").read_bytes()
    assert len((local_dir / "summary.csv").read_text().splitlines()) == 1 + 3 * 2


def test_an_unreachable_scheduler_is_bad_input(short_config, tmp_path):
    nobody = f"tcp://127.0.0.1:{_free_port()}"
    done = pneubend("robust", short_config, "--samples", "2", "--scheduler", nobody, "--out", tmp_path / "out")
    assert done.returncode == 2 and f"--scheduler {nobody}: cannot reach a Dask scheduler" in done.stderr
    assert not (tmp_path / "out").exists()


def test_sweep_takes_jobs_or_a_scheduler_not_both(short_config, tmp_path):
    done = CliRunner().invoke(
        app, ["sweep", str(short_config), "--set", "seed=1,2", "--jobs", "1", "--scheduler", "tcp://127.0.0.1:1",
              "--out", str(tmp_path / "out")],
    )  # fmt: skip
    assert done.exit_code == 2 and "with --scheduler the cluster's workers run the tasks" in done.stderr
    assert not (tmp_path / "out").exists()


class _Service:
    """A TCP server on localhost that accepts every connection and then answers `reply` (None: never a byte)."""

    def __init__(self, reply: bytes | None):
        self._server = socket.create_server(("127.0.0.1", 0))
        self.address = f"tcp://127.0.0.1:{self._server.getsockname()[1]}"
        self._reply, self._held = reply, []
        threading.Thread(target=self._serve, daemon=True).start()

    def _serve(self) -> None:
        while True:
            try:
                connection, _ = self._server.accept()
            except OSError:
                return
            self._held.append(connection)  # held open: a silent service never closes either
            if self._reply is not None:
                connection.sendall(self._reply)

    def close(self) -> None:
        self._server.close()
        for connection in self._held:
            connection.close()


@pytest.mark.parametrize(
    "reply",
    [None, b"\xff" * 64, b"HTTP/1.1 400 Bad Request\r\nContent-Length: 0\r\n\r\n", b"\x10" + bytes(7) + bytes(16)],
    ids=["silent", "garbage", "http", "not-a-handshake"],
)
def test_a_service_that_is_no_dask_scheduler_is_refused_within_the_probe_timeout(reply):
    """A port that accepts TCP and never speaks Dask, or answers what would make a client allocate exabytes."""
    from pneubend_cli.experiment.scheduler_probe import probe_scheduler

    service = _Service(reply)
    host, port = service.address.removeprefix("tcp://").rsplit(":", 1)
    try:
        start = time.monotonic()
        with pytest.raises(InputError, match=re.escape(f"--scheduler {service.address}")):
            probe_scheduler(service.address, host, int(port), None, timeout_s=2.0)
        elapsed_s = time.monotonic() - start
    finally:
        service.close()
    assert elapsed_s < 2.0 + 1.0  # at most one probe timeout


def test_tls_without_dask_tls_settings_is_refused_naming_the_option(short_config, tmp_path):
    service = _Service(None)
    address = service.address.replace("tcp://", "tls://")
    try:
        done = pneubend("sweep", short_config, "--set", "seed=1,2", "--scheduler", address, "--out", tmp_path / "out")
    finally:
        service.close()
    assert done.returncode == 2 and f"--scheduler {address}" in done.stderr and "tls" in done.stderr
    assert not (tmp_path / "out").exists()


def _start_study(short_config, address, out):
    """A robust study on the cluster at `address`, long enough to be stopped mid-way; returns once its manifest
    is written and its first batch has been running a while."""
    study = subprocess.Popen(
        [sys.executable, "-m", "pneubend_cli", "robust", str(short_config), "--samples", "400", "--yes",
         "--scheduler", address, "--out", str(out)],
        cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True,
    )  # fmt: skip
    deadline = time.monotonic() + START_TIMEOUT_S
    while not any(out.glob("*/manifest.json")):
        assert study.poll() is None and time.monotonic() < deadline, study.communicate()
        time.sleep(0.1)
    time.sleep(3.0)
    return study


def _ended(study, out, code, status):
    _, err = study.communicate(timeout=START_TIMEOUT_S)
    assert study.returncode == code, err
    assert "Traceback" not in err
    (directory,) = out.iterdir()
    manifest = json.loads((directory / "manifest.json").read_text())
    assert manifest["status"] == status
    assert (directory / "partial_samples.csv").is_file() and not (directory / "samples.csv").exists()
    return manifest, err


def test_a_cluster_whose_only_worker_dies_ends_the_study_as_a_fault_keeping_what_finished(
    small_cluster, short_config, tmp_path
):
    from pneubend_cli.experiment.workers import NO_WORKERS_DEADLINE_S

    address, _scheduler, worker = small_cluster
    study = _start_study(short_config, address, tmp_path / "out")
    _stop_group(worker, signal.SIGKILL)
    killed = time.monotonic()
    manifest, _ = _ended(study, tmp_path / "out", 3, "fault")
    assert manifest["ending"] == {"kind": "cluster"}
    assert time.monotonic() - killed < NO_WORKERS_DEADLINE_S + 30


def test_a_stop_signal_is_honoured_while_the_study_waits_for_a_lost_worker(small_cluster, short_config, tmp_path):
    address, _scheduler, worker = small_cluster
    study = _start_study(short_config, address, tmp_path / "out")
    _stop_group(worker, signal.SIGKILL)
    time.sleep(2.0)  # the study now waits for a worker that will not come
    os.killpg(study.pid, signal.SIGTERM)
    _ended(study, tmp_path / "out", 143, "terminated")


def test_losing_the_scheduler_mid_study_is_a_fault_not_a_traceback(small_cluster, short_config, tmp_path):
    address, scheduler, _worker = small_cluster
    study = _start_study(short_config, address, tmp_path / "out")
    _stop_group(scheduler, signal.SIGKILL)
    manifest, _ = _ended(study, tmp_path / "out", 3, "fault")
    assert manifest["ending"] == {"kind": "cluster"}
