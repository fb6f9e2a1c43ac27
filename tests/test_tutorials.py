"""The tutorials of the documentation, executed: every command of every `console` block, output checked.

The pages of docs/tutorials/ are one workflow, run in order in one fresh directory
outside the repository, as a user would type them (bash, the package's `pneubend` on
the PATH). In a `console` block a line `$ COMMAND` is a command (a line ending in `\\`
continues it) and the lines after it are what it must print, stdout and stderr together:
`...` stands for any text (a line `...` for any lines), a table's rule lines (box
drawing, or Markdown's `|---|`) are ignored, runs of spaces are one, and every number
must be within 5 % (or 0.05) of the one shown, since the last digits of a closed-loop
figure may differ between CPUs.
"""

import math
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from conftest import ROOT

TUTORIALS = ROOT / "docs" / "tutorials"
PAGES = ["identify", "compare", "tune", "robust", "report"]  # the workflow's order: each uses what the last wrote
NUMBER = r"-?\d+(?:\.\d+)?(?:e[-+]?\d+)?"
RULE_LINE = re.compile(r"^[\s|━─┏┓┗┛┡┩┳┻╇╈┃│└┘┌┐├┤┬┴┼╭╮╰╯=-]*$")


def test_every_tutorial_page_is_executed():
    pages = {path.stem for path in TUTORIALS.glob("*.md")}
    assert pages - {"index", "rig"} == set(PAGES)


@pytest.fixture(scope="module")
def workdir(tmp_path_factory):
    directory = tmp_path_factory.mktemp("tutorial")
    assert ROOT not in directory.resolve().parents
    return directory


@pytest.mark.parametrize("page", PAGES)
def test_tutorial(page, workdir):
    steps = console_steps((TUTORIALS / f"{page}.md").read_text())
    assert steps, f"{page}.md has no console block"
    env = {**os.environ, "PATH": f"{Path(sys.executable).parent}{os.pathsep}{os.environ['PATH']}", "COLUMNS": "100"}
    for command, expected in steps:
        done = subprocess.run(
            ["bash", "-c", command], cwd=workdir, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
            text=True, timeout=1200,
        )  # fmt: skip
        assert done.returncode == 0, f"{page}.md: $ {command}\n{done.stdout}"
        problem = mismatch(expected, done.stdout)
        assert problem is None, f"{page}.md: $ {command}: {problem}\n--- printed:\n{done.stdout}"


def console_steps(markdown: str) -> list[tuple[str, str]]:
    """(command, expected output) of every `$ ` line of the page's console blocks, in order."""
    steps: list[tuple[str, list[str]]] = []
    for block in re.findall(r"^```console\n(.*?)^```", markdown, flags=re.MULTILINE | re.DOTALL):
        continued = False
        for line in block.splitlines():
            if continued:
                steps[-1] = (steps[-1][0] + "\n" + line, steps[-1][1])
            elif line.startswith("$ "):
                steps.append((line[2:], []))
            elif steps:
                steps[-1][1].append(line)
            continued = (line.startswith("$ ") or continued) and line.endswith("\\")
    return [(command, "\n".join(lines)) for command, lines in steps]


def mismatch(expected: str, printed: str) -> str | None:
    """Why `printed` is not what `expected` shows (see the module), or None if it is: the page's lines must be
    printed in order and one after another, except where a line `...` stands for any lines."""
    want, got = _normalised(expected).splitlines(), _normalised(printed).splitlines()
    position, skipping = 0, True
    for line in want:
        if line == "...":
            skipping = True
            continue
        while position < len(got) and (problem := _line_mismatch(line, got[position])):
            if not skipping:
                return f"the page shows {line!r}, printed {got[position]!r}: {problem}"
            position += 1
        if position == len(got):
            return f"no line printed matches the page's {line!r}"
        position, skipping = position + 1, False
    return None


def _line_mismatch(expected: str, printed: str) -> str | None:
    parts = re.split(rf"(\.\.\.|{NUMBER})", expected)
    pattern = "".join(
        re.escape(part) if index % 2 == 0 else ".*" if part == "..." else f"({NUMBER})"
        for index, part in enumerate(parts)
    )
    found = re.fullmatch(pattern, printed)
    if found is None:
        return "text differs"
    shown = [float(part) for index, part in enumerate(parts) if index % 2 and part != "..."]
    for value, text in zip(shown, found.groups()):
        if not math.isclose(value, float(text), rel_tol=0.05, abs_tol=0.05):
            return f"{text} where the page shows {value:g}"
    return None


def _normalised(text: str) -> str:
    lines = [" ".join(line.split()) for line in text.splitlines()]
    return "\n".join(line for line in lines if line and not RULE_LINE.match(line))
