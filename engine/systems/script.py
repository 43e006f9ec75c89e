"""ScriptSystem: runs the scripts' hooks in Unity's order, and keeps one bad script from stopping the rest.

Each frame: every script that has not started gets ``on_start()`` (all of them before any update),
then every started script gets ``update(dt)``. A script that raises in any hook is logged once,
with its entity's prim path and the traceback, and disabled; the frame and the other scripts go on.
``on_destroy()`` runs from the World's destroy hook, for started scripts still enabled, when their
entity goes.
"""

from __future__ import annotations

import logging
from collections.abc import Callable

from engine.scripts.base import Script, Scripts
from engine.world import World

log = logging.getLogger(__name__)


class ScriptSystem:
    """Calls on_start / update / on_destroy of every Script in a world."""

    def install(self, world: World) -> None:
        """Hook on_destroy into `world`'s entity destruction (App does this once per world)."""
        world.destroy_hooks.append(self.entity_destroyed)

    def process(self, world: World, dt: float) -> None:
        scripts = [s for _, holder in world.get_component(Scripts) for s in holder.instances]
        fresh = [s for s in scripts if s.enabled and not s.started and not s.destroyed]
        for script in fresh:
            script.started = True
            _call(script, "on_start", script.on_start)
        for script in scripts:
            if script.enabled and script.started and not script.destroyed:
                _call(script, "update", script.update, dt)

    def entity_destroyed(self, world: World, entity: int) -> None:
        holder = world.try_component(entity, Scripts)
        if holder is None:
            return
        for script in holder.instances:
            if script.started and script.enabled and not script.destroyed:
                _call(script, "on_destroy", script.on_destroy)
            script.destroyed = True


def _call(script: Script, hook: str, fn: Callable[..., None], *args: float) -> None:
    try:
        fn(*args)
    except Exception:
        script.enabled = False
        path = script.world.path_of(script.entity) if script.world is not None else "?"
        log.exception("script %s on %s raised in %s; it is disabled", type(script).__name__, path, hook)
