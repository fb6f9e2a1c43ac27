import contextlib
import json
import os
import signal
import subprocess
import sys
import time
import traceback
import warnings
from dataclasses import dataclass
from pathlib import Path
from unittest import mock

import pandas as pd
import pytest
from typer.testing import CliRunner

from pneubend_cli.config.loading import load_config
from pneubend_cli.hil.library import SHM_ENV, build_library

ROOT = Path(__file__).resolve().parents[1]
PAPER_CONFIG = ROOT / "configs" / "paper.yaml"

# The modules that pace ticks on this machine's clock (emulated rigs, the real-time clock): marked `realtime`, for
# the README's test command to run them alone, after the rest of the suite has run in two processes.
REALTIME_MODULES = {"test_hil.py", "test_rig_safety.py", "test_serial_backend.py", "test_nidaqmx_backend.py",
                    "test_backend_conformance.py", "test_realtime.py", "test_host_timing.py"}  # fmt: skip


@pytest.hookimpl(tryfirst=True)  # before `-m` selects by marker
def pytest_collection_modifyitems(items):
    for item in items:
        if item.path.name in REALTIME_MODULES:
            item.add_marker(pytest.mark.realtime)


@pytest.fixture(scope="session")
def paper_config():
    return load_config(PAPER_CONFIG)


@pytest.fixture(scope="session")
def twin_model_file(tmp_path_factory):
    """A hysteresis_model.json of the twin family holding the default twin's true hysteresis (no fit needed)."""
    from pneubend_cli.config.plant import PlantConfig
    from pneubend_cli.identification.modelfile import write_model_file
    from pneubend_cli.identification.models.twin import TwinModel

    plant = PlantConfig()
    model = TwinModel(plant.hysteresis, plant.sensors.pressure_offset_kpa, None, None)
    path = tmp_path_factory.mktemp("model") / "hysteresis_model.json"
    units = {"input": {"name": "pressure", "unit": "kPa"}, "output": {"name": "angle", "unit": "deg"}}
    write_model_file(path, model, units)
    return path


@pytest.fixture(scope="session")
def inverse_config(twin_model_file):
    """The paper config with the twin's true hysteresis model as the inverse-model methods' model."""
    return load_config(PAPER_CONFIG, [f"controller.inverse_model.path={twin_model_file}"])


@pytest.fixture(scope="session")
def short_reference(tmp_path_factory) -> Path:
    """The first 5 s of the shipped short reference, as a CSV reference (named after its file)."""
    import pandas as pd

    path = tmp_path_factory.mktemp("ref") / "odd_name.csv"
    shipped = pd.read_csv(ROOT / "trajectories" / "short_30s.csv")
    shipped[shipped["t_s"] <= 5.0].to_csv(path, index=False)
    return path


@pytest.fixture(scope="session")
def compare_dir(tmp_path_factory, short_reference) -> Path:
    """A directory `pneubend compare` wrote: PID and 2DoF on the shipped short reference and `short_reference`.
    Tests that change it work on a copy."""
    out = tmp_path_factory.mktemp("compare")
    done = pneubend(
        "compare", PAPER_CONFIG, "-t", "short_30s", "-t", short_reference, "-m", "pid", "-m", "two_dof", "--out", out
    )
    assert done.returncode == 0, done.stderr
    return only_dir(out)


@dataclass
class Done:
    """A finished command: its exit code and what it printed."""

    returncode: int
    stdout: str
    stderr: str


def pneubend(*args, cwd=ROOT) -> Done:
    """The command line as a user runs it (`pneubend_cli.cli.main`: its parsing, endings and exit codes), in this
    process: what a process adds (start-up, signals, the interpreter's own exit) is tested with processes of their
    own. An exception that escapes it is printed on stderr as the interpreter would print it."""
    from pneubend_cli.cli import main

    with (
        CliRunner().isolation(env={"MPLBACKEND": os.environ.get("MPLBACKEND")}) as (stdout, stderr, _),
        contextlib.chdir(cwd),
        mock.patch.object(sys, "argv", ["pneubend", *map(str, args)]),
        mock.patch("pneubend_cli.cli.app.exit_on_late_signals"),  # its handlers would outlive the command
        mock.patch.object(warnings, "formatwarning", warnings.formatwarning),
        warnings.catch_warnings(),
    ):
        warnings.resetwarnings()  # a fresh interpreter's filters, not the test run's (which records warnings)
        for category in (DeprecationWarning, PendingDeprecationWarning, ImportWarning, ResourceWarning):
            warnings.simplefilter("ignore", category)
        warnings.showwarning = _show_warning
        try:
            main()
            returncode = 0
        except SystemExit as exc:
            returncode = exc.code if isinstance(exc.code, int) else 0
        except BaseException:
            traceback.print_exc()
            returncode = 1
        sys.stdout.flush()
        sys.stderr.flush()
        return Done(returncode, stdout.getvalue().decode(), stderr.getvalue().decode())


def _show_warning(message, category, filename, lineno, file=None, line=None):
    sys.stderr.write(warnings.formatwarning(message, category, filename, lineno, line))


def only_dir(parent):
    (child,) = [p for p in parent.iterdir() if p.is_dir()]
    return child


def only_run_dir(parent):
    """The one run directory under `parent`, its manifest and its log."""
    run_dir = only_dir(parent)
    return run_dir, json.loads((run_dir / "manifest.json").read_text()), pd.read_csv(run_dir / "log.csv")


@pytest.fixture(scope="session")
def emulator_library(tmp_path_factory):
    """The CAIO library backed by the rig emulator, compiled with the machine's C compiler once per test run."""
    return build_library(tmp_path_factory.mktemp("caio"))


class Rig:
    """A rig emulator in its own process (`pneubend emulate-rig`), at `shm_path`."""

    def __init__(self, config: Path, shm_path: Path, library_dir: Path, *options: str):
        self.shm_path = shm_path
        self._output: tuple[str, str] | None = None
        self.env = {**os.environ, SHM_ENV: str(shm_path)}
        command = ["emulate-rig", config, "--shm", shm_path, "--library-dir", library_dir, *options]
        self.process = subprocess.Popen(
            [sys.executable, "-m", "pneubend_cli", *map(str, command)],
            cwd=ROOT,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        deadline = time.monotonic() + 120
        while not shm_path.exists():
            if self.process.poll() is not None or time.monotonic() > deadline:
                raise RuntimeError(f"the rig emulator did not start:\n{self.stop()[1]}")
            time.sleep(0.05)

    def stop(self) -> tuple[str, str]:
        """Ctrl-C the emulator (if still running); returns its (stdout, stderr). Harmless twice."""
        if self._output is None:
            if self.process.poll() is None:
                self.process.send_signal(signal.SIGINT)
            try:
                self._output = self.process.communicate(timeout=30)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self._output = self.process.communicate()
        return self._output


@pytest.fixture
def start_rig(tmp_path, emulator_library):
    """Start emulators for a test (each on its own shared file); all are stopped afterwards."""
    rigs = []

    def start(config: Path = PAPER_CONFIG, *options: str) -> Rig:
        rig = Rig(config, tmp_path / f"rig{len(rigs)}.shm", emulator_library.parent, *options)
        rigs.append(rig)
        return rig

    yield start
    for rig in rigs:
        rig.stop()


def wait_for_log(parent: Path, rows: int, timeout_s: float = 120) -> Path:
    """The log.csv a running command writes under `parent`, once it holds more than `rows` rows."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        logs = list(parent.glob("*/log.csv"))
        if logs and logged_rows(logs[0]) > rows:
            return logs[0]
        time.sleep(0.05)
    raise AssertionError(f"nothing under {parent} logged {rows} rows in {timeout_s:g} s")


def start_run(config: Path, out: Path, rig, *options) -> subprocess.Popen:
    """`pneubend run CONFIG --out OUT` in a process of its own against the rig (its environment), running."""
    command = [sys.executable, "-m", "pneubend_cli", "run", str(config), "--out", str(out), *map(str, options)]
    return subprocess.Popen(command, cwd=ROOT, env=rig.env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def ended_on_a_dead_board(run: subprocess.Popen, out: Path) -> tuple[dict, pd.DataFrame]:
    """A run whose board process was killed mid-run, once it ends: its readings froze, the loop vented, nothing
    answered to confirm it (exit 5, recorded). Returns the run's manifest and log."""
    _, stderr = run.communicate(timeout=60)
    assert run.returncode == 5, stderr
    _, manifest, log = only_run_dir(out)
    assert manifest["status"] == "fault" and manifest["safety"]["fault"]["kind"] == "readings_frozen", stderr
    assert manifest["ending"]["kind"] == "vent_unconfirmed" and manifest["ending"]["after"]["kind"] == "readings_frozen"
    vent = manifest["vent"]
    assert not vent["reached"] and vent["reason"] == "board_not_answering" and vent["writes"] >= 1
    assert "fault (readings_frozen)" in stderr and "warning:" in stderr and "Traceback" not in stderr
    assert 1000 <= len(log) == manifest["ticks_logged"]
    return manifest, log


def logged_rows(log_path: Path) -> int:
    return log_path.read_text().count("\n") - 1
