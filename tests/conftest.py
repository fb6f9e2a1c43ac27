import subprocess
import sys
from pathlib import Path

import pytest

from pneubend_cli.config.loading import load_config

ROOT = Path(__file__).resolve().parents[1]
PAPER_CONFIG = ROOT / "configs" / "paper.yaml"


@pytest.fixture(scope="session")
def paper_config():
    return load_config(PAPER_CONFIG)


def pneubend(*args, cwd=ROOT):
    """The command line as a user runs it: a real process."""
    return subprocess.run(
        [sys.executable, "-m", "pneubend_cli", *map(str, args)], cwd=cwd, capture_output=True, text=True, timeout=300
    )


def only_dir(parent):
    (child,) = [p for p in parent.iterdir() if p.is_dir()]
    return child
