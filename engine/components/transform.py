"""Transform: an entity's local translation, rotation and scale relative to its parent.

Transforms are the one component stored by column: every entity's TRS, parent link and world matrix
live in the numpy arrays of its World's :class:`TransformStore`, so that TransformSystem can compose
ten thousand of them in a few vectorised numpy calls instead of a Python loop. The
:class:`Transform` object an entity carries is a handle on one row of that store; its properties
read and write the row and mark it dirty. Values come out as pyglm copies: assign to change them
(``t.translation = glm.vec3(1, 2, 3)``; ``t.translation.x += 1`` changes only the copy).

Layout: one array per field, one row per transform, float32 like the GPU that consumes it:
``translation`` (capacity, 3), ``rotation`` (capacity, 4) as (w, x, y, z), ``scale`` (capacity, 3),
``affine`` (capacity, 12): the top three rows of the 4x4 world matrix, row-major
(``affine[row, 4 * i + j] = W[i, j]``; the bottom row is always 0 0 0 1).

Conventions: matrices are the mathematical ones (column vectors, ``p_world = W @ p_local``);
``local = T * R * S``; ``world = world(parent) @ local``; quaternions are (w, x, y, z), as glm.quat
and Gf.Quat take them; lengths are metres of the scene.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from pyglm import glm

Vec3Like = Any  # glm.vec3, or any sequence of three numbers
QuatLike = Any  # glm.quat, or any sequence (w, x, y, z)

NO_PARENT = -1


class TransformStore:
    """Columnar storage of all transforms of one World.

    Rows are handed out by :meth:`allocate` and recycled by :meth:`release`. TransformSystem reads
    ``dirty`` and ``hierarchy_changed`` and writes ``affine``; nothing else writes ``affine``.
    """

    def __init__(self, capacity: int = 64) -> None:
        self.count = 0  # rows ever used: live rows are a subset of range(count)
        self.translation = np.zeros((capacity, 3), dtype=np.float32)
        self.rotation = np.zeros((capacity, 4), dtype=np.float32)
        self.scale = np.ones((capacity, 3), dtype=np.float32)
        self.parent = np.full(capacity, NO_PARENT, dtype=np.int64)
        self.affine = np.zeros((capacity, 12), dtype=np.float32)
        self.alive = np.zeros(capacity, dtype=bool)
        self.dirty = np.zeros(capacity, dtype=bool)
        self.entity = np.full(capacity, -1, dtype=np.int64)
        self.any_dirty = False
        # Set when a parent link changes or rows come and go; TransformSystem then rebuilds `levels`.
        self.hierarchy_changed = True
        # Live rows in parent-first order (roots, then depth 1, ...); kept by TransformSystem.
        self.order = np.zeros(0, dtype=np.int64)
        # Rows whose world matrix the last flush rewrote (for the renderer's uploads).
        self.last_updated = np.zeros(0, dtype=np.int64)
        # Bumped by every flush that changed a world matrix.
        self.version = 0
        self._free: list[int] = []
        self._row_of_entity: dict[int, int] = {}

    # -- rows ---------------------------------------------------------------------------------

    @property
    def capacity(self) -> int:
        return int(self.parent.shape[0])

    def _grow(self) -> None:
        old, new = self.capacity, self.capacity * 2

        def grow(a: np.ndarray, fill: float | int | bool) -> np.ndarray:
            out = np.full((new, *a.shape[1:]), fill, dtype=a.dtype)
            out[:old] = a
            return out

        self.translation = grow(self.translation, 0.0)
        self.rotation = grow(self.rotation, 0.0)
        self.scale = grow(self.scale, 1.0)
        self.parent = grow(self.parent, NO_PARENT)
        self.affine = grow(self.affine, 0.0)
        self.alive = grow(self.alive, False)
        self.dirty = grow(self.dirty, False)
        self.entity = grow(self.entity, -1)

    def allocate(
        self,
        entity: int,
        translation: Vec3Like = (0.0, 0.0, 0.0),
        rotation: QuatLike = (1.0, 0.0, 0.0, 0.0),
        scale: Vec3Like = (1.0, 1.0, 1.0),
        parent: int | None = None,
    ) -> Transform:
        """A new row for `entity`, child of entity `parent` (None: a root)."""
        if self._free:
            row = self._free.pop()
        else:
            if self.count == self.capacity:
                self._grow()
            row = self.count
            self.count += 1
        self.alive[row] = True
        self.entity[row] = entity
        self._row_of_entity[entity] = row
        self.translation[row] = _vec3(translation)
        self.rotation[row] = _quat(rotation)
        self.scale[row] = _vec3(scale)
        self.parent[row] = NO_PARENT if parent is None else self.row_of(parent)
        self.affine[row] = _IDENTITY_AFFINE
        self.mark_dirty(row)
        self.hierarchy_changed = True
        return Transform(self, row)

    def allocate_many(
        self, translation: np.ndarray, rotation: np.ndarray, scale: np.ndarray, parents: np.ndarray
    ) -> list[Transform]:
        """Rows for N new transforms at once, as N calls of :meth:`allocate` would make them
        (recycled rows first, the same float32 values), with no entity yet: :meth:`assign` names
        them. translation (N, 3), rotation (N, 4) (w, x, y, z), scale (N, 3); parents (N,): the row
        of each one's parent, or NO_PARENT. ValueError (nothing allocated) for a rotation that
        cannot be normalised."""
        n = len(parents)
        q = np.asarray(rotation, dtype=np.float64).reshape(n, 4)
        w, x, y, z = q[:, 0], q[:, 1], q[:, 2], q[:, 3]
        norm = np.sqrt(w * w + x * x + y * y + z * z)  # in _quat's order, so the same bits
        bad = (norm == 0.0) | ~np.isfinite(norm)
        if bad.any():
            first = int(np.flatnonzero(bad)[0])
            raise ValueError(f"rotation quaternion {tuple(float(c) for c in q[first])} cannot be normalised")
        reused = [self._free.pop() for _ in range(min(n, len(self._free)))]
        fresh = n - len(reused)
        while self.count + fresh > self.capacity:
            self._grow()
        rows = np.array(reused + list(range(self.count, self.count + fresh)), dtype=np.int64)
        self.count += fresh
        self.alive[rows] = True
        self.entity[rows] = -1
        self.translation[rows] = np.asarray(translation, dtype=np.float64).reshape(n, 3)
        self.rotation[rows] = q / norm[:, None]
        self.scale[rows] = np.asarray(scale, dtype=np.float64).reshape(n, 3)
        self.parent[rows] = parents
        self.affine[rows] = _IDENTITY_AFFINE
        self.dirty[rows] = True
        self.any_dirty = True
        self.hierarchy_changed = True
        return [Transform(self, int(row)) for row in rows]

    def assign(self, row: int, entity: int) -> None:
        """Name the entity of a row :meth:`allocate_many` made."""
        self.entity[row] = entity
        self._row_of_entity[entity] = row

    def release(self, row: int) -> None:
        """Free a row. Its children must have been released or reparented first."""
        self.alive[row] = False
        self.dirty[row] = False
        self.parent[row] = NO_PARENT
        del self._row_of_entity[int(self.entity[row])]
        self.entity[row] = -1
        self._free.append(row)
        self.hierarchy_changed = True

    def row_of(self, entity: int) -> int:
        """The row of `entity`; KeyError when it has no transform."""
        return self._row_of_entity[entity]

    def world_matrix(self, row: int) -> np.ndarray:
        """(4, 4) float64 world matrix of `row` as of the last TransformSystem flush."""
        m = np.eye(4)
        m[:3, :] = self.affine[row].reshape(3, 4)
        return m

    def world_matrices(self, rows: np.ndarray) -> np.ndarray:
        """(N, 4, 4) float32 world matrices of `rows`, for batched uploads."""
        n = len(rows)
        out = np.zeros((n, 4, 4), dtype=np.float32)
        out[:, :3, :] = self.affine[rows].reshape(n, 3, 4)
        out[:, 3, 3] = 1.0
        return out

    def mark_dirty(self, row: int) -> None:
        self.dirty[row] = True
        self.any_dirty = True

    def children(self, row: int) -> np.ndarray:
        """Rows whose parent is `row`."""
        n = self.count
        return np.flatnonzero((self.parent[:n] == row) & self.alive[:n])

    def is_ancestor(self, ancestor: int, row: int) -> bool:
        """Whether `ancestor` is `row` or one of its ancestors."""
        while row != NO_PARENT:
            if row == ancestor:
                return True
            row = int(self.parent[row])
        return False


_IDENTITY_AFFINE = np.eye(4, dtype=np.float32)[:3].reshape(12)


def _vec3(v: Vec3Like) -> tuple[float, float, float]:
    x, y, z = (float(c) for c in v)
    return (x, y, z)


def _quat(q: QuatLike) -> tuple[float, float, float, float]:
    """(w, x, y, z) normalised; ValueError for a zero quaternion."""
    if isinstance(q, glm.quat):
        w, x, y, z = q.w, q.x, q.y, q.z
    else:
        w, x, y, z = (float(c) for c in q)
    norm = math.sqrt(w * w + x * x + y * y + z * z)
    if norm == 0.0 or not math.isfinite(norm):
        raise ValueError(f"rotation quaternion {(w, x, y, z)} cannot be normalised")
    return (w / norm, x / norm, y / norm, z / norm)


@dataclass(slots=True, eq=False)
class Transform:
    """Handle on one entity's row of its World's TransformStore.

    translation: (3,) metres, in the parent's space. rotation: unit quaternion (w, x, y, z).
    scale: (3,) factors along the local axes, may be non-uniform. parent: entity id, or None.
    world_matrix: (4, 4) local-to-world, written by TransformSystem (read-only here).
    """

    store: TransformStore
    row: int

    @property
    def translation(self) -> glm.vec3:
        return glm.vec3(*self.store.translation[self.row].tolist())

    @translation.setter
    def translation(self, value: Vec3Like) -> None:
        self.store.translation[self.row] = _vec3(value)
        self.store.mark_dirty(self.row)

    @property
    def rotation(self) -> glm.quat:
        w, x, y, z = self.store.rotation[self.row].tolist()
        return glm.quat(w, x, y, z)

    @rotation.setter
    def rotation(self, value: QuatLike) -> None:
        self.store.rotation[self.row] = _quat(value)
        self.store.mark_dirty(self.row)

    @property
    def scale(self) -> glm.vec3:
        return glm.vec3(*self.store.scale[self.row].tolist())

    @scale.setter
    def scale(self, value: Vec3Like) -> None:
        self.store.scale[self.row] = _vec3(value)
        self.store.mark_dirty(self.row)

    @property
    def parent(self) -> int | None:
        p = int(self.store.parent[self.row])
        return None if p == NO_PARENT else int(self.store.entity[p])

    @parent.setter
    def parent(self, entity: int | None) -> None:
        """Reparent, keeping the local TRS (so the world pose follows the new parent)."""
        store = self.store
        new = NO_PARENT if entity is None else store.row_of(entity)
        if new != NO_PARENT and store.is_ancestor(self.row, new):
            raise ValueError(f"cannot parent entity {int(store.entity[self.row])} under its own descendant")
        store.parent[self.row] = new
        store.hierarchy_changed = True
        store.mark_dirty(self.row)

    @property
    def entity(self) -> int:
        return int(self.store.entity[self.row])

    @property
    def world_matrix(self) -> np.ndarray:
        """(4, 4) float64 local-to-world matrix as of the last TransformSystem flush (a copy)."""
        return self.store.world_matrix(self.row)

    @property
    def world_position(self) -> glm.vec3:
        a = self.store.affine[self.row]
        return glm.vec3(float(a[3]), float(a[7]), float(a[11]))

    def set_trs(self, translation: Vec3Like, rotation: QuatLike, scale: Vec3Like) -> None:
        """Set all three at once (one dirty mark)."""
        self.store.translation[self.row] = _vec3(translation)
        self.store.rotation[self.row] = _quat(rotation)
        self.store.scale[self.row] = _vec3(scale)
        self.store.mark_dirty(self.row)
