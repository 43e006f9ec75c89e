"""The log the inspector shows: the engine's log records since the player started, the latest kept."""

from __future__ import annotations

import logging
from collections import deque
from dataclasses import dataclass

#: Records kept.
KEEP = 500


@dataclass(frozen=True, slots=True)
class Line:
    """One record: its level (logging's number), logger name and message."""

    level: int
    name: str
    message: str


class LogBuffer(logging.Handler):
    """A handler keeping the last :data:`KEEP` records of the ``engine`` loggers (attach with
    :meth:`install`, detach with :meth:`remove`)."""

    def __init__(self, level: int = logging.INFO) -> None:
        super().__init__(level)
        self.lines: deque[Line] = deque(maxlen=KEEP)
        #: Counts of warnings and errors received.
        self.warnings = 0
        self.errors = 0
        self._logger = logging.getLogger("engine")

    def emit(self, record: logging.LogRecord) -> None:
        try:
            message = record.getMessage()
        except Exception:  # a record whose arguments do not format: show what there is
            message = str(record.msg)
        self.lines.append(Line(record.levelno, record.name, message))
        if record.levelno >= logging.ERROR:
            self.errors += 1
        elif record.levelno >= logging.WARNING:
            self.warnings += 1

    def install(self) -> None:
        self._logger.addHandler(self)

    def remove(self) -> None:
        self._logger.removeHandler(self)
