"""GPU copies of the World's meshes, keyed by mesh key (World.meshes).

An entry is re-uploaded when the MeshData object under its key is replaced or its ``version`` is
bumped, and released when its key leaves the World (:meth:`MeshCache.prune`). Vertex attributes
live in one buffer each (positions, normals, uvs), so a program binds exactly those it declares.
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
}


@dataclass(slots=True, eq=False)
class GpuMesh:
    """One uploaded mesh. count: number of indices (3 per triangle); 0 for an empty mesh."""

    source: MeshData
    version: int
    count: int
    buffers: dict[str, moderngl.Buffer] = field(default_factory=dict)
    index: moderngl.Buffer | None = None
    _vao: moderngl.VertexArray | None = None
    _vao_program: moderngl.Program | None = None

    def vertex_array(self, ctx: moderngl.Context, program: moderngl.Program) -> moderngl.VertexArray:
        """A vertex array binding this mesh's buffers to `program`'s inputs (rebuilt when it changes)."""
        if self._vao is None or self._vao_program is not program:
            if self._vao is not None:
                self._vao.release()
            content = []
            for name, (attr, components) in ATTRIBUTES.items():
                if program.get(name, None) is not None:
                    if attr not in self.buffers:
                        raise ValueError(f"the shader reads {name} but the mesh has no {attr}")
                    content.append((self.buffers[attr], f"{components}f", name))
            self._vao = ctx.vertex_array(program, content, index_buffer=self.index, index_element_size=4)
            self._vao_program = program
        return self._vao

    def release(self) -> None:
        if self._vao is not None:
            self._vao.release()
            self._vao = None
            self._vao_program = None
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
