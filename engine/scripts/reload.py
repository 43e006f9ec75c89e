"""Hot reload of script code: a changed module of a scene's ``scripts/`` folder is imported again.

For each instance of a class from that module: the old instance gets ``on_destroy()`` (if it had
started), a new instance of the reloaded class is made with the old one's parameter values, takes
the old one's place in its entity's Scripts list, and gets ``on_reload(old)`` instead of
``on_start()`` (the default on_reload calls on_start), so it can carry state over. A module that no
longer imports (a syntax error, an exception at import, no Script class) is logged with its
traceback and the old instances keep running.
"""

from __future__ import annotations

import importlib
import logging
import sys
from pathlib import Path
from types import ModuleType

from engine.scripts.base import Script, Scripts, parameters
from engine.world import World

log = logging.getLogger(__name__)


def _module_of(path: Path) -> ModuleType | None:
    for module in list(sys.modules.values()):
        file = getattr(module, "__file__", None)
        if file is not None and Path(file).resolve() == path:
            return module
    return None


def _script_class(module: ModuleType) -> type[Script]:
    classes = [
        v for k, v in vars(module).items()
        if isinstance(v, type) and issubclass(v, Script) and v.__module__ == module.__name__ and not k.startswith("_")
    ]
    if len(classes) != 1:
        raise ImportError(f"{module.__file__} must define one public Script subclass, and defines "
                          f"{', '.join(c.__name__ for c in classes) or 'none'}")
    return classes[0]


def reload_script_modules(world: World, changed: set[Path]) -> int:
    """Re-import the already imported script modules among `changed` and swap their instances in
    `world`; returns how many instances were replaced."""
    replaced = 0
    for path in sorted(p.resolve() for p in changed if p.suffix == ".py"):
        module = _module_of(path)
        if module is None:
            continue  # not imported: nothing runs its code yet (or its folder is untrusted)
        old_classes = {id(v) for v in vars(module).values() if isinstance(v, type) and issubclass(v, Script)}
        try:
            fresh = importlib.reload(module)
            cls = _script_class(fresh)
        except Exception:
            log.exception("script module %s failed to import again; its scripts keep running the old code", path)
            continue
        replaced += _swap(world, old_classes, cls)
        log.info("script module reloaded: %s", path)
    return replaced


def _swap(world: World, old_classes: set[int], cls: type[Script]) -> int:
    count = 0
    declared = parameters(cls)
    for entity, holder in world.get_component(Scripts):
        swapped = False
        for index, old in enumerate(holder.instances):
            if id(type(old)) not in old_classes or old.destroyed:
                continue
            values = {name: getattr(old, name) for name in parameters(type(old)) if name in declared}
            try:
                new = cls(**values)
            except Exception:
                log.exception("%s: the reloaded %s could not be made; keeping the old instance", old.path, cls.__name__)
                continue
            was_started = old.started
            if was_started and old.enabled:
                try:
                    old.on_destroy()
                except Exception:
                    log.exception("%s: %s.on_destroy raised during its reload", old.path, type(old).__name__)
            old._destroyed = True
            old._refresh()
            new.entity, new.world = entity, world
            holder.instances[index] = new
            if was_started:
                new._started = True
                new._refresh()
                try:
                    new.on_reload(old)
                except Exception:
                    new._failed = True
                    new._refresh()
                    log.exception("%s: %s.on_reload raised; the script is disabled", new.path, cls.__name__)
            swapped = True
            count += 1
        if swapped:
            world.add_component(entity, holder)  # tells ScriptSystem its list changed
    return count
