"""SIGINT, SIGTERM and SIGHUP: each ends a command as Ctrl-C does, taken only at safe points.

numba does not survive an exception raised by a signal handler inside a loop (the process segfaults), so
while a loop runs (`StopFlag`) a signal only sets a flag, and the loop raises it between chunks. Outside
loops SIGTERM and SIGHUP raise `Terminated` (`raise_on_termination`), as SIGINT raises KeyboardInterrupt;
neither is an `Exception`. Once a command's ending is recorded it is final: in the command line
(`exit_on_late_signals`) a later stop signal exits at once with that ending's code and a one-line note.
"""

import os
import signal
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from types import TracebackType

STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)


class Terminated(BaseException):
    """The process was asked to stop by SIGTERM or SIGHUP."""

    def __init__(self, signum: int):
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


def raise_on_termination() -> None:
    """From now on SIGTERM and SIGHUP raise `Terminated` (main thread only)."""
    if threading.current_thread() is threading.main_thread():
        for signum in (signal.SIGTERM, signal.SIGHUP):
            signal.signal(signum, _raise_terminated)


_late_signals_exit = [False]


def exit_on_late_signals() -> None:
    """(The command line, which owns the process.) Arm `ending_recorded`: a library caller's handlers are
    never replaced."""
    _late_signals_exit[0] = True


def ending_recorded(exit_code: int, ending: str) -> None:
    """The command's ending (`ending`, with its manifest) is recorded: a stop signal from now on exits with
    `exit_code` (if `exit_on_late_signals` armed it; main thread only)."""
    if not _late_signals_exit[0] or threading.current_thread() is not threading.main_thread():
        return

    def exit_now(signum: int, _frame: object) -> None:
        note = f"{signal.Signals(signum).name} after the ending was recorded ({ending}); exit {exit_code}\n"
        os.write(2, note.encode())
        os._exit(exit_code)

    for signum in STOP_SIGNALS:
        signal.signal(signum, exit_now)


@contextmanager
def signals_held() -> Iterator[None]:
    """(Main thread.) A stop signal inside the block is only noted, and delivered again to the handlers before
    the block when it ends: the block (the manifest's write, a report page) is never cut half-way. Handlers, not
    a signal mask: a signal sent to the process reaches whichever of its threads does not block it."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    noted: list[int] = []

    def note(signum: int, _frame: object) -> None:
        noted.append(signum)

    previous = {signum: signal.signal(signum, note) for signum in STOP_SIGNALS}
    try:
        yield
    finally:
        for signum, handler in previous.items():
            if signal.getsignal(signum) is note:  # one set inside the block (the ending's exit) is kept
                signal.signal(signum, handler)
        if noted:
            signal.raise_signal(noted[0])


class StopFlag:
    """Context: while inside, a stop signal only records itself; `check` raises it at a safe point.

    The first signal received is the one raised.
    """

    def __init__(self) -> None:
        self.signum: int | None = None
        self._previous: dict[int, object] = {}

    @property
    def requested(self) -> bool:
        return self.signum is not None

    def __enter__(self) -> "StopFlag":
        if threading.current_thread() is threading.main_thread():
            self._previous = {s: signal.signal(s, self._note) for s in STOP_SIGNALS}
        return self

    def __exit__(self, kind: type | None, value: BaseException | None, traceback: TracebackType | None) -> None:
        for signum, handler in self._previous.items():
            signal.signal(signum, handler)
        self._previous = {}
        if kind is None:
            self.check()  # a signal that arrived after the last check is not lost when the guarded work ends

    def check(self) -> None:
        """Raise KeyboardInterrupt or Terminated here if a stop signal arrived since the loop began."""
        if self.signum is not None:
            signum, self.signum = self.signum, None  # raised once: the signal is then the exception's to carry
            if signum == signal.SIGINT:
                raise KeyboardInterrupt
            raise Terminated(signum)

    def _note(self, signum: int, _frame: object) -> None:
        if self.signum is None:
            self.signum = signum


def _raise_terminated(signum: int, _frame: object) -> None:
    raise Terminated(signum)
