"""Start-up: the command line answers help and input errors without loading the heavy libraries.

What is loaded is checked, not how long it takes (timings: benchmarks/bench_startup.py).
Each check runs in a fresh interpreter, as a user's command does.
"""

import json
import subprocess
import sys

import pytest

from conftest import ROOT

# numba alone takes 0.3-0.5 s to import; the others are what figures, logs (pyarrow) and fits need.
# (numpy, about 0.1 s, is not loaded today either, but validation may come to need it.)
HEAVY = ("numba", "pandas", "matplotlib", "scipy", "pyarrow")


def _heavy_loaded_after(code: str) -> list[str]:
    probe = f"import json, sys\n{code}\nprint(json.dumps([m for m in {HEAVY!r} if m in sys.modules]))"
    done = subprocess.run([sys.executable, "-c", probe], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout.splitlines()[-1])


def test_importing_the_command_line_loads_no_heavy_library():
    assert _heavy_loaded_after("import pneubend_cli.cli") == []


@pytest.mark.parametrize("args", [["--help"], ["run", "--help"], ["plot", "--help"], ["emulate-rig", "--help"]])
def test_help_loads_no_heavy_library(args):
    code = f"""
from typer.testing import CliRunner
from pneubend_cli.cli import app
result = CliRunner().invoke(app, {args!r})
assert result.exit_code == 0, result.output
"""
    assert _heavy_loaded_after(code) == []


@pytest.mark.parametrize("command", ["run", "compare", "identify"])
def test_a_config_error_is_reported_before_any_heavy_library_loads(tmp_path, command):
    config = tmp_path / "bad.yaml"
    config.write_text("seed: 1\ncontroller:\n  no_such_key: 3\n")
    code = f"""
from typer.testing import CliRunner
from pneubend_cli.cli import app
result = CliRunner().invoke(app, [{command!r}, {str(config)!r}, "--out", {str(tmp_path)!r}])
assert result.exit_code == 2 and "controller.no_such_key" in result.output, result.output
"""
    assert _heavy_loaded_after(code) == []


def test_the_light_kind_names_match_the_figures():
    from pneubend_cli.plots.kinds import TRACE_KINDS
    from pneubend_cli.plots.names import IDENTIFY_RUN_KINDS, TRACE_KIND_NAMES, TRACKING_RUN_KINDS

    assert tuple(TRACE_KINDS) == TRACE_KIND_NAMES
    assert set(TRACKING_RUN_KINDS) <= set(TRACE_KIND_NAMES)
    assert not set(IDENTIFY_RUN_KINDS) - set(TRACE_KIND_NAMES) - {"hysteresis", "deadzones", "fit"}


def test_a_compare_or_sweep_and_its_page_load_no_statistics_nor_fitting_and_the_report_alone_no_figures():
    probe = """
import json, sys
import pneubend_cli.report
drawing = "matplotlib" in sys.modules
import pneubend_cli.experiment.compare, pneubend_cli.experiment.sweep, pneubend_cli.report.compare
import pneubend_cli.report.sweep
print(json.dumps([drawing, [m for m in ("scipy.stats", "scipy.optimize", "scipy.linalg") if m in sys.modules]]))
"""
    done = subprocess.run([sys.executable, "-c", probe], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert json.loads(done.stdout.splitlines()[-1]) == [False, []]
