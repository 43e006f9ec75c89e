"""Script: the base class of scripted components (the seed's Component with OnStart/Update/OnDestroy).

A script instance belongs to one entity; the entity's :class:`Scripts` component lists its scripts in
order. ScriptSystem calls the hooks: ``on_start()`` once before the first ``update(dt)`` (every script
new in a frame is started before any of them updates, as in Unity), ``update(dt)`` each frame, and
``on_destroy()`` when the entity is removed or the world closes. ``on_reload(old)`` is called instead
of ``on_start()`` on an instance that replaces `old` after its code was reloaded (the player's hot
reload calls it).

Parameters are annotated class attributes with defaults (engine/scripts/params.py says which types
USD can set); keyword arguments given at construction override them. Do not override ``__init__``:
do set-up in ``on_start``, where the entity, the world and the other scripts are there.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, ClassVar, TypeVar

from engine.scripts.params import Param, copy_default, declared_params

if TYPE_CHECKING:
    from engine.components.transform import QuatLike, Transform, Vec3Like
    from engine.input import Input
    from engine.systems.script import ScriptSystem
    from engine.world import World

C = TypeVar("C")
S = TypeVar("S", bound="Script")


class Script:
    """Subclass and override the hooks you need. ``self.entity`` and ``self.world`` are set when
    the script is attached (before on_start)."""

    #: The id a scene names a built-in script by; defaults to the class name. (A package's script
    #: is named by its entry point, a scene folder's by its module.)
    script_id: ClassVar[str] = ""
    #: Whether update() may change the world by itself, without input (an animation, a simulation).
    #: The player draws on demand, only when something changed, while no running script animates
    #: (:meth:`animating`); a script that moves things only in answer to input (like FlyCamera)
    #: sets this False.
    animates: ClassVar[bool] = True

    #: The entity the script is attached to (-1 before it is attached).
    entity: int = -1
    #: The world of that entity (None before it is attached).
    world: World | None = None

    def __init__(self, **params: Any) -> None:
        declared = parameters(type(self))
        for name in params:
            if name not in declared:
                names = ", ".join(declared) or "none"
                raise TypeError(f"{type(self).__name__} has no parameter {name!r} (parameters: {names})")
        for name, param in declared.items():
            setattr(self, name, params[name] if name in params else copy_default(param))
        self.entity = -1
        self.world = None
        self._enabled = True
        self._started = False
        self._destroyed = False
        self._failed = False
        #: enabled, started, not destroyed, not failed: what ScriptSystem tests before update().
        self._running = False
        self._system: ScriptSystem | None = None
        self._input: Input | None = None

    # -- hooks --------------------------------------------------------------------------------

    def animating(self) -> bool:
        """Whether this instance's update() may change the world without input now: the class's
        :attr:`animates`; override when it depends on parameters (Orbit animates only with a speed)."""
        return self.animates

    def on_start(self) -> None:
        """Called once, before the first update."""

    def update(self, dt: float) -> None:
        """Called every frame with the frame's duration `dt` in seconds."""

    def on_destroy(self) -> None:
        """Called when the entity is removed or the world is unloaded (only if on_start ran, and
        not after the script raised)."""

    def on_reload(self, old: Script) -> None:
        """Called, instead of on_start, on a new instance that replaces `old` (same entity, its
        class's code reloaded). The new instance has the parameters the scene gives; copy what
        state you want to keep from `old`. The default calls ``on_start()``."""
        self.on_start()

    # -- state --------------------------------------------------------------------------------

    @property
    def enabled(self) -> bool:
        """Whether update() is called. Set False to pause the script (Unity's ``enabled``); the
        engine sets it False when the script raises."""
        return self._enabled

    @enabled.setter
    def enabled(self, value: bool) -> None:
        self._enabled = bool(value)
        self._refresh()

    @property
    def started(self) -> bool:
        """Whether on_start has been called."""
        return self._started

    @property
    def destroyed(self) -> bool:
        """Whether the entity is gone (on_destroy has run, if it was due)."""
        return self._destroyed

    @property
    def failed(self) -> bool:
        """Whether a hook raised: the script gets no more calls."""
        return self._failed

    def _refresh(self) -> None:
        self._running = self._enabled and self._started and not self._destroyed and not self._failed

    # -- access -------------------------------------------------------------------------------

    def _world(self) -> World:
        if self.world is None:
            raise RuntimeError(f"{type(self).__name__} is not attached to an entity")
        return self.world

    @property
    def transform(self) -> Transform:
        """This entity's Transform (assign its properties to move it)."""
        from engine.components.transform import Transform

        return self._world().component(self.entity, Transform)

    @property
    def path(self) -> str:
        """The prim path of the script's entity."""
        return self._world().path_of(self.entity)

    def get(self, component_type: type[C], entity: int | None = None) -> C | None:
        """A component of this script's entity (or of `entity`), or None."""
        return self._world().try_component(self.entity if entity is None else entity, component_type)

    def find(self, path: str) -> int | None:
        """The entity of prim `path` (``/World/Ball``), or None."""
        return self._world().entity(path)

    def find_script(self, script_type: type[S], entity: int | None = None) -> S | None:
        """The first script of type `script_type` on `entity` (default: this one's), or None."""
        holder = self.get(Scripts, entity)
        if holder is None:
            return None
        return next((s for s in holder.instances if isinstance(s, script_type)), None)

    @property
    def time(self) -> float:
        """Seconds of simulated time since the world started, at the start of this frame."""
        return self._world().time

    @property
    def time_code(self) -> float:
        """The USD time code this frame's animated values were sampled at (``World.timeline``).
        A script drives the play head through ``self.world.timeline``: ``seek(code)``,
        ``step(frames)``, ``playing = False``; what it sets is sampled at the start of the next frame."""
        return self._world().timeline.time

    @property
    def frame(self) -> int:
        """Frames run before this one."""
        return self._world().frame

    @property
    def input(self) -> Input:
        """This frame's keyboard and mouse state (engine/input.py); empty when headless."""
        if self._system is not None:
            return self._system.input
        if self._input is None:
            from engine.input import Input

            self._input = Input()
        return self._input

    # -- creating and destroying entities -----------------------------------------------------

    def spawn(
        self,
        path: str,
        *components: Any,
        scripts: tuple[Script, ...] | list[Script] = (),
        parent: int | None = None,
        translation: Vec3Like = (0.0, 0.0, 0.0),
        rotation: QuatLike = (1.0, 0.0, 0.0, 0.0),
        scale: Vec3Like = (1.0, 1.0, 1.0),
    ) -> int:
        """Create the entity of prim `path` (absolute, not yet taken) with `components` and
        `scripts`, child of `parent` (None: a root); see World.spawn. Its scripts start next frame."""
        world = self._world()
        entity = world.spawn(path, *components, parent=parent, translation=translation, rotation=rotation,
                             scale=scale)
        if scripts:
            attach(world, entity, *scripts)
        return entity

    def destroy(self, entity: int | None = None) -> None:
        """Destroy `entity` (default: this script's own) and its descendants at the end of this
        frame's script pass, after every update (Unity's ``Destroy``, Godot's ``queue_free``): their
        scripts get on_destroy then. Destroying one that is already gone does nothing. Outside a
        running ScriptSystem it happens at once. ``world.destroy(e)`` destroys at once, also safe
        mid-frame (the scripts of `e` get no further calls this frame)."""
        target = self.entity if entity is None else entity
        if self._system is not None:
            self._system.destroy_later(target)
        else:
            world = self._world()
            if target in world:
                world.destroy(target)


def parameters(script_type: type[Script]) -> dict[str, Param]:
    """The declared parameters of `script_type`, in declaration order (cached per class)."""
    return declared_params(script_type, Script)


@dataclass(slots=True)
class Scripts:
    """The scripts attached to an entity, in the order they run. Add scripts with :func:`attach`
    (which tells ScriptSystem), not by appending to `instances`."""

    instances: list[Script] = field(default_factory=list)


def attach(world: World, entity: int, *scripts: Script) -> None:
    """Attach `scripts` to `entity`, after any it has. They start at the next frame's script pass."""
    holder = world.try_component(entity, Scripts)
    if holder is None:
        holder = Scripts()
    for script in scripts:
        if script.world is not None:
            raise ValueError(f"{type(script).__name__} is attached already (to {script.path})")
        script.entity = entity
        script.world = world
        holder.instances.append(script)
    # Adding the component (again) is what tells ScriptSystem that the set of scripts changed.
    world.add_component(entity, holder)
