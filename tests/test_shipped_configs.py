"""The shipped configs and references by name from any directory, `pneubend init`, and the wheel that carries them."""

import filecmp
import os
import subprocess
import sys
import zipfile

import numpy as np
import pandas as pd
import pytest

from pneubend_cli.api.configs import loaded_config
from pneubend_cli.config.loading import load_config
from pneubend_cli.config.shipped import config_file, shipped_config_names
from pneubend_cli.core.errors import InputError

from conftest import ROOT, only_dir, pneubend

STARTER_FILES = [
    "configs/paper.yaml",
    "configs/rig_example.yaml",
    "trajectories/long_120s.csv",
    "trajectories/short_30s.csv",
    "trajectories/shipped.yaml",
]


@pytest.fixture
def elsewhere(tmp_path):
    """A working directory outside the repository, with no configs/ in it."""
    directory = tmp_path / "elsewhere"
    directory.mkdir()
    assert ROOT not in directory.resolve().parents
    return directory


def test_compare_outside_the_repository_runs_the_shipped_paper_config(elsewhere, tmp_path):
    out = tmp_path / "out"
    done = pneubend("compare", "-t", "short_30s", "-m", "pid", "-m", "two_dof", "--out", out, cwd=elsewhere)
    assert done.returncode == 0, done.stderr
    compare_dir = only_dir(out)
    summary = pd.read_csv(compare_dir / "summary.csv").set_index("method")
    shipped = pd.read_csv(ROOT / "trajectories" / "short_30s.csv")
    for method in ("pid", "two_dof"):
        log = pd.read_csv(compare_dir / f"short_30s_{method}" / "log.csv")
        np.testing.assert_allclose(log["ref_deg"], shipped["angle_deg"], atol=5e-7)  # the CSV's 6 decimals
        rmse = float(np.sqrt(np.mean(log["err_deg"].to_numpy() ** 2)))
        assert summary.loc[method, "rmse_deg"] == pytest.approx(rmse, rel=1e-9)
    assert 0.5 < summary.loc["two_dof", "rmse_deg"] < summary.loc["pid", "rmse_deg"] < 5.0  # the paper's order
    assert not any(elsewhere.iterdir())


def test_a_config_name_reads_the_shipped_file_and_a_local_file_of_that_name_wins(elsewhere, monkeypatch):
    assert shipped_config_names() == ["paper", "rig_example"]
    monkeypatch.chdir(elsewhere)
    by_name = loaded_config("paper")
    assert by_name.config == load_config(ROOT / "configs" / "paper.yaml")
    assert by_name.base_dir == (ROOT / "configs").resolve()
    paper_text = (ROOT / "configs" / "paper.yaml").read_text()
    (elsewhere / "paper").write_text(paper_text.replace("\nseed: 0 ", "\nseed: 7 "))
    assert config_file("paper") == elsewhere.joinpath("paper").relative_to(elsewhere)
    assert loaded_config("paper").config.seed == 7


def test_an_unknown_config_name_is_refused_naming_it_and_nothing_is_written(elsewhere, tmp_path):
    out = tmp_path / "out"
    done = pneubend("run", "papr", "--out", out, cwd=elsewhere)
    assert done.returncode == 2
    assert "papr" in done.stderr and "rig_example" in done.stderr
    assert not out.exists()
    with pytest.raises(InputError, match="papr"):
        config_file("papr")


def test_init_writes_an_editable_copy_whose_config_names_the_copied_references(elsewhere):
    done = pneubend("init", "project", cwd=elsewhere)
    assert done.returncode == 0, done.stderr
    project = elsewhere / "project"
    written = sorted(str(p.relative_to(project)) for p in project.rglob("*") if p.is_file())
    assert written == sorted(STARTER_FILES)
    for name in STARTER_FILES:
        assert not (project / name).is_symlink()
        assert filecmp.cmp(project / name, ROOT / name, shallow=False)
    loaded = loaded_config(project / "configs" / "paper.yaml")
    csv_paths = [loaded.base_dir / r.path for r in loaded.config.references]
    assert [p.resolve() for p in csv_paths] == [
        (project / "trajectories" / f"{name}.csv").resolve() for name in ("short_30s", "long_120s")
    ]


def test_init_replaces_nothing_and_writes_nothing_when_one_file_exists(elsewhere):
    project = elsewhere / "project"
    (project / "trajectories").mkdir(parents=True)
    (project / "trajectories" / "short_30s.csv").write_text("mine\n")
    done = pneubend("init", project, cwd=elsewhere)
    assert done.returncode == 2
    assert "short_30s.csv" in done.stderr
    assert [p.name for p in project.rglob("*") if p.is_file()] == ["short_30s.csv"]
    assert (project / "trajectories" / "short_30s.csv").read_text() == "mine\n"


def test_init_into_a_path_through_a_file_is_refused_naming_it(elsewhere):
    (elsewhere / "a_file").write_text("")
    done = pneubend("init", elsewhere / "a_file" / "project", cwd=elsewhere)
    assert done.returncode == 2
    assert "a_file" in done.stderr
    assert sorted(p.name for p in elsewhere.iterdir()) == ["a_file"]


def test_the_wheel_carries_the_shipped_files_and_finds_them_by_name(tmp_path, elsewhere):
    """A wheel built from the repository (as pip builds it) holds copies of configs/ and trajectories/ in the
    package, and the package imported from it reads `paper` and its references from there."""
    build = subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", "-w", tmp_path / "wheel", ROOT],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert build.returncode == 0, build.stderr
    (wheel,) = (tmp_path / "wheel").glob("pneubend-*.whl")
    unpacked = tmp_path / "unpacked"
    with zipfile.ZipFile(wheel) as archive:
        archive.extractall(unpacked)
    for name in STARTER_FILES:
        assert filecmp.cmp(unpacked / "pneubend_cli" / "shipped" / name, ROOT / name, shallow=False)
    probe = (
        "from pneubend_cli.api.configs import loaded_config\n"
        "loaded = loaded_config('paper')\n"
        "print(*[(loaded.base_dir / r.path).resolve() for r in loaded.config.references], sep='\\n')\n"
    )
    env = {**os.environ, "PYTHONPATH": str(unpacked)}
    done = subprocess.run(
        [sys.executable, "-c", probe], cwd=elsewhere, env=env, capture_output=True, text=True, timeout=120
    )
    assert done.returncode == 0, done.stderr
    shipped = (unpacked / "pneubend_cli" / "shipped" / "trajectories").resolve()
    assert done.stdout.split() == [str(shipped / "short_30s.csv"), str(shipped / "long_120s.csv")]
