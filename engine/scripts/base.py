"""Script: the base class of scripted components (the seed's Component with OnStart/Update/OnDestroy).

A script instance belongs to one entity; the entity's :class:`Scripts` component lists its scripts in
order. ScriptSystem calls the hooks: ``on_start()`` once before the first ``update(dt)`` (every script
new in a frame is started before any of them updates, as in Unity), ``update(dt)`` each frame, and
``on_destroy()`` when the entity is removed or the world closes. Parameters are annotated class
attributes with defaults; keyword arguments given at construction override them.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, ClassVar, TypeVar

if TYPE_CHECKING:
    from engine.components.transform import Transform
    from engine.world import World

C = TypeVar("C")


class Script:
    """Subclass and override the hooks you need. ``self.entity`` and ``self.world`` are set when
    the script is attached (before on_start)."""

    #: The id a scene names this script by; defaults to the class name.
    script_id: ClassVar[str] = ""

    def __init__(self, **params: Any) -> None:
        for name, value in params.items():
            if not hasattr(type(self), name) or name.startswith("_"):
                raise TypeError(f"{type(self).__name__} has no parameter {name!r}")
            setattr(self, name, value)
        self.entity: int = -1
        self.world: World | None = None
        #: False once the script raised: it is not called again.
        self.enabled = True
        self.started = False
        self.destroyed = False

    # -- hooks --------------------------------------------------------------------------------

    def on_start(self) -> None:
        """Called once, before the first update."""

    def update(self, dt: float) -> None:
        """Called every frame with the frame's duration in seconds."""

    def on_destroy(self) -> None:
        """Called when the entity is removed or the world is unloaded (only if on_start ran)."""

    # -- access -------------------------------------------------------------------------------

    def _world(self) -> World:
        if self.world is None:
            raise RuntimeError(f"{type(self).__name__} is not attached to an entity")
        return self.world

    @property
    def transform(self) -> Transform:
        from engine.components.transform import Transform

        return self._world().component(self.entity, Transform)

    @property
    def path(self) -> str:
        """The prim path of the script's entity."""
        return self._world().path_of(self.entity)

    def get(self, component_type: type[C]) -> C | None:
        """A component of this script's entity, or None."""
        return self._world().try_component(self.entity, component_type)

    def find(self, path: str) -> int | None:
        """The entity of prim `path`, or None."""
        return self._world().entity(path)

    @property
    def time(self) -> float:
        """Seconds since the world started."""
        return self._world().time


@dataclass(slots=True)
class Scripts:
    """The scripts attached to an entity, in the order they run."""

    instances: list[Script] = field(default_factory=list)


def attach(world: World, entity: int, *scripts: Script) -> None:
    """Attach `scripts` to `entity` (adding its Scripts component if needed)."""
    holder = world.try_component(entity, Scripts)
    if holder is None:
        holder = Scripts()
        world.add_component(entity, holder)
    for script in scripts:
        script.entity = entity
        script.world = world
        holder.instances.append(script)
