"""TransformSystem: world matrices from the hierarchy, for what changed only.

The seed recomputes an object's world matrix and those of its children when its local TRS changes.
Here the same happens over the World's TransformStore (engine/components/transform.py):

1. When parent links changed, the live rows are put in parent-first order (``store.order``).
2. One compiled pass walks that order: a row whose parent was recomputed becomes dirty too; a dirty
   row gets ``local = T * R * S`` from its quaternion and scale and ``world = world[parent] @ local``.

A frame where nothing changed costs one flag test. The pass is compiled with numba (LLVM) because no
per-entity Python loop, and no chain of numpy calls, meets the transform bar of docs/benchmarks.md.
"""

from __future__ import annotations

import numba
import numpy as np

from engine.components.transform import NO_PARENT, TransformStore
from engine.world import World


class TransformSystem:
    """Writes ``world.transforms.affine`` for every entity whose TRS or ancestry changed."""

    def process(self, world: World, dt: float) -> None:
        flush(world.transforms)


def flush(store: TransformStore) -> None:
    """Bring every world matrix of `store` up to date; free when nothing is dirty."""
    if store.hierarchy_changed:
        rebuild_order(store)
    if not store.any_dirty:
        store.last_updated = _NO_ROWS
        return
    updated = np.empty(store.order.shape[0], dtype=np.int64)
    count = _propagate(
        store.order, store.parent, store.dirty, store.translation, store.rotation, store.scale,
        store.affine, updated,
    )
    store.any_dirty = False
    store.last_updated = updated[:count]
    store.version += 1


def rebuild_order(store: TransformStore) -> None:
    """Put live rows in parent-first order. Raises ValueError on a dangling parent or a cycle."""
    n = store.count
    alive = store.alive[:n]
    parent = store.parent[:n]
    depth = np.full(n, -1, dtype=np.int64)
    roots = alive & (parent == NO_PARENT)
    depth[roots] = 0
    levels = [np.flatnonzero(roots)]
    pending = alive & ~roots
    safe_parent = np.where(parent == NO_PARENT, 0, parent)
    d = 0
    while pending.any():
        found = pending & (depth[safe_parent] == d)
        if not found.any():
            bad = np.flatnonzero(pending)[:5]
            raise ValueError(f"transform rows {bad.tolist()} have a parent that is gone or lies in a cycle")
        d += 1
        depth[found] = d
        pending &= ~found
        levels.append(np.flatnonzero(found))
    store.order = np.concatenate(levels).astype(np.int64)
    store.hierarchy_changed = False


@numba.njit(cache=True, nogil=True)
def _propagate(
    order: np.ndarray,
    parent: np.ndarray,
    dirty: np.ndarray,
    translation: np.ndarray,
    rotation: np.ndarray,
    scale: np.ndarray,
    affine: np.ndarray,
    updated: np.ndarray,
) -> int:
    """Recompute dirty rows in parent-first `order`, spreading dirtiness to children; clears the
    marks, writes the rows it recomputed into `updated` and returns how many."""
    count = 0
    for k in range(order.shape[0]):
        r = order[k]
        p = parent[r]
        if p >= 0 and dirty[p]:
            dirty[r] = True
        if not dirty[r]:
            continue
        updated[count] = r
        count += 1
        # Rotation matrix of the unit quaternion (w, x, y, z), its columns scaled by S.
        w, x, y, z = rotation[r, 0], rotation[r, 1], rotation[r, 2], rotation[r, 3]
        x2, y2, z2 = x + x, y + y, z + z
        xx, yy, zz = x * x2, y * y2, z * z2
        xy, xz, yz = x * y2, x * z2, y * z2
        wx, wy, wz = w * x2, w * y2, w * z2
        sx, sy, sz = scale[r, 0], scale[r, 1], scale[r, 2]
        l0, l1, l2 = (1.0 - (yy + zz)) * sx, (xy - wz) * sy, (xz + wy) * sz
        l4, l5, l6 = (xy + wz) * sx, (1.0 - (xx + zz)) * sy, (yz - wx) * sz
        l8, l9, l10 = (xz - wy) * sx, (yz + wx) * sy, (1.0 - (xx + yy)) * sz
        l3, l7, l11 = translation[r, 0], translation[r, 1], translation[r, 2]
        out = affine[r]
        if p < 0:
            out[0], out[1], out[2], out[3] = l0, l1, l2, l3
            out[4], out[5], out[6], out[7] = l4, l5, l6, l7
            out[8], out[9], out[10], out[11] = l8, l9, l10, l11
        else:
            pa = affine[p]
            for i in range(3):
                a, b, c, d = pa[4 * i], pa[4 * i + 1], pa[4 * i + 2], pa[4 * i + 3]
                out[4 * i] = a * l0 + b * l4 + c * l8
                out[4 * i + 1] = a * l1 + b * l5 + c * l9
                out[4 * i + 2] = a * l2 + b * l6 + c * l10
                out[4 * i + 3] = a * l3 + b * l7 + c * l11 + d
    # Clear after the walk: children read their parent's mark during it.
    for k in range(count):
        dirty[updated[k]] = False
    return count


_NO_ROWS = np.zeros(0, dtype=np.int64)
