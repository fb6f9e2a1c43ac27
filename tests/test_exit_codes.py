"""One exit-code table: every ending's code comes from it, no other module spells a code, and the docs print it."""

import re
import signal
from pathlib import Path

import pytest

from pneubend_cli.core.endings import EXIT_CODES, EXIT_TABLE, ending_of, exit_code_table
from pneubend_cli.core.errors import Diverged, Divergence, InputError, RigFault, VentUnconfirmed
from pneubend_cli.core.stop_signals import Terminated

from conftest import ROOT


def _vent_unconfirmed_after_a_fault() -> VentUnconfirmed:
    try:
        try:
            raise RigFault("interlock", "door open")
        except RigFault:
            raise VentUnconfirmed("board_not_answering", "no answer", float("nan")) from None
    except VentUnconfirmed as exc:
        return exc


@pytest.mark.parametrize(
    ("exc", "code", "status"),
    [
        (None, 0, "completed"),
        (ValueError("bug"), 1, "failed"),
        (InputError("x"), 2, "bad_input"),
        (RigFault("interlock", "x"), 3, "fault"),
        (Diverged(Divergence(3, 0.01, "angle_deg"), float("inf"), 1e4), 4, "diverged"),
        (_vent_unconfirmed_after_a_fault(), 5, "fault"),
        (KeyboardInterrupt(), 130, "interrupted"),
        (Terminated(signal.SIGTERM), 143, "terminated"),
        (Terminated(signal.SIGHUP), 129, "terminated"),
    ],
)
def test_every_ending_exits_with_its_row_of_the_table(exc, code, status):
    ending = ending_of(exc)
    assert (ending.exit_code, ending.status) == (code, status)
    assert any(row.code == code and row.status == status for row in EXIT_TABLE)


def test_the_table_gives_each_code_once_and_each_status_its_first_code():
    codes = [row.code for row in EXIT_TABLE]
    assert len(set(codes)) == len(codes)
    assert EXIT_CODES == {"completed": 0, "failed": 1, "bad_input": 2, "fault": 3, "diverged": 4,
                          "interrupted": 130, "terminated": 143}  # fmt: skip


def test_no_module_but_the_table_spells_an_exit_code():
    spelled = re.compile(r"(?:sys\.exit|_exit|typer\.Exit|Ending)\(\s*[\"a-z_]*,?\s*(?:1|2|3|4|5|129|130|143)\b")
    found = [
        f"{path.relative_to(ROOT)}: {line.strip()}"
        for path in (ROOT / "pneubend_cli").rglob("*.py")
        for line in path.read_text().splitlines()
        if spelled.search(line)
    ]
    assert found == []


def test_the_docs_print_the_table_where_they_list_exit_codes():
    table = exit_code_table()
    assert table.splitlines()[2:] == [f"| {row.code} | `{row.status}` | {row.when} |" for row in EXIT_TABLE]
    for page in ("outputs.md", "rig-safety.md"):
        text = Path(ROOT / "docs" / page).read_text()
        assert "<!-- generated: exit codes -->" in text and "| 130 |" not in text
