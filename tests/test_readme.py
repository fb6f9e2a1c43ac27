"""The README's set-up commands are the ones CI runs, so that "works on a fresh machine" stays true."""

import re

from conftest import ROOT

README = (ROOT / "README.md").read_text()
CI = (ROOT / ".ci" / "run").read_text()


def sh_blocks(text: str) -> list[str]:
    return re.findall(r"^```sh\n(.*?)^```", text, flags=re.MULTILINE | re.DOTALL)


def test_the_readme_is_short():
    assert len(README.splitlines()) <= 150


def test_the_quick_start_installs_and_tests_as_ci_does():
    """The install (venv, pip) and the test command of the quick start are lines of .ci/run, in that order."""
    install, tests = sh_blocks(README)[:2]
    venv, pip, _compare = (step.strip() for step in install.strip().split("&&"))
    ci_lines = [line.strip() for line in CI.splitlines()]
    test_line = next(index for index, line in enumerate(ci_lines) if line.endswith(tests.strip()))
    assert venv in ci_lines and pip in ci_lines
    assert ci_lines.index(venv) < ci_lines.index(pip) < test_line
