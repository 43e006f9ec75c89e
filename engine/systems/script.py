"""ScriptSystem: runs the scripts' hooks in Unity's order, and keeps one bad script from stopping the rest.

Each frame: every script that has not started gets ``on_start()`` (all of them before any update),
then every started, enabled script gets ``update(dt)``, then the entities scripts asked to destroy
(``Script.destroy``) go. A script that raises in any hook is logged once, with its entity's prim path
and the traceback, and gets no further calls; the frame and the other scripts go on.
``on_destroy()`` runs from the World's destroy hook when a started script's entity goes.

Bookkeeping (so that a frame costs about what a bare loop over the scripts does): the system keeps a
flat list of the world's scripts, in entity-creation order then attach order, and rebuilds it only
when esper's component lists changed since the last frame (esper hands out a new list for
``get_component(Scripts)`` after any component was added or removed; :func:`attach` re-adds the
holder so appending scripts counts). Scripts that have not started wait in a pending list, so a
steady frame tests one flag per script. A script added mid-frame starts next frame; one whose entity
is destroyed mid-frame (``world.destroy``) is skipped for the rest of the frame.
"""

from __future__ import annotations

import logging
from operator import itemgetter
from typing import Any

from engine.input import Input
from engine.scripts.base import Script, Scripts
from engine.world import World

log = logging.getLogger(__name__)

_by_entity = itemgetter(0)


class ScriptSystem:
    """Calls on_start / update / on_destroy of every Script in a world.

    input: the Input state scripts read as ``self.input`` (App passes its own; empty by default).
    """

    def __init__(self, input: Input | None = None) -> None:
        self.input = input if input is not None else Input()
        self._world: World | None = None
        self._holders: list[tuple[int, Scripts]] | None = None
        #: every attached script, in run order
        self._scripts: list[Script] = []
        #: those of _scripts whose class overrides update()
        self._updating: list[Script] = []
        #: those not started yet (or disabled before they started)
        self._pending: list[Script] = []
        #: entities Script.destroy() asked for this frame
        self._doomed: list[int] = []

    def install(self, world: World) -> None:
        """Hook on_destroy into `world`'s entity destruction (App does this once per world)."""
        world.destroy_hooks.append(self.entity_destroyed)

    @property
    def scripts(self) -> list[Script]:
        """The scripts as of the last frame, in run order (a copy)."""
        return list(self._scripts)

    def animating(self) -> bool:
        """Whether a running script (as of the last frame) with an update() animates
        (Script.animating): the next frame may differ without any input."""
        return any(script._running and script.animating() for script in self._updating)

    def process(self, world: World, dt: float) -> None:
        """One frame: on_start for new scripts, update(dt) for all (`dt` in seconds), then the
        destructions scripts asked for."""
        holders = world.get_component(Scripts)
        if holders is not self._holders or world is not self._world:
            self._rebuild(world, holders)
        if self._pending:
            self._start_pending()
        for script in self._updating:
            if script._running:
                try:
                    script.update(dt)
                except Exception:
                    _failed(script, "update")
        while self._doomed:
            doomed, self._doomed = self._doomed, []
            for entity in doomed:
                if entity in world:
                    world.destroy(entity)

    def destroy_later(self, entity: int) -> None:
        """Destroy `entity` (and its descendants) at the end of this frame's script pass."""
        self._doomed.append(entity)

    def entity_destroyed(self, world: World, entity: int) -> None:
        """World destroy hook: on_destroy for the started scripts of `entity`; none of its scripts
        is called again."""
        holder = world.try_component(entity, Scripts)
        if holder is None:
            return
        for script in holder.instances:
            if script._started and not script._failed and not script._destroyed:
                script._destroyed = True
                script._refresh()
                _call(script, "on_destroy")
            script._destroyed = True
            script._refresh()

    # -- internals ----------------------------------------------------------------------------

    def _rebuild(self, world: World, holders: list[tuple[int, Scripts]]) -> None:
        self._world = world
        self._holders = holders
        scripts: list[Script] = []
        updating: list[Script] = []
        pending: list[Script] = []
        overrides: dict[type, bool] = {}  # class -> whether it overrides update()
        for _, holder in sorted(holders, key=_by_entity):
            for script in holder.instances:
                script._system = self
                scripts.append(script)
                cls = type(script)
                has_update = overrides.get(cls)
                if has_update is None:
                    has_update = overrides[cls] = cls.update is not Script.update
                if has_update:
                    updating.append(script)
                if not (script._started or script._destroyed or script._failed):
                    pending.append(script)
        self._scripts, self._updating, self._pending = scripts, updating, pending

    def _start_pending(self) -> None:
        pending, self._pending = self._pending, []
        for script in pending:
            if script._started or script._destroyed or script._failed:
                continue
            if not script._enabled:
                self._pending.append(script)  # Unity: a disabled script starts when first enabled
                continue
            script._started = True
            script._refresh()
            _call(script, "on_start")


def _call(script: Script, hook: str, *args: Any) -> None:
    try:
        getattr(script, hook)(*args)
    except Exception:
        _failed(script, hook)


def _failed(script: Script, hook: str) -> None:
    script._failed = True
    script._enabled = False
    script._refresh()
    try:
        path = script.path
    except Exception:  # the entity went while the script was failing
        path = "?"
    log.exception("script %s on %s raised in %s; it is disabled", type(script).__name__, path, hook)
