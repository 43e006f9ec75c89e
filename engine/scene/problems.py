"""What the loader could not take as authored: warnings, errors and skipped prims, in one place.

Every problem is logged once (logger ``engine.scene``, or ``engine.scene.usd`` for USD's own
diagnostics) and kept, so that ``speculum check`` and docs/conformance.md can report them. A message
names the prim path, and the attribute where there is one (``/World/Ball.inputs:file``).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field

log = logging.getLogger("engine.scene")

WARNING = "warning"
ERROR = "error"


@dataclass(frozen=True, slots=True)
class Problem:
    """One problem met while loading.

    severity: ``warning`` (the scene loads, differently from what was authored) or ``error``
    (something is broken: an unreadable file, a USD error). message: the line as logged.
    prim: the prim path at fault, None for stage-level problems. feature: for a USD feature the engine
    does not support yet, its short name (``SphereLight``, ``subdivision catmullClark``), else None.
    source: ``speculum`` for the loader's own findings, ``usd`` for diagnostics USD posted itself.
    """

    severity: str
    message: str
    prim: str | None = None
    feature: str | None = None
    source: str = "speculum"


@dataclass(slots=True)
class Problems:
    """Collects the problems of one load, logging each as it is added."""

    items: list[Problem] = field(default_factory=list)
    #: (prim path, why) of every prim that made no entity, or an entity without what it asked for.
    skipped: list[tuple[str, str]] = field(default_factory=list)
    _topics: set[tuple[str, ...]] = field(default_factory=set)

    def warn(self, message: str, prim: str | None = None, feature: str | None = None) -> None:
        self.add(Problem(WARNING, message, prim, feature))

    def error(self, message: str, prim: str | None = None, feature: str | None = None) -> None:
        self.add(Problem(ERROR, message, prim, feature))

    def once(self, topic: tuple[str, ...], message: str, prim: str | None = None, feature: str | None = None) -> bool:
        """Warn with `message` the first time `topic` comes up in this load; True if it was logged."""
        if topic in self._topics:
            return False
        self._topics.add(topic)
        self.warn(message, prim, feature)
        return True

    def add(self, problem: Problem) -> None:
        logger = log if problem.source == "speculum" else logging.getLogger("engine.scene.usd")
        logger.log(logging.ERROR if problem.severity == ERROR else logging.WARNING, "%s", problem.message)
        self.items.append(problem)

    def skip(self, prim: str, why: str) -> None:
        """Record that `prim` (and its subtree, where that applies) was skipped, and why."""
        self.skipped.append((prim, why))

    @property
    def warnings(self) -> list[str]:
        return [p.message for p in self.items if p.severity == WARNING]

    @property
    def errors(self) -> list[str]:
        return [p.message for p in self.items if p.severity == ERROR]
