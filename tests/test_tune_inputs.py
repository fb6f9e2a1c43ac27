"""tune leaves nothing behind on bad input (no directory, no journal or SQLite file), refuses to resume a study
with another search space or objective naming what differs, and gives every study at least its first trial."""

import json

import pandas as pd
import pytest
from typer.testing import CliRunner

from pneubend_cli.cli import app

from conftest import pneubend

MINI_CONFIG = """\
seed: 3
references:
  - {name: s2, kind: sine, duration_s: 2.0, frequency_hz: 0.5}
  - {name: s3, kind: sine, duration_s: 2.0, frequency_hz: 0.25}
"""


@pytest.fixture
def mini(tmp_path):
    path = tmp_path / "mini.yaml"
    path.write_text(MINI_CONFIG)
    return path


def _tune(mini, tmp_path, storage, *options):
    args = ["tune", str(mini), "-m", "pid", "--trials", "2", "--train", "s2", "--test", "s3", "--storage", storage]
    return [*args, "--out", str(tmp_path / "out"), *options]


@pytest.mark.parametrize(
    ("options", "where"),
    [
        (["--study", "bad/name"], "--study"),
        (["--study", "st", "--train", "nosuch"], "nosuch"),
        (["--study", "st", "--set=tune.search_space.pid=[{path: controller.outer.nosuch, low: 1, high: 2}]"],
         "tune.search_space.pid"),
        (["--study", "st", "--set=tune.search_space.pid=[{path: controller.outer.kp_kpa_per_deg, low: -1, high: 2}]"],
         "tune.search_space.pid"),
    ],
)  # fmt: skip
@pytest.mark.parametrize("kind", ["journal", "sqlite"])
def test_bad_input_leaves_no_storage_file_nor_directory(mini, tmp_path, options, where, kind):
    storage = tmp_path / f"study.{kind}"
    url = f"journal:{storage}" if kind == "journal" else f"sqlite:///{storage}"
    done = CliRunner().invoke(app, _tune(mini, tmp_path, url, *options))
    assert done.exit_code == 2 and where in done.stderr, done.output
    assert not storage.exists() and not (tmp_path / "out").exists()


def test_a_resume_with_another_space_or_objective_is_refused_naming_it(mini, tmp_path):
    url = f"journal:{tmp_path / 'study.log'}"
    first = pneubend(*_tune(mini, tmp_path, url, "--study", "st"))
    assert first.returncode == 0, first.stderr
    kept = (tmp_path / "study.log").read_bytes()
    objective = pneubend(*_tune(mini, tmp_path, url, "--study", "st", "--set", "tune.objective=var"))
    assert objective.returncode == 2 and "st.pid" in objective.stderr and "objective" in objective.stderr
    assert "'objective': 'var'" in objective.stderr and "penalties" not in objective.stderr
    space = "--set=tune.search_space.pid=[{path: controller.outer.kp_kpa_per_deg, low: 0.01, high: 1, log: true}]"
    spaced = pneubend(*_tune(mini, tmp_path, url, "--study", "st", space))
    assert spaced.returncode == 2 and "search space" in spaced.stderr and "Traceback" not in spaced.stderr
    assert (tmp_path / "study.log").read_bytes() == kept  # nothing told to the study by the refused resumes
    again = pneubend(*_tune(mini, tmp_path, url, "--study", "st"))
    assert again.returncode == 0, again.stderr
    studies = pd.read_csv(tmp_path / "out" / "tune_st" / "studies.csv")
    assert studies["trials"].tolist() == [2]
    manifest = json.loads((tmp_path / "out" / "tune_st" / "manifest.json").read_text())
    assert manifest["status"] == "completed"


def test_a_budget_shorter_than_a_trial_still_runs_the_first_trial(mini, tmp_path):
    done = pneubend("tune", mini, "-m", "pid", "--budget-s", "1e-6", "--train", "s2", "--test", "s3",
                    "--study", "short", "--out", tmp_path / "out")  # fmt: skip
    assert done.returncode == 0, done.stderr
    studies = pd.read_csv(tmp_path / "out" / "tune_short" / "studies.csv")
    assert studies["trials"].iloc[0] >= 1 and studies["completed"].iloc[0] == studies["trials"].iloc[0]
