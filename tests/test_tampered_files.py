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


@pytest.fixture(scope="module")
def study_dirs(tmp_path_factory):
    """A tune, a robust and a sweep directory of the smallest budgets."""
    parent = tmp_path_factory.mktemp("studies")
    config = parent / "mini.yaml"
    config.write_text(MINI_CONFIG + "  - {name: s3, kind: sine, duration_s: 2.0, frequency_hz: 0.25}\n")
    commands = {
        "tune": ["tune", config, "-m", "pid", "--trials", "2", "--train", "s2", "--test", "s3"],
        "robust": ["robust", config, "-m", "pid", "-n", "2", "--jobs", "1"],
        "sweep": ["sweep", config, "-m", "pid", "--set", "seed=1,2", "--jobs", "1"],
    }
    made = {}
    for kind, command in commands.items():
        done = pneubend(*command, "--out", parent / kind)
        assert done.returncode == 0, done.stderr
        made[kind] = only_dir(parent / kind)
    return made


@pytest.mark.parametrize(
    ("kind", "field"),
    [("tune", "budget"), ("tune", "train"), ("tune", "ranked_on"), ("tune", "summary_lines"),
     ("robust", "variations"), ("robust", "references"), ("sweep", "axes")],
)  # fmt: skip
@pytest.mark.parametrize("value", [7, [1, 2], "$\\frac{1}{0}$"])
def test_a_study_manifest_field_of_the_wrong_shape_is_bad_input(study_dirs, tmp_path, kind, field, value):
    directory = tmp_path / kind
    shutil.copytree(study_dirs[kind], directory)
    for page in directory.glob("report*"):
        page.unlink()
    manifest = json.loads((directory / "manifest.json").read_text())
    if field == "summary_lines" and isinstance(value, list):
        value = [1, 2]
    manifest[field] = value
    (directory / "manifest.json").write_text(json.dumps(manifest))
    done = CliRunner().invoke(app, ["report", str(directory)])
    assert done.exit_code == 2, (done.output, done.exception)
    assert f"manifest.json: {field}" in done.stderr
    assert not list(directory.glob("report*"))
