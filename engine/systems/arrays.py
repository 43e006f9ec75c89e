"""Array systems: user systems that run over component columns as numpy arrays, in one vectorised call.

An :class:`ArraySystem` subclass declares the component types an entity must have (``query``: at
least one columnar type, engine/components/columns.py, and optionally Transform) and the fields it
writes (``writes``). Each frame :class:`ArraySystems` (the App's ``arrays`` stage, after the
scripts' update and before the TransformSystem flush) calls ``update(dt, columns)`` once per
system with the matching entities' columns (:class:`Columns`): ``columns[Transform].rotation``
(N, 4), ``columns[Spin].speed`` (N,), ``columns.entities`` (N,), in entity-creation order.

- Rows of matching entities are found once and cached; they are found again only when rows of the
  query's columnar types come or go (a table's ``version``), so a steady frame has no Python loop
  over entities. Where the rows of a type are one ascending run (entities made in one go, as a
  loaded scene's are) the arrays are views of the store; otherwise they are gathered copies, and
  the written fields are scattered back after ``update``.
- Fields not in ``writes`` are read-only arrays (writing one raises). Written Transform fields
  (``translation``, ``rotation``, ``scale``) mark those rows dirty (``store.dirty[rows] = True``)
  so the flush recomposes their world matrices this frame. ``affine`` (N, 12), the world matrix
  as of this frame's first TransformSystem pass, is read-only.
- A system that raises is logged once with its id and disabled (``failed``); the others go on.

Which systems run: those of the World's registry (built-ins, packages' ``speculum.systems`` entry
points, a trusted scene folder's ``scripts/`` classes), set by ``attach_scene_scripts``, or for a
World no scene was attached to, the built-ins and packages'. A system costs nothing in a frame where
no entity matches its query.
"""

from __future__ import annotations

import logging
import weakref
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np

from engine.components.columns import Columnar, ColumnStore, ColumnTable, column_fields, existing_columns
from engine.components.transform import Transform, TransformStore
from engine.world import World

if TYPE_CHECKING:
    from engine.scripts.registry import Registry

log = logging.getLogger(__name__)

#: The Transform fields an array system may read, and those it may write.
TRANSFORM_FIELDS = ("translation", "rotation", "scale", "affine")
TRANSFORM_WRITABLE = ("translation", "rotation", "scale")

Rows = slice | np.ndarray


class ArraySystem:
    """Subclass it: set ``query`` and ``writes``, override :meth:`update`."""

    #: The types an entity must have: Transform and/or columnar types (at least one columnar).
    query: ClassVar[tuple[type, ...]] = ()
    #: The fields update() writes, by type: ``{Transform: ("rotation",), Spin: ("phase",)}``.
    writes: ClassVar[dict[type, tuple[str, ...]]] = {}
    #: Systems run by ascending ``order``, then by id.
    order: ClassVar[int] = 0
    #: The id a scene or listing names a built-in system by; defaults to the class name.
    system_id: ClassVar[str] = ""

    def __init__(self) -> None:
        #: The id it runs under (its registry id; the class's system_id or name by default).
        self.name = system_id(type(self))
        #: Set False to skip update() until set True again.
        self.enabled = True
        #: Set when update() raised: the system gets no more calls.
        self.failed = False

    def update(self, dt: float, columns: Columns) -> None:
        """Called once a frame (`dt` in seconds) when some entity matches ``query``."""


def system_id(cls: type[ArraySystem]) -> str:
    return cls.__dict__.get("system_id") or cls.__name__


def check_system(cls: type[ArraySystem]) -> str | None:
    """What is wrong with the declarations of `cls` (a sentence), or None."""
    columnar = [t for t in cls.query if isinstance(t, type) and issubclass(t, Columnar)]
    if not columnar:
        return f"{cls.__name__}.query must name at least one Columnar type, and is {cls.query!r}"
    for t in cls.query:
        if t is not Transform and t not in columnar:
            return f"{cls.__name__}.query names {t!r}, which is neither Transform nor a Columnar type"
    for t, names in cls.writes.items():
        if t not in cls.query:
            return f"{cls.__name__}.writes names {getattr(t, '__name__', t)}, which its query does not"
        known = TRANSFORM_WRITABLE if t is Transform else tuple(column_fields(t))
        for name in names:
            if name not in known:
                return (
                    f"{cls.__name__}.writes: {t.__name__} has no writable field {name!r} "
                    f"(fields: {', '.join(known)})"
                )
    return None


class _View:
    """The columns of one type for the matching entities; attribute access gives the arrays."""

    def __init__(self, owner: Columns, kind: type, names: tuple[str, ...], writable: tuple[str, ...]) -> None:
        self._owner = owner
        self._kind = kind
        self._names = names
        self._writable = writable
        self._arrays: dict[str, np.ndarray] = {}

    def __getattr__(self, name: str) -> np.ndarray:
        if name.startswith("_"):
            raise AttributeError(name)
        array = self._arrays.get(name)
        if array is None:
            if name not in self._names:
                raise AttributeError(
                    f"{self._kind.__name__} has no column {name!r} here (columns: {', '.join(self._names)})"
                )
            array = self._owner._fetch(self._kind, name, name in self._writable)
            self._arrays[name] = array
        return array

    def __getitem__(self, name: str) -> np.ndarray:
        return self.__getattr__(name)


class Columns:
    """What an ArraySystem's update() gets: the columns of the N matching entities.

    ``columns[T]`` for T in the query: an object whose attributes are the arrays (``.rotation``
    (N, 4) w, x, y, z; ``.translation``, ``.scale`` (N, 3); ``.affine`` (N, 12); a columnar
    field (N, *shape)). ``entities``: (N,) int64 entity ids. ``world``: the World.
    """

    def __init__(self, world: World, match: _Match, system: type[ArraySystem]) -> None:
        self.world = world
        self._match = match
        self._writes = system.writes
        self._views: dict[type, _View] = {}
        self._fetched: list[tuple[type, str, np.ndarray, bool]] = []

    def __len__(self) -> int:
        return self._match.count

    @property
    def entities(self) -> np.ndarray:
        return self._match.entities

    def __getitem__(self, kind: type) -> _View:
        view = self._views.get(kind)
        if view is None:
            if kind not in self._match.rows:
                raise KeyError(f"{getattr(kind, '__name__', kind)} is not in the system's query")
            if kind is Transform:
                names: tuple[str, ...] = TRANSFORM_FIELDS
            else:
                names = tuple(self._match.tables[kind].fields)
            view = self._views[kind] = _View(self, kind, names, self._writes.get(kind, ()))
        return view

    def _base(self, kind: type, name: str) -> np.ndarray:
        if kind is Transform:
            array: np.ndarray = getattr(self.world.transforms, name)
            return array
        return self._match.tables[kind].columns[name]

    def _fetch(self, kind: type, name: str, writable: bool) -> np.ndarray:
        rows = self._match.rows[kind]
        base = self._base(kind, name)
        array = base[rows] if isinstance(rows, slice) else np.take(base, rows, axis=0)
        if not writable:
            array.flags.writeable = False
        self._fetched.append((kind, name, array, writable))
        return array

    def _write_back(self) -> None:
        transform_rows: Rows | None = None
        for kind, name, array, writable in self._fetched:
            if not writable:
                continue
            rows = self._match.rows[kind]
            if isinstance(rows, np.ndarray):
                _scatter(self._base(kind, name), rows, array)
            if kind is Transform:
                transform_rows = rows
        if transform_rows is not None:
            store: TransformStore = self.world.transforms
            store.dirty[transform_rows] = True
            store.any_dirty = True


def _scatter(base: np.ndarray, rows: np.ndarray, values: np.ndarray) -> None:
    """``base[rows] = values``; a row of several numbers moves as one opaque item, which numpy
    scatters about four times faster than a 2-D fancy assignment."""
    if base.ndim == 1 or not base.flags.c_contiguous:
        base[rows] = values
        return
    item = np.dtype((np.void, base.itemsize * int(np.prod(base.shape[1:]))))
    values = np.ascontiguousarray(values, dtype=base.dtype)
    base.view(item).reshape(base.shape[0])[rows] = values.view(item).reshape(values.shape[0])


@dataclass(slots=True)
class _Match:
    """The rows of the entities matching one query: by type, a slice (one ascending run) or indices."""

    key: tuple[int, ...]
    count: int
    entities: np.ndarray
    rows: dict[type, Rows]
    tables: dict[type, ColumnTable]


class ArraySystems:
    """The App's ``arrays`` stage: runs the World's array systems (see the module docs)."""

    def __init__(self) -> None:
        self._matches: dict[ArraySystem, _Match] = {}
        self._world: World | None = None
        self._ran = False

    def animating(self) -> bool:
        """Whether a system ran over some entity last frame (the player then keeps drawing: an
        array system changes things without input, as a script that animates does)."""
        return self._ran

    def systems(self, world: World) -> list[ArraySystem]:
        """The systems that run over `world`, in run order."""
        return systems_of(world)

    def process(self, world: World, dt: float) -> None:
        self._ran = False
        store = existing_columns(world)
        if store is None or not store.tables:
            return  # no columnar data: nothing can match
        if world is not self._world:
            self._world, self._matches = world, {}
        for system in systems_of(world):
            if system.failed or not system.enabled:
                continue
            match = self._match(world, store, system)
            if match is None or match.count == 0:
                continue
            cols = Columns(world, match, type(system))
            self._ran = True
            try:
                system.update(dt, cols)
            except Exception:
                system.failed = True
                log.exception("array system %s raised in update; it is disabled", system.name)
            cols._write_back()

    def _match(self, world: World, store: ColumnStore, system: ArraySystem) -> _Match | None:
        cls = type(system)
        columnar = [t for t in cls.query if t is not Transform]
        tables = [store.tables.get(t) for t in columnar]
        if any(t is None for t in tables):
            return None
        present = [t for t in tables if t is not None]
        key = tuple(t.version for t in present)
        cached = self._matches.get(system)
        if cached is not None and cached.key == key:
            return cached
        match = _build_match(world, cls, dict(zip(columnar, present, strict=True)), key)
        self._matches[system] = match
        return match


def _build_match(world: World, cls: type[ArraySystem], tables: dict[type, ColumnTable], key: tuple[int, ...]) -> _Match:
    """The matching entities (ascending ids) and their rows in every table of the query."""
    entities: np.ndarray | None = None
    for table in tables.values():  # a table's entities are distinct; intersect1d sorts them
        live = table.entity[table.rows()]
        entities = np.sort(live) if entities is None else np.intersect1d(entities, live, assume_unique=True)
    assert entities is not None  # ascending: entity-creation order
    rows: dict[type, Rows] = {}
    for kind, table in tables.items():
        rows[kind] = _run(_lookup(table.entity, table.count, entities))
    if Transform in cls.query:
        store = world.transforms
        transform_rows = _lookup(store.entity, store.count, entities)
        keep = transform_rows >= 0  # every World entity has a Transform; guard anyway
        if not keep.all():
            entities = entities[keep]
            transform_rows = transform_rows[keep]
            for kind, table in tables.items():
                rows[kind] = _run(_lookup(table.entity, table.count, entities))
        rows[Transform] = _run(transform_rows)
    entities = np.ascontiguousarray(entities)
    entities.flags.writeable = False
    return _Match(key, int(entities.shape[0]), entities, rows, dict(tables))


def _lookup(entity_of_row: np.ndarray, count: int, entities: np.ndarray) -> np.ndarray:
    """For each of `entities`, the row whose entity it is (-1 when none), vectorised."""
    owners = entity_of_row[:count]
    live = np.flatnonzero(owners >= 0)
    if entities.size == 0:
        return np.zeros(0, dtype=np.int64)
    size = int(max(entities.max(), owners.max(initial=-1))) + 1
    table = np.full(size, -1, dtype=np.int64)
    table[owners[live]] = live
    return table[entities]


def _run(rows: np.ndarray) -> Rows:
    """`rows` as a slice when they are one ascending run (so indexing gives views), else as is."""
    n = rows.shape[0]
    if n and int(rows[-1]) - int(rows[0]) == n - 1 and (n == 1 or bool(np.all(np.diff(rows) == 1))):
        return slice(int(rows[0]), int(rows[0]) + n)
    return rows.astype(np.int64, copy=False)


# -- which systems run in a World -------------------------------------------------------------------

_SYSTEMS: weakref.WeakKeyDictionary[Any, list[ArraySystem]] = weakref.WeakKeyDictionary()


def systems_of(world: World) -> list[ArraySystem]:
    """The array systems of `world`, in run order; for a World none were set for, the built-ins' and
    installed packages' (found once)."""
    systems = _SYSTEMS.get(world)
    if systems is None:
        from engine.scripts.registry import Registry

        systems = _SYSTEMS[world] = []
        registry = Registry()
        install_systems(world, registry)
        for message in registry.problems:
            log.warning("%s", message)
        systems = _SYSTEMS[world]
    return systems


def add_system(world: World, system: ArraySystem) -> None:
    """Run `system` in `world` from the next frame on, beside the World's registry systems (by its
    ``order``, then its name). TypeError when its declarations are wrong."""
    problem = check_system(type(system))
    if problem is not None:
        raise TypeError(problem)
    systems = systems_of(world)
    systems.append(system)
    systems.sort(key=_run_order)


def install_systems(world: World, registry: Registry) -> list[str]:
    """Make `world` run the systems of `registry` that may run (a scene folder's only if trusted).
    A system already running under the same id and class is kept. Returns the errors (one
    sentence each: a system that cannot be loaded or whose declarations are wrong)."""
    errors: list[str] = []
    current = {s.name: s for s in _SYSTEMS.get(world, [])}
    chosen: list[ArraySystem] = []
    for info in registry.systems():
        if not info.runs:
            continue
        try:
            cls = info.load()
            held = current.get(info.id)
            if held is not None and type(held) is cls:
                system = held
            else:
                problem = check_system(cls)
                if problem is not None:
                    raise TypeError(problem)
                system = cls()
                system.name = info.id
        except Exception as error:
            errors.append(f"array system {info.id!r} ({info.label}) could not be loaded: {error}")
            continue
        chosen.append(system)
    ids = {info.id for info in registry.systems()}
    chosen.extend(s for s in current.values() if s.name not in ids)  # added in code: kept
    chosen.sort(key=_run_order)
    _SYSTEMS[world] = chosen
    return errors


def _run_order(system: ArraySystem) -> tuple[int, str]:
    return (type(system).order, system.name)
