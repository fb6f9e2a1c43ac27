"""Errors a user meets, each printed without a traceback with its exit code (core/endings.py).

InputError: bad input in a config, CSV or option (2). RigFault: the rig's safety logic stopped a run (3).
VentUnconfirmed: the vent could not be confirmed; check the rig by hand (5). Diverged: the loop left
physics (4).
"""

import math
from typing import Any, NamedTuple


class InputError(Exception):
    """Bad input: a config, a CSV or an option. The message names the file, field or line.

    Control characters that the input itself brought (an ESC in a key, a NUL) are shown escaped
    (`\\x1b`), so that an error can never recolour or forge the terminal's lines; its own line
    breaks stay."""

    def __init__(self, message: str):
        super().__init__("\n".join(printable(line) for line in str(message).split("\n")))


def printable(text: str) -> str:
    """`text` with every character that is not printable (control characters, a line break) escaped."""
    if text.isprintable():
        return text
    return "".join(c if c.isprintable() else c.encode("unicode_escape").decode("ascii") for c in text)


class RigFault(Exception):
    """A run stopped by the rig's safety logic; `kind` names the cause for the manifest."""

    def __init__(self, kind: str, message: str):
        super().__init__(message)
        self.kind = kind


class VentUnconfirmed(RigFault):
    """Whatever ended the work, the vent after it was not confirmed: the rig may be left pressurised.

    `reason` names the cause for the manifest (`board_not_answering`, `pressure_not_trusted`,
    `pressure_above_threshold`, `valve_not_at_vent`); `pressure_kpa` is the last pressure
    read (NaN if none could be). The exception it interrupted is its `__context__`.
    """

    def __init__(self, reason: str, note: str, pressure_kpa: float):
        super().__init__("vent_unconfirmed", f"venting not confirmed ({reason}): {note}")
        self.reason, self.note, self.pressure_kpa = reason, note, pressure_kpa


class Divergence(NamedTuple):
    """Where a loop left physics: the tick (and time) of the first bad value in its log, and that value's column."""

    tick: int
    time_s: float
    quantity: str


class Diverged(Exception):
    """The loop left physics `where`: its quantity read `value` (not finite, or past +-`bound`)."""

    def __init__(self, where: Divergence, value: float, bound: float):
        what = "is not finite" if not math.isfinite(value) else f"exceeds +-{bound:g}"
        super().__init__(f"at tick {where.tick} (t = {where.time_s:.3f} s) {where.quantity} = {value!r} {what}")
        self.where, self.value, self.bound = where, value, bound

    tick = property(lambda self: self.where.tick, doc="The tick of the first bad value.")
    time_s = property(lambda self: self.where.time_s, doc="Its time, in s.")
    quantity = property(lambda self: self.where.quantity, doc="Its log column.")

    def details(self) -> dict:
        finite = math.isfinite(self.value)
        return {**self.where._asdict(), "value": self.value if finite else repr(self.value), "bound": self.bound}


def only_with(needed: str, present: bool, options: dict[str, Any]) -> None:
    """Refuse `options` (flag -> value, None when not given) that mean something only with `needed`, when
    `needed` is absent: an InputError naming them, never an option silently ignored."""
    given = [flag for flag, value in options.items() if value is not None]
    if given and not present:
        raise InputError(f"{', '.join(given)}: only with {needed}; give {needed} or drop {' and '.join(given)}")


def a_or_an(noun: str) -> str:
    """`noun` with its indefinite article, for messages: "an identify directory", "a --params file"."""
    return f"{'an' if noun[:1].lower() in 'aeio' else 'a'} {noun}"


def file_noun(what: str) -> str:
    """What a file holds, as a noun ending in "file" once: "config file", "--params file" (not "file file")."""
    return what if what.endswith("file") else f"{what} file"
