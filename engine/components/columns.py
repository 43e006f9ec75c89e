"""Columnar components: plain numeric data stored one numpy column per field, one row per entity.

A columnar component type is a :class:`Columnar` subclass whose fields are annotated class
attributes with defaults, declared like script parameters (engine/scripts/params.py)::

    class Spin(Columnar):
        speed: float = 45.0                     # -> float32 column (N,)
        axis: glm.vec3 = glm.vec3(0, 1, 0)      # -> float32 column (N, 3)

Kinds and their columns: ``float`` float32 (N,); ``int`` int64 (N,); ``bool`` bool (N,);
``glm.vecN`` float32 (N, n); ``glm.dvecN`` float64 (N, n); ``glm.ivecN`` int32 (N, n). Any other
annotation is a TypeError when the type is first used. An instance (``Spin(speed=90.0)``) is a
plain value holder: :meth:`ColumnStore.add` copies it into the entity's row, :meth:`ColumnStore.get`
reads the row back into a new one. Array systems (engine/systems/arrays.py) read and write the
columns of every matching entity at once.

The rows of one World live in its :class:`ColumnStore`, :func:`columns` (one per World, made on
first use; a destroyed entity's rows are released by a World destroy hook). Like Transform, the
data are not esper components: ``world.get_component(Spin)`` finds nothing; use the store.
"""

from __future__ import annotations

import weakref
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, ClassVar, TypeVar

import numpy as np

from engine.scripts.params import Param, copy_default, declared_params

if TYPE_CHECKING:
    from engine.world import World

C = TypeVar("C", bound="Columnar")

_DTYPES: dict[str, tuple[type, tuple[int, ...]]] = {
    "float": (np.float32, ()),
    "int": (np.int64, ()),
    "bool": (np.bool_, ()),
}
for _n in (2, 3, 4):
    _DTYPES[f"vec{_n}"] = (np.float32, (_n,))
    _DTYPES[f"dvec{_n}"] = (np.float64, (_n,))
    _DTYPES[f"ivec{_n}"] = (np.int32, (_n,))


class Columnar:
    """Base of columnar component types: subclass it and declare fields (see the module docs)."""

    #: The id a scene names the type by (``engine:scripts = ["Spin"]``); defaults to the class name.
    column_id: ClassVar[str] = ""

    def __init__(self, **values: Any) -> None:
        declared = column_fields(type(self))
        for name in values:
            if name not in declared:
                names = ", ".join(declared) or "none"
                raise TypeError(f"{type(self).__name__} has no field {name!r} (fields: {names})")
        for name, f in declared.items():
            setattr(self, name, values[name] if name in values else copy_default(f.param))

    def __repr__(self) -> str:
        body = ", ".join(f"{name}={getattr(self, name)!r}" for name in column_fields(type(self)))
        return f"{type(self).__name__}({body})"


@dataclass(frozen=True, slots=True)
class Field:
    """One field of a columnar type: its column's dtype and per-row shape, and its declaration."""

    name: str
    dtype: Any
    shape: tuple[int, ...]
    param: Param

    @property
    def default(self) -> Any:
        return self.param.default


_FIELDS = "_speculum_columns"


def column_fields(cls: type[Columnar]) -> dict[str, Field]:
    """The fields of columnar type `cls`, in declaration order (cached on the class). TypeError for
    a field whose annotation has no column kind."""
    cached = cls.__dict__.get(_FIELDS)
    if cached is not None:
        return dict(cached)
    out: dict[str, Field] = {}
    for name, param in declared_params(cls, Columnar).items():
        if param.kind not in _DTYPES:
            kinds = "float, int, bool, glm.vecN, glm.dvecN, glm.ivecN"
            raise TypeError(f"{cls.__name__}.{name}: {param.type_label} cannot be a column (kinds: {kinds})")
        dtype, shape = _DTYPES[param.kind]
        out[name] = Field(name, dtype, shape, param)
    setattr(cls, _FIELDS, dict(out))
    return out


def column_id(cls: type[Columnar]) -> str:
    """The id of a columnar type: its ``column_id``, else its class name."""
    return cls.__dict__.get("column_id") or cls.__name__


class ColumnTable:
    """The rows of one columnar type in one World.

    ``table[name]``: the field's column, (capacity, *shape); ``entity`` (capacity,) the row's entity
    (-1 when free); ``alive`` (capacity,). Rows are recycled. ``version`` is bumped whenever a row
    is allocated or released (array systems rebuild their row indices when it changes); writing
    values does not bump it. A column array is replaced when the table grows: index it anew rather
    than keeping it across frames.
    """

    def __init__(self, cls: type[Columnar], capacity: int = 64) -> None:
        self.type = cls
        self.fields = column_fields(cls)
        self.count = 0  # rows ever used: live rows are a subset of range(count)
        self.columns: dict[str, np.ndarray] = {
            name: self._filled(f, capacity) for name, f in self.fields.items()
        }
        self.entity = np.full(capacity, -1, dtype=np.int64)
        self.alive = np.zeros(capacity, dtype=bool)
        self.version = 0
        self._free: list[int] = []
        self._row_of: dict[int, int] = {}

    @staticmethod
    def _filled(f: Field, capacity: int) -> np.ndarray:
        column = np.empty((capacity, *f.shape), dtype=f.dtype)
        column[...] = np.asarray(tuple(f.default) if f.shape else f.default, dtype=f.dtype)
        return column

    def __getitem__(self, name: str) -> np.ndarray:
        return self.columns[name]

    def __len__(self) -> int:
        return len(self._row_of)

    def __contains__(self, entity: int) -> bool:
        return entity in self._row_of

    @property
    def capacity(self) -> int:
        return int(self.entity.shape[0])

    def row_of(self, entity: int) -> int:
        """The row of `entity`; KeyError when it has none."""
        return self._row_of[entity]

    def rows(self) -> np.ndarray:
        """The live rows, ascending."""
        return np.flatnonzero(self.alive[: self.count])

    def set(self, entity: int, value: Columnar) -> int:
        """Write `value` into `entity`'s row, allocating one when it has none; returns the row."""
        row = self._row_of.get(entity)
        if row is None:
            row = self._allocate(entity)
        for name, f in self.fields.items():
            v = getattr(value, name)
            self.columns[name][row] = tuple(v) if f.shape else v
        return row

    def get(self, entity: int) -> Columnar:
        """A new instance holding `entity`'s row (KeyError when it has none)."""
        row = self._row_of[entity]
        values: dict[str, Any] = {}
        for name, f in self.fields.items():
            v = self.columns[name][row]
            values[name] = f.param.vector(*v.tolist()) if f.param.vector is not None else v.item()
        return self.type(**values)

    def release(self, entity: int) -> None:
        """Free `entity`'s row (nothing when it has none)."""
        row = self._row_of.pop(entity, None)
        if row is None:
            return
        self.alive[row] = False
        self.entity[row] = -1
        self._free.append(row)
        self.version += 1

    def _allocate(self, entity: int) -> int:
        if self._free:
            row = self._free.pop()
        else:
            if self.count == self.capacity:
                self._grow()
            row = self.count
            self.count += 1
        self.alive[row] = True
        self.entity[row] = entity
        self._row_of[entity] = row
        self.version += 1
        return row

    def _grow(self) -> None:
        old, new = self.capacity, max(64, self.capacity * 2)
        for name, f in self.fields.items():
            grown = self._filled(f, new)
            grown[:old] = self.columns[name]
            self.columns[name] = grown
        entity = np.full(new, -1, dtype=np.int64)
        entity[:old] = self.entity
        alive = np.zeros(new, dtype=bool)
        alive[:old] = self.alive
        self.entity, self.alive = entity, alive


class ColumnStore:
    """Every columnar row of one World: a :class:`ColumnTable` per type."""

    def __init__(self) -> None:
        self.tables: dict[type[Columnar], ColumnTable] = {}

    def table(self, cls: type[Columnar]) -> ColumnTable:
        """The table of `cls` (made empty on first use)."""
        table = self.tables.get(cls)
        if table is None:
            table = self.tables[cls] = ColumnTable(cls)
        return table

    def add(self, entity: int, *values: Columnar) -> None:
        """Give `entity` a row of each value's type holding it (an existing row is overwritten)."""
        for value in values:
            if not isinstance(value, Columnar):
                raise TypeError(f"{value!r} is not a Columnar component")
            self.table(type(value)).set(entity, value)

    def get(self, entity: int, cls: type[C]) -> C | None:
        """A copy of `entity`'s row of `cls`, or None."""
        table = self.tables.get(cls)
        if table is None or entity not in table:
            return None
        value = table.get(entity)
        assert isinstance(value, cls)
        return value

    def has(self, entity: int, cls: type[Columnar]) -> bool:
        table = self.tables.get(cls)
        return table is not None and entity in table

    def remove(self, entity: int, cls: type[Columnar]) -> None:
        """Drop `entity`'s row of `cls` (nothing when it has none)."""
        table = self.tables.get(cls)
        if table is not None:
            table.release(entity)

    def entity_destroyed(self, world: World, entity: int) -> None:
        """World destroy hook: the entity's rows go."""
        for table in self.tables.values():
            table.release(entity)


_STORES: weakref.WeakKeyDictionary[Any, ColumnStore] = weakref.WeakKeyDictionary()


def columns(world: World) -> ColumnStore:
    """The ColumnStore of `world`, made (and hooked to its entity destruction) on first use. It
    lives as long as the World and is seen by no other World."""
    store = _STORES.get(world)
    if store is None:
        store = _STORES[world] = ColumnStore()
        world.destroy_hooks.append(store.entity_destroyed)
    return store


def existing_columns(world: World) -> ColumnStore | None:
    """The ColumnStore of `world` if one was made, else None (never makes one)."""
    return _STORES.get(world)
