from pathlib import Path

import pytest

from pneubend_cli.config.loading import load_config

ROOT = Path(__file__).resolve().parents[1]
PAPER_CONFIG = ROOT / "configs" / "paper.yaml"


@pytest.fixture(scope="session")
def paper_config():
    return load_config(PAPER_CONFIG)
