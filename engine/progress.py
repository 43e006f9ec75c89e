"""Progress of long work: a live bar on a terminal, plain log lines otherwise, nothing when quiet.

    with progress.task("frames", total=48) as task:
        for frame in ...:
            ...
            task.advance()

On a terminal (stderr is a TTY) a rich progress bar shows what is done, the rate and the time
left; when stderr is a file or a pipe (CI, a render farm's log) the same task writes a log line
when it starts, about every :data:`LOG_EVERY` seconds, and when it ends, with the count and the
time left; `speculum --quiet` shows none of it. A task that ends within :data:`SHOW_AFTER` seconds
shows nothing, so quick work stays silent. Call :func:`configure` once (the command line does).
"""

from __future__ import annotations

import logging
import sys
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any

log = logging.getLogger("speculum")

#: Seconds a task runs before anything about it is shown.
SHOW_AFTER = 1.0
#: Seconds between two log lines of a task when the output is not a terminal.
LOG_EVERY = 10.0

_mode = "log"  # "bar", "log" or "quiet"


def configure(*, quiet: bool = False, terminal: bool | None = None) -> None:
    """Show progress as a bar (`terminal`, default: whether stderr is a TTY), as log lines, or
    not at all (`quiet`)."""
    global _mode
    on_terminal = sys.stderr.isatty() if terminal is None else terminal
    _mode = "quiet" if quiet else "bar" if on_terminal else "log"


class Task:
    """One piece of work of `total` steps (None: unknown); see the module docstring."""

    def __init__(self, name: str, total: int | None, unit: str) -> None:
        self.name, self.total, self.unit = name, total, unit
        self.done = 0
        #: Steps a caller counts from (free for it to set).
        self.base = 0
        self.started = time.monotonic()
        self._logged = 0.0
        self._bar: Any = None
        self._bar_task: Any = None

    def advance(self, steps: int = 1, note: str | Callable[[], str] = "") -> None:
        """`steps` more done; `note`: what is shown beside the count (a callable is called only
        when something is shown, for notes that cost something to make)."""
        self.done += steps
        now = time.monotonic()
        if _mode == "quiet" or now - self.started < SHOW_AFTER:
            return
        if _mode == "bar":
            if now - self._logged < 0.1 and self.done != self.total:  # a redraw at most 10 times a second
                return
            self._logged = now
            if self._bar is None:
                self._start_bar()
            self._bar.update(self._bar_task, completed=self.done, note=note() if callable(note) else note)
        elif now - self._logged >= LOG_EVERY or self._logged == 0.0:
            self._logged = now
            log.info("%s", self.line(note() if callable(note) else note))

    def line(self, note: str = "") -> str:
        """'frames 12/48 (25%), 3.1 s, about 9.4 s left' (the plain form)."""
        elapsed = time.monotonic() - self.started
        text = f"{self.name} {self.done}"
        if self.total:
            text += f"/{self.total} ({100.0 * self.done / self.total:.0f}%)"
        text += f" {self.unit}, {elapsed:.1f} s"
        if self.total and 0 < self.done < self.total:
            text += f", about {elapsed / self.done * (self.total - self.done):.1f} s left"
        return text + (f" - {note}" if note else "")

    def finish(self) -> None:
        if self._bar is not None:
            self._bar.stop()
        elif _mode == "log" and self._logged:
            log.info("%s", self.line("done"))

    def _start_bar(self) -> None:
        from rich.console import Console
        from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn

        self._bar = Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(),
                             TextColumn(self.unit), TimeRemainingColumn(), TextColumn("{task.fields[note]}"),
                             console=Console(stderr=True, force_terminal=True), transient=True)
        self._bar.start()
        self._bar_task = self._bar.add_task(self.name, total=self.total, completed=self.done, note="")


@contextmanager
def task(name: str, total: int | None = None, unit: str = "") -> Iterator[Task]:
    """A progress task for the work inside the block (see the module docstring)."""
    current = Task(name, total, unit)
    try:
        yield current
    finally:
        current.finish()
