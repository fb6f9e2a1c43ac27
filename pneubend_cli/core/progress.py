"""A progress bar on stderr that appears only once work has run longer than about a second.

The bar is redrawn from `advance`, never from a background thread: a real-time loop must not share the
interpreter lock with a renderer that can hold it for milliseconds just as a tick is due.
"""

import time
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, TextColumn, TimeRemainingColumn
from rich.progress import Progress as Bars

if TYPE_CHECKING:
    from optuna.trial import FrozenTrial

    from pneubend_cli.backends.base import Backend
    from pneubend_cli.config.controller import Method

REFRESH_S = 0.1


class LazyProgress:
    """Counts units of work (ticks); shows a bar if the work is still going after `delay_s`.

    A `total` of None shows a count without an end (a fit's evaluations).
    """

    def __init__(self, description: str, total: int | None, delay_s: float = 1.0, enabled: bool = True):
        self.description = description
        self.total = total
        self.delay_s = delay_s
        self.enabled = enabled
        self.completed = 0
        self._start = time.perf_counter()
        self._progress: Bars | None = None
        self._task = None
        self._drawn_at = 0.0

    def advance(self, amount: int, description: str | None = None) -> None:
        self.completed += amount
        if description:
            self.description = description
        if self._progress is None:
            if not self.enabled or time.perf_counter() - self._start < self.delay_s:
                return
            self._progress = Bars(
                TextColumn("{task.description}"),
                BarColumn(),
                MofNCompleteColumn(),
                TimeRemainingColumn(),
                console=Console(stderr=True),
                transient=True,
                auto_refresh=False,
            )
            self._progress.start()
            self._task = self._progress.add_task(self.description, total=self.total)
        # `total` may be raised once the work is better known (identify's reversal curves, say).
        self._progress.update(self._task, total=self.total, completed=self.completed, description=self.description)
        now = time.perf_counter()
        if now - self._drawn_at >= REFRESH_S:
            self._progress.refresh()
            self._drawn_at = now

    def close(self) -> None:
        if self._progress is not None:
            self._progress.stop()
            self._progress = None

    def __enter__(self) -> "LazyProgress":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


class Progress:
    """What long work tells whoever started it: a bar per stretch of work, the directory it writes, notes.

    This one draws the bars (`LazyProgress`) if `bars` and keeps the rest to itself; the command line's
    (`cli.app.CommandProgress`) prints the notes and keeps where the work went, to report its ending.
    """

    def __init__(self, bars: bool = False):
        self.bars = bars

    def bar(self, description: str, total: int | None) -> LazyProgress:
        """A bar for `total` units of work (None: a count without an end)."""
        return LazyProgress(description, total, enabled=self.bars)

    def started(
        self, directory: Path, backend: "Backend | None" = None, kept: str | Callable[[], str] | None = None
    ) -> None:
        """The work writes `directory` from now on (driving `backend`); `kept` says what an early end keeps
        there (None: the log so far; a function: asked at the end, when what is kept is known)."""

    def note(self, text: str) -> None:
        """A line worth showing the user (an inverse model identified first, a study's size)."""

    def planned(self, what: str, runs: int) -> None:
        """A study of `runs` runs is about to start; raising InputError here refuses it (the command line
        asks for --yes past a size)."""

    def trial(
        self, method: "Method", repeat: int | None, objective: str, trial: "FrozenTrial", best: "FrozenTrial | None"
    ) -> None:
        """A tuning trial of `method` (in `repeat`, None if there is one) ended; `objective` names what it
        minimises, `best` is the study's best trial so far."""


def progress_of(progress: "bool | Progress") -> Progress:
    """The API's `progress` argument as a Progress: True draws the bars, False shows nothing."""
    return progress if isinstance(progress, Progress) else Progress(bars=bool(progress))
