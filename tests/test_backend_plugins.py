"""Backends registered through entry points: the example plug-in in examples/, its settings section, and
`check-backend` (the conformance check) on the built-ins and on the plug-in.

The example plug-in is installed beside pneubend as a user installs one (`pip install
./examples/pneubend-example-backend`, which `.ci/run` runs); where it is missing, these tests install it
into the running environment first, and fail, rather than skip, if that fails.
"""

import json
import subprocess
import sys

import pytest
import yaml

from pneubend_cli.backends.conformance import check_backend
from pneubend_cli.backends.factory import make_backend
from pneubend_cli.config.loading import load_config
from pneubend_cli.core.plugins import BACKENDS_GROUP, registered

from conftest import PAPER_CONFIG, ROOT, only_dir, pneubend

EXAMPLE = ROOT / "examples" / "pneubend-example-backend"


@pytest.fixture(scope="module", autouse=True)
def example_installed():
    if "example" not in registered(BACKENDS_GROUP):
        installed = subprocess.run([sys.executable, "-m", "pip", "install", "--quiet",
                                    str(EXAMPLE)], capture_output=True, text=True)  # fmt: skip
        registered.cache_clear()
        if installed.returncode != 0 or "example" not in registered(BACKENDS_GROUP):
            pytest.fail(f"the example backend could not be installed (pip install {EXAMPLE}): {installed.stderr}")


def test_builtins_and_the_plug_in_are_one_registry():
    assert {"sim", "daq", "example"} <= set(registered(BACKENDS_GROUP))


@pytest.mark.parametrize("name", ["sim", "example"])
def test_conformance_check_passes_on_a_simulated_backend(name):
    config = load_config(PAPER_CONFIG, [f"backend={name}"])
    report = check_backend(make_backend(config), config.controller.dt_s, config.controller.inner.valve_neutral_v)
    assert report.passed, report.checks
    assert [c.name for c in report.checks] == [
        "contract", "reset", "vent hold", "response", "vent", "timing", "report", "close",
    ]  # fmt: skip
    assert report.timing["paced"] is False  # simulated time: many steps per tick of the wall clock


def test_plug_in_settings_are_validated_and_resolved_with_defaults():
    raw = yaml.safe_load(PAPER_CONFIG.read_text()) | {"backend": "example", "example": {"noise_deg": 0.0}}
    config = load_config(raw)
    settings = config.backend_settings()
    assert type(settings).__name__ == "ToySettings" and settings.noise_deg == 0.0
    dumped = config.model_dump(mode="json", by_alias=True)
    assert dumped["example"]["angle_gain_deg_per_kpa"] == 0.25  # the default, filled in the resolved config
    assert load_config(dumped) == config
    # Without a section of its own, the chosen plug-in's defaults are filled in as well.
    assert load_config(raw | {"example": {}}).backend_settings().noise_deg == 0.05


def test_bad_plug_in_setting_is_refused_at_its_line(tmp_path):
    text = PAPER_CONFIG.read_text() + "\nexample:\n  noise_deg: -1\n"
    config = tmp_path / "cfg.yaml"
    config.write_text(text)
    line = text.splitlines().index("  noise_deg: -1") + 1
    out = tmp_path / "out"
    done = pneubend("run", config, "--backend", "example", "--out", out)
    assert done.returncode == 2
    assert f"cfg.yaml:{line}: example.noise_deg" in done.stderr
    assert not out.exists()


def test_unknown_section_and_backend_are_refused(tmp_path):
    out = tmp_path / "out"
    unknown = pneubend("run", PAPER_CONFIG, "--set", "exampel.noise_deg=0", "--out", out)
    assert unknown.returncode == 2 and "exampel" in unknown.stderr
    missing = pneubend("run", PAPER_CONFIG, "--backend", "nosuch", "--out", out)
    assert missing.returncode == 2 and "--backend nosuch" in missing.stderr
    assert not out.exists()


def test_check_backend_command_gives_its_verdict_by_exit_code():
    passed = pneubend("check-backend", PAPER_CONFIG, "--backend", "example")
    assert passed.returncode == 0, passed.stderr
    assert passed.stdout.count("PASS") == 8
    # A vent that cannot reach its threshold in the time it is given fails the vent check, and the command.
    failed = pneubend("check-backend", PAPER_CONFIG, "--backend", "example", "--set", "example.vent_timeout_s=0.01")
    assert failed.returncode == 3
    fails = [line.split()[1] for line in failed.stdout.splitlines() if line.strip().startswith("FAIL")]
    assert fails == ["vent"]


def test_a_run_through_the_plug_in_is_pneubends_run(tmp_path):
    done = pneubend(
        "run", PAPER_CONFIG, "--backend", "example", "--method", "pid", "--out", tmp_path,
        "--set", "references.0={name: s, kind: sine, duration_s: 2, amplitude_deg: 10, offset_deg: 10}",
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    run_dir = only_dir(tmp_path)
    manifest = json.loads((run_dir / "manifest.json").read_text())
    assert manifest["backend"] == "example" and manifest["status"] == "completed"
    header = (run_dir / "log.csv").read_text().splitlines()[0].split(",")
    assert header[-1] == "angle_true_deg"
    assert yaml.safe_load((run_dir / "config.yaml").read_text())["example"]["vent_below_kpa"] == 2.0
