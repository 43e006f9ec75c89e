"""GPU copies of the World's meshes, keyed by mesh key (World.meshes), and of instance matrices.

An entry is re-uploaded when the MeshData object under its key is replaced or its ``version`` is
bumped, and released when its key leaves the World (:meth:`MeshCache.prune`). Vertex attributes
live in one buffer each (positions, normals, uvs, tangents), so a program binds exactly those it
declares; a mesh is uploaded once however many entities and instancers draw it.

Instance matrices (PointInstances batches) live in :class:`InstanceCache`, one buffer per batch,
re-uploaded when the batch's version changes and released when a frame no longer draws it. The
instances of a batch are sorted by the sign of their determinant, so that mirrored copies are
drawn as a second range with the opposite winding (and culled correctly).
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field

import moderngl
import numpy as np

from engine.components.render import MeshData

#: shader input name -> (MeshData field, components)
ATTRIBUTES: dict[str, tuple[str, int]] = {
    "in_position": ("positions", 3),
    "in_normal": ("normals", 3),
    "in_uv": ("uvs", 2),
    "in_tangent": ("tangents", 4),
    "in_color": ("colors", 4),
}
#: The per-instance matrix attribute (mat4, four locations, one step per instance).
INSTANCE_ATTRIBUTE = "in_instance"


@dataclass(slots=True, eq=False)
class GpuMesh:
    """One uploaded mesh. count: number of indices (3 per triangle); 0 for an empty mesh.

    bounds: (2, 3) float64 object-space box (min, max corner) of the positions.
    """

    source: MeshData
    version: int
    count: int
    bounds: np.ndarray = field(default_factory=lambda: np.zeros((2, 3)))
    buffers: dict[str, moderngl.Buffer] = field(default_factory=dict)
    index: moderngl.Buffer | None = None
    # (id(program), instance buffer glo) -> (program, vertex array); holding the program keeps its id unique
    _vaos: dict[tuple[int, int], tuple[moderngl.Program, moderngl.VertexArray]] = field(default_factory=dict)

    @property
    def has_uvs(self) -> bool:
        return "uvs" in self.buffers

    @property
    def has_tangents(self) -> bool:
        return "tangents" in self.buffers

    @property
    def has_colors(self) -> bool:
        return "colors" in self.buffers

    def vertex_array(
        self, ctx: moderngl.Context, program: moderngl.Program, instances: moderngl.Buffer | None = None
    ) -> moderngl.VertexArray:
        """A vertex array binding this mesh's buffers (and `instances`, the per-instance matrices)
        to `program`'s inputs, cached per (program, instance buffer)."""
        key = (id(program), instances.glo if instances is not None else 0)
        cached = self._vaos.get(key)
        if cached is not None:
            return cached[1]
        content: list[tuple[moderngl.Buffer, str, str]] = []
        for name, (attr, components) in ATTRIBUTES.items():
            if program.get(name, None) is not None:
                if attr not in self.buffers:
                    raise ValueError(f"the shader reads {name} but the mesh has no {attr}")
                content.append((self.buffers[attr], f"{components}f", name))
        if program.get(INSTANCE_ATTRIBUTE, None) is not None:
            if instances is None:
                raise ValueError(f"the shader reads {INSTANCE_ATTRIBUTE} but no instance buffer was given")
            content.append((instances, "16f/i", INSTANCE_ATTRIBUTE))
        vao = ctx.vertex_array(program, content, index_buffer=self.index, index_element_size=4)
        self._vaos[key] = (program, vao)
        return vao

    def forget_instances(self, buffer: moderngl.Buffer) -> None:
        """Release the vertex arrays that bind `buffer` (before it is released)."""
        for key in [k for k in self._vaos if k[1] == buffer.glo]:
            self._vaos.pop(key)[1].release()

    def release(self) -> None:
        for _program, vao in self._vaos.values():
            vao.release()
        self._vaos.clear()
        for buffer in self.buffers.values():
            buffer.release()
        self.buffers.clear()
        if self.index is not None:
            self.index.release()
            self.index = None


class MeshCache:
    """MeshData -> GpuMesh by key, on `ctx`."""

    def __init__(self, ctx: moderngl.Context) -> None:
        self.ctx = ctx
        self._entries: dict[str, GpuMesh] = {}
        #: How many uploads happened (first uploads and re-uploads), for tests and stats.
        self.uploads = 0

    def get(self, key: str, mesh: MeshData) -> GpuMesh:
        """The GPU mesh for `key`, uploading `mesh` if it is new, another object, or of a new version."""
        entry = self._entries.get(key)
        if entry is not None and entry.source is mesh and entry.version == mesh.version:
            return entry
        if entry is not None:
            entry.release()
        entry = self._upload(key, mesh)
        self._entries[key] = entry
        return entry

    def prune(self, live: Iterable[str]) -> list[str]:
        """Release the entries whose key is not in `live`; returns the released keys."""
        keep = set(live)
        gone = [key for key in self._entries if key not in keep]
        for key in gone:
            self._entries.pop(key).release()
        return gone

    def keys(self) -> list[str]:
        return list(self._entries)

    def forget_instances(self, buffer: moderngl.Buffer) -> None:
        """Release every vertex array that binds instance buffer `buffer`."""
        for entry in self._entries.values():
            entry.forget_instances(buffer)

    def __contains__(self, key: str) -> bool:
        return key in self._entries

    def __len__(self) -> int:
        return len(self._entries)

    def release(self) -> None:
        for entry in self._entries.values():
            entry.release()
        self._entries.clear()

    def _upload(self, key: str, mesh: MeshData) -> GpuMesh:
        positions = _array(key, "positions", mesh.positions, 3, np.float32)
        n = positions.shape[0]
        arrays = {"positions": positions, "normals": _array(key, "normals", mesh.normals, 3, np.float32)}
        if mesh.uvs is not None:
            arrays["uvs"] = _array(key, "uvs", mesh.uvs, 2, np.float32)
        if mesh.tangents is not None:
            arrays["tangents"] = _array(key, "tangents", mesh.tangents, 4, np.float32)
        if mesh.colors is not None:
            arrays["colors"] = _array(key, "colors", mesh.colors, 4, np.float32)
        for name, a in arrays.items():
            if a.shape[0] != n:
                raise ValueError(f"mesh {key!r}: {name} has {a.shape[0]} rows, positions has {n}")
        indices = _array(key, "indices", mesh.indices, 3, np.uint32)
        if indices.size and int(indices.max()) >= n:
            raise ValueError(f"mesh {key!r}: index {int(indices.max())} out of range for {n} vertices")
        self.uploads += 1
        entry = GpuMesh(mesh, mesh.version, int(indices.size))
        if entry.count == 0 or n == 0:
            entry.count = 0
            return entry
        entry.bounds = np.stack([positions.min(axis=0), positions.max(axis=0)]).astype(np.float64)
        entry.buffers = {name: self.ctx.buffer(a.tobytes()) for name, a in arrays.items()}
        entry.index = self.ctx.buffer(indices.tobytes())
        return entry


def _array(key: str, name: str, a: np.ndarray, columns: int, dtype: type[np.generic]) -> np.ndarray:
    out = np.ascontiguousarray(a, dtype=dtype)
    if out.size == 0:
        return out.reshape(0, columns)
    if out.ndim == 1 and out.size % columns == 0:
        out = out.reshape(-1, columns)
    if out.ndim != 2 or out.shape[1] != columns:
        raise ValueError(f"mesh {key!r}: {name} must be (N, {columns}), got shape {np.shape(a)}")
    return out


@dataclass(slots=True, eq=False)
class GpuInstances:
    """One batch's instance matrices on the GPU.

    buffer: the instances with a positive determinant, (positive, 16) float32, a column-major mat4
    each; mirrored: the others (count - positive); None where there are none. count: instances kept
    (degenerate ones are dropped). max_scale: the largest axis scale of any instance.
    origins: (count, 3) float64 instance origins in the entity's space (for bounds).
    """

    source: np.ndarray
    version: int
    buffer: moderngl.Buffer | None
    mirrored: moderngl.Buffer | None
    count: int
    positive: int
    max_scale: float
    origins: np.ndarray


class InstanceCache:
    """Per-batch instance buffers keyed by Draw.instance_key, on `ctx`; vertex arrays of `meshes`
    that bind a buffer are released with it."""

    def __init__(self, ctx: moderngl.Context, meshes: MeshCache) -> None:
        self.ctx = ctx
        self.meshes = meshes
        self._entries: dict[str, GpuInstances] = {}
        self._seen: set[str] = set()
        #: How many uploads happened, for tests and stats.
        self.uploads = 0

    def get(self, key: str, matrices: np.ndarray, version: int) -> GpuInstances:
        """The buffer of batch `key`, uploading `matrices` ((N, 4, 4) instance-to-entity) when new."""
        self._seen.add(key)
        entry = self._entries.get(key)
        if entry is not None and entry.source is matrices and entry.version == version:
            return entry
        if entry is not None:
            self._release(entry)
        m = np.asarray(matrices, dtype=np.float64).reshape(-1, 4, 4)
        det = np.linalg.det(m[:, :3, :3]) if len(m) else np.zeros(0)
        keep = np.isfinite(det) & (np.abs(det) > 1e-30)
        m, det = m[keep], det[keep]
        self.uploads += 1
        buffers = []
        for part in (m[det > 0], m[det < 0]):
            columns = np.ascontiguousarray(part.transpose(0, 2, 1), dtype=np.float32)  # GL mat4: column-major
            buffers.append(self.ctx.buffer(columns.tobytes()) if len(part) else None)
        scale = float(np.sqrt((m[:, :3, :3] ** 2).sum(axis=1)).max()) if len(m) else 0.0
        positive = int((det > 0).sum())
        entry = GpuInstances(matrices, version, buffers[0], buffers[1], len(m), positive, scale, m[:, :3, 3].copy())
        self._entries[key] = entry
        return entry

    def end_frame(self) -> list[str]:
        """Release the batches not drawn since the last call; returns their keys."""
        gone = [key for key in self._entries if key not in self._seen]
        for key in gone:
            self._release(self._entries.pop(key))
        self._seen.clear()
        return gone

    def _release(self, entry: GpuInstances) -> None:
        for buffer in (entry.buffer, entry.mirrored):
            if buffer is not None:
                self.meshes.forget_instances(buffer)
                buffer.release()

    def __len__(self) -> int:
        return len(self._entries)

    def release(self) -> None:
        for entry in self._entries.values():
            self._release(entry)
        self._entries.clear()
