"""World: one scene's entities and components, in an esper context of its own.

esper 3 keeps its database in module globals and switches between named contexts; a World owns one
uniquely named context and switches to it before every call, so two Worlds in one process never see
each other's entities, and nothing ever lands in esper's "default" context. Entities are keyed by
USD prim path (esper ids are not stable across a reload).
"""

from __future__ import annotations

import itertools
import logging
from collections.abc import Iterator
from typing import Any, TypeVar, overload

import esper
import numpy as np

from engine.components.render import DEFAULT_MATERIAL, DRAW_EDITS, Material, MeshData, TextureData
from engine.components.scene import Prim
from engine.components.transform import NO_PARENT, QuatLike, Transform, TransformStore, Vec3Like
from engine.timeline import Timeline

log = logging.getLogger(__name__)

C = TypeVar("C")
C2 = TypeVar("C2")
C3 = TypeVar("C3")

_ids = itertools.count(1)

K = TypeVar("K")
V = TypeVar("V")


class CountedDict(dict[K, V]):
    """A dict whose every change bumps ``engine.components.render.DRAW_EDITS`` (World.meshes and
    World.materials: the draws are planned again when an asset comes, goes or is replaced)."""

    def __setitem__(self, key: K, value: V) -> None:
        super().__setitem__(key, value)
        DRAW_EDITS[0] += 1

    def __delitem__(self, key: K) -> None:
        super().__delitem__(key)
        DRAW_EDITS[0] += 1

    def pop(self, *args: Any) -> Any:
        DRAW_EDITS[0] += 1
        return super().pop(*args)

    def popitem(self) -> tuple[K, V]:
        DRAW_EDITS[0] += 1
        return super().popitem()

    def clear(self) -> None:
        DRAW_EDITS[0] += 1
        super().clear()

    def update(self, *args: Any, **kwargs: Any) -> None:
        DRAW_EDITS[0] += 1
        super().update(*args, **kwargs)

    def setdefault(self, key: K, default: Any = None) -> Any:
        DRAW_EDITS[0] += 1
        return super().setdefault(key, default)


class World:
    """Entities, their components, the prim-path index and the assets they name."""

    def __init__(self, name: str = "world") -> None:
        self.name = name
        self._context = f"speculum:{name}:{next(_ids)}"
        self._switch()
        self.transforms = TransformStore()
        self._by_path: dict[str, int] = {}
        self.meshes: dict[str, MeshData] = CountedDict()
        self.materials: dict[str, Material] = CountedDict({DEFAULT_MATERIAL: Material()})
        #: Decoded images by resolved file path; each file is decoded once and shared.
        self.textures: dict[str, TextureData] = {}
        #: The camera entity RenderSystem draws from, or None for none.
        self.active_camera: int | None = None
        #: Seconds of simulated time since the world started (advanced by App.step).
        self.time = 0.0
        #: Frames stepped so far.
        self.frame = 0
        #: The play head over the scene's time codes (engine/timeline.py; the AnimationSystem moves it).
        self.timeline = Timeline()
        #: Bumped by each hot reload of the scene's files (the AnimationSystem then looks again for
        #: what is animated).
        self.scene_revision = 0
        self._closed = False
        # Called with each entity about to be destroyed (ScriptSystem runs on_destroy from here).
        self.destroy_hooks: list[Any] = []

    # -- esper context ------------------------------------------------------------------------

    def _switch(self) -> None:
        if esper.current_world != self._context:
            esper.switch_world(self._context)

    # -- entities -----------------------------------------------------------------------------

    def spawn(
        self,
        path: str,
        *components: Any,
        parent: int | None = None,
        translation: Vec3Like = (0.0, 0.0, 0.0),
        rotation: QuatLike = (1.0, 0.0, 0.0, 0.0),
        scale: Vec3Like = (1.0, 1.0, 1.0),
        type_name: str = "",
    ) -> int:
        """Create the entity for prim `path` with a Prim, a Transform and `components`.

        `parent` is the parent entity (None: a root). Raises ValueError when `path` is taken.
        """
        if path in self._by_path:
            raise ValueError(f"{self.name}: an entity for prim {path} already exists")
        self._switch()
        entity = esper.create_entity()
        name = path.rsplit("/", 1)[-1] or path
        transform = self.transforms.allocate(entity, translation, rotation, scale, parent)
        esper.add_component(entity, Prim(path, name, type_name))
        esper.add_component(entity, transform)
        for component in components:
            esper.add_component(entity, component)
        self._by_path[path] = entity
        DRAW_EDITS[0] += 1
        return entity

    def spawn_many(
        self,
        paths: list[str],
        components: list[list[Any]],
        parents: Any,
        translation: Any,
        rotation: Any,
        scale: Any,
        type_names: list[str],
    ) -> list[int]:
        """:meth:`spawn` for N prims at once (a scene load): the same entities, components and
        transforms, with the transform rows allocated in one go and each entity made in one esper
        call. `parents` (N,): the index in this batch of each one's parent (earlier in the batch),
        or -1 for a root; translation (N, 3), rotation (N, 4) (w, x, y, z), scale (N, 3).
        Raises ValueError, spawning nothing, when a path is taken (or given twice)."""
        seen: set[str] = set()
        for path in paths:
            if path in self._by_path or path in seen:
                raise ValueError(f"{self.name}: an entity for prim {path} already exists")
            seen.add(path)
        if not paths:
            return []
        self._switch()
        index = np.asarray(parents, dtype=np.int64)
        transforms = self.transforms.allocate_many(translation, rotation, scale, np.full(len(paths), NO_PARENT))
        rows = np.array([t.row for t in transforms], dtype=np.int64)
        has_parent = index >= 0
        self.transforms.parent[rows[has_parent]] = rows[index[has_parent]]
        entities = []
        for path, transform, extra, type_name in zip(paths, transforms, components, type_names, strict=True):
            name = path.rsplit("/", 1)[-1] or path
            entity = esper.create_entity(Prim(path, name, type_name), transform, *extra)
            self.transforms.assign(transform.row, entity)
            self._by_path[path] = entity
            entities.append(entity)
        DRAW_EDITS[0] += 1
        return entities

    def entity(self, path: str) -> int | None:
        """The entity of prim `path`, or None."""
        return self._by_path.get(path)

    def path_of(self, entity: int) -> str:
        return self.component(entity, Prim).path

    def paths(self) -> list[str]:
        return list(self._by_path)

    def __contains__(self, entity: int) -> bool:
        self._switch()
        return esper.entity_exists(entity)

    def __len__(self) -> int:
        return len(self._by_path)

    def descendants(self, entity: int) -> list[int]:
        """Every entity below `entity` in the transform hierarchy, parents before children."""
        store = self.transforms
        out: list[int] = []
        frontier = [store.row_of(entity)]
        while frontier:
            row = frontier.pop()
            for child in store.children(row):
                out.append(int(store.entity[child]))
                frontier.append(int(child))
        return out

    def destroy(self, entity: int) -> None:
        """Remove `entity` and all its descendants (children first); destroy hooks run for each."""
        doomed = [entity, *self.descendants(entity)]
        for e in reversed(doomed):
            for hook in list(self.destroy_hooks):
                hook(self, e)
        self._switch()
        for e in reversed(doomed):
            path = self.component(e, Prim).path
            self.transforms.release(self.component(e, Transform).row)
            del self._by_path[path]
            esper.delete_entity(e, immediate=True)
        DRAW_EDITS[0] += 1

    def close(self) -> None:
        """Destroy every entity (destroy hooks run) and drop the esper context."""
        if self._closed:
            return
        roots = [e for e, t in self.get_component(Transform) if t.parent is None]
        for e in roots:
            self.destroy(e)
        self._closed = True
        if esper.current_world == self._context:
            # esper cannot delete the current context; "default" holds nothing of ours.
            esper.switch_world("default")
        if self._context in esper.list_worlds():
            esper.delete_world(self._context)

    # -- components ---------------------------------------------------------------------------

    def add_component(self, entity: int, component: Any) -> None:
        self._switch()
        esper.add_component(entity, component)
        DRAW_EDITS[0] += 1

    def remove_component(self, entity: int, component_type: type[C]) -> C:
        self._switch()
        DRAW_EDITS[0] += 1
        return esper.remove_component(entity, component_type)

    def component(self, entity: int, component_type: type[C]) -> C:
        """The component of `entity`; KeyError when it has none."""
        self._switch()
        return esper.component_for_entity(entity, component_type)

    def try_component(self, entity: int, component_type: type[C]) -> C | None:
        self._switch()
        return esper.try_component(entity, component_type)

    def has_component(self, entity: int, component_type: type[Any]) -> bool:
        self._switch()
        return esper.has_component(entity, component_type)

    def components_of(self, entity: int) -> tuple[Any, ...]:
        self._switch()
        return esper.components_for_entity(entity)

    def get_component(self, component_type: type[C]) -> list[tuple[int, C]]:
        """Every (entity, component) of that type."""
        self._switch()
        return esper.get_component(component_type)

    @overload
    def get_components(self, c1: type[C], c2: type[C2], /) -> list[tuple[int, tuple[C, C2]]]: ...

    @overload
    def get_components(
        self, c1: type[C], c2: type[C2], c3: type[C3], /
    ) -> list[tuple[int, tuple[C, C2, C3]]]: ...

    def get_components(self, *types: type[Any]) -> list[tuple[int, tuple[Any, ...]]]:
        """Every (entity, (components...)) having all those types."""
        self._switch()
        return esper.get_components(*types)

    def entities(self) -> Iterator[int]:
        return iter(list(self._by_path.values()))

