"""Ctrl-C during a loop, taken only at safe points.

Python raises KeyboardInterrupt at whatever bytecode runs when SIGINT arrives. Inside
the loop that can be the Python-level constructor numba calls while boxing a result
tuple, and numba does not survive an exception there (the process segfaults). So while
a loop runs, SIGINT only sets a flag, and the loop raises KeyboardInterrupt itself
between chunks, after the finished rows are written.
"""

import signal
import threading
from types import TracebackType


class InterruptFlag:
    def __init__(self) -> None:
        self.requested = False
        self._previous = None

    def __enter__(self) -> "InterruptFlag":
        if threading.current_thread() is threading.main_thread():
            self._previous = signal.signal(signal.SIGINT, self._note)
        return self

    def __exit__(self, kind: type | None, value: BaseException | None, traceback: TracebackType | None) -> None:
        if self._previous is not None:
            signal.signal(signal.SIGINT, self._previous)
            self._previous = None

    def check(self) -> None:
        """Raise KeyboardInterrupt here if Ctrl-C was pressed since the loop began."""
        if self.requested:
            raise KeyboardInterrupt

    def _note(self, _signum: int, _frame: object) -> None:
        self.requested = True
