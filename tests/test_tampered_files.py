"""A saved directory's manifest is read through one model of the fields every manifest has: a field of the
wrong type (a revision that is a number, a status that is a list) is bad input naming the file and the field,
never a traceback, and nothing is written."""

import json
import shutil

import pytest
from typer.testing import CliRunner

from pneubend_cli.cli import app

from conftest import only_dir, pneubend

MINI_CONFIG = """\
seed: 3
references:
  - {name: s2, kind: sine, duration_s: 2.0, frequency_hz: 0.5}
"""


@pytest.fixture(scope="module")
def compare_dir(tmp_path_factory):
    parent = tmp_path_factory.mktemp("compare")
    config = parent / "mini.yaml"
    config.write_text(MINI_CONFIG)
    done = pneubend("compare", config, "-m", "pid", "-m", "two_dof", "--out", parent / "out")
    assert done.returncode == 0, done.stderr
    return only_dir(parent / "out")


@pytest.mark.parametrize("field", ["git_revision", "git_dirty", "version", "status", "kind", "started_at"])
@pytest.mark.parametrize("value", [7, ["x"], {"a": 1}, 1e300])
def test_a_tampered_manifest_field_is_bad_input_naming_file_and_field(compare_dir, tmp_path, field, value):
    directory = tmp_path / "tampered"
    shutil.copytree(compare_dir, directory)
    (directory / "report.html").unlink()
    manifest = json.loads((directory / "manifest.json").read_text())
    manifest[field] = value
    (directory / "manifest.json").write_text(json.dumps(manifest))
    for command in (["report", str(directory)], ["plot", str(directory / "s2_pid")]):
        if command[0] == "plot":
            run_manifest = json.loads((directory / "s2_pid" / "manifest.json").read_text())
            (directory / "s2_pid" / "manifest.json").write_text(json.dumps({**run_manifest, field: value}))
        done = CliRunner().invoke(app, command)
        assert done.exit_code == 2, (command, done.output, done.exception)
        assert f"manifest.json: {field}" in done.stderr
    assert not (directory / "report.html").exists()
