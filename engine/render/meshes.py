"""GPU copies of the World's meshes, keyed by mesh key (World.meshes), and of instance matrices.

An entry is re-uploaded when the MeshData object under its key is replaced or its ``version`` is
bumped, and released when its key leaves the World (:meth:`MeshCache.prune`). Vertex attributes
live in one buffer each (positions, normals, uvs, tangents), so a program binds exactly those it
declares; a mesh is uploaded once however many entities and instancers draw it.

Instance matrices (PointInstances batches) live in :class:`InstanceCache`, one buffer per batch,
re-uploaded when the batch's version changes and released when a frame no longer draws it. The
instances of a batch are sorted by the sign of their determinant, so that mirrored copies are
drawn as a second range with the opposite winding (and culled correctly).

Skins (:class:`SkinCache`, ``MeshCache.skins``): a Skin's joint indices and weights are two more
vertex buffers (``in_joints`` ivec4, ``in_weights`` vec4), uploaded when the Skin object under its
key changes, and its joints a storage buffer (binding :data:`SKIN_BINDING`, std430, one
:data:`JOINT_FLOATS`-float record a joint: the linear-blend matrix ``skinning * geomBind``, the
dual quaternion of the skinning transform's rigid part, and ``scale * geomBind``, column-major),
rewritten when ``Skin.version`` changes (shaders/common/skinning.glsl reads it).

For the G-buffer's motion vectors both caches keep what the previous frame drew: a batch whose
matrices changed keeps its previous buffers (``GpuInstances.previous``, the vertex attribute
:data:`PREVIOUS_INSTANCE_ATTRIBUTE`) as long as its instances line up one to one (same count, same
ones dropped and mirrored; else the current ones stand in), and a skin its previous joint records
(binding :data:`SKIN_PREVIOUS_BINDING`). "Previous" is the state at the first use of the frame
before: a batch or skin that did not change this frame is its own previous.
"""

from __future__ import annotations

import logging
from collections.abc import Iterable
from dataclasses import dataclass, field

import moderngl
import numpy as np

from engine.components.render import MeshData, Skin

log = logging.getLogger(__name__)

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
#: The same matrix as the previous frame drew it (the G-buffer's motion vectors).
PREVIOUS_INSTANCE_ATTRIBUTE = "in_previous_instance"
#: The skinning attributes (Skin.joints, Skin.weights) -> format.
SKIN_ATTRIBUTES = {"in_joints": "4i", "in_weights": "4f"}
#: Storage buffer binding of the joint records (shaders/common/skinning.glsl).
SKIN_BINDING = 8
#: Storage buffer binding of the previous frame's joint records (the G-buffer's motion vectors).
SKIN_PREVIOUS_BINDING = 9
#: Floats per joint record: mat4 linear-blend matrix, vec4 real and vec4 dual quaternion, mat4 scale.
JOINT_FLOATS = 40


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
    # (id(program), instance buffer glo, skin joints glo, previous instance buffer glo) -> (program,
    # vertex array); holding the program keeps its id unique
    _vaos: dict[tuple[int, int, int, int], tuple[moderngl.Program, moderngl.VertexArray]] = field(
        default_factory=dict)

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
        self, ctx: moderngl.Context, program: moderngl.Program, instances: moderngl.Buffer | None = None,
        skin: GpuSkin | None = None, previous: moderngl.Buffer | None = None,
    ) -> moderngl.VertexArray:
        """A vertex array binding this mesh's buffers (and `instances`, the per-instance matrices;
        `previous`, the same as the previous frame drew them, `instances` when None; `skin`, the
        joint influences) to `program`'s inputs, cached per (program, instance buffer, skin buffers,
        previous instance buffer)."""
        if program.get(PREVIOUS_INSTANCE_ATTRIBUTE, None) is None or previous is None:
            previous = instances
        key = (id(program), instances.glo if instances is not None else 0, skin.joints.glo if skin is not None else 0,
               previous.glo if previous is not None and previous is not instances else 0)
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
        if program.get(PREVIOUS_INSTANCE_ATTRIBUTE, None) is not None:
            assert previous is not None
            content.append((previous, "16f/i", PREVIOUS_INSTANCE_ATTRIBUTE))
        for name, fmt in SKIN_ATTRIBUTES.items():
            if program.get(name, None) is not None:
                if skin is None:
                    raise ValueError(f"the shader reads {name} but no skin was given")
                content.append((skin.joints if name == "in_joints" else skin.weights, fmt, name))
        vao = ctx.vertex_array(program, content, index_buffer=self.index, index_element_size=4)
        self._vaos[key] = (program, vao)
        return vao

    def forget_instances(self, buffer: moderngl.Buffer) -> None:
        """Release the vertex arrays that bind `buffer` (before it is released)."""
        for key in [k for k in self._vaos if buffer.glo in (k[1], k[3])]:
            self._vaos.pop(key)[1].release()

    def forget_skin(self, joints: moderngl.Buffer) -> None:
        """Release the vertex arrays that bind skin joint buffer `joints` (before it is released)."""
        for key in [k for k in self._vaos if k[2] == joints.glo]:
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
        #: The skins drawn with these meshes.
        self.skins = SkinCache(ctx, self)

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
        self.skins.release()
        for entry in self._entries.values():
            entry.release()
        self._entries.clear()

    def forget_skin(self, joints: moderngl.Buffer) -> None:
        """Release every vertex array that binds skin joint buffer `joints`."""
        for entry in self._entries.values():
            entry.forget_skin(joints)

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
    previous, previous_mirrored: `buffer` and `mirrored` as the previous frame drew them, or None
    when they are the same (or do not line up with these instances). kept: (N,) bool, the source
    rows kept; mirror: (N,) bool, the source rows drawn mirrored.
    """

    source: np.ndarray
    version: int
    buffer: moderngl.Buffer | None
    mirrored: moderngl.Buffer | None
    count: int
    positive: int
    max_scale: float
    origins: np.ndarray
    previous: moderngl.Buffer | None = None
    previous_mirrored: moderngl.Buffer | None = None
    kept: np.ndarray | None = None
    mirror: np.ndarray | None = None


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
        """The buffer of batch `key`, uploading `matrices` ((N, 4, 4) instance-to-entity) when new.
        The first call of a frame also moves the previous frame's buffers to ``previous`` (see the
        module docstring)."""
        first = key not in self._seen
        self._seen.add(key)
        entry = self._entries.get(key)
        if entry is not None and entry.source is matrices and entry.version == version:
            if first:
                self._release_previous(entry)  # unchanged since the last frame: its own previous
            return entry
        if entry is not None and not first:  # a second change in one frame: the previous frame's stays
            previous = (entry.previous, entry.previous_mirrored)
            entry.previous = entry.previous_mirrored = None
        elif entry is not None:
            self._release_previous(entry)
            previous = (entry.buffer, entry.mirrored)
            entry.buffer = entry.mirrored = None
        else:
            previous = (None, None)
        new = self._upload(matrices, version)
        if entry is not None:
            self._release(entry)
            lines_up = entry.kept is not None and entry.mirror is not None and new.kept is not None \
                and new.mirror is not None and np.array_equal(entry.kept, new.kept) \
                and np.array_equal(entry.mirror, new.mirror)
            if lines_up:
                new.previous, new.previous_mirrored = previous
            else:
                for buffer in previous:
                    if buffer is not None:
                        self.meshes.forget_instances(buffer)
                        buffer.release()
        self._entries[key] = new
        return new

    def _upload(self, matrices: np.ndarray, version: int) -> GpuInstances:
        m = np.asarray(matrices, dtype=np.float64).reshape(-1, 4, 4)
        det = np.linalg.det(m[:, :3, :3]) if len(m) else np.zeros(0)
        keep = np.isfinite(det) & (np.abs(det) > 1e-30)
        mirror = keep & (det < 0)
        m, det = m[keep], det[keep]
        self.uploads += 1
        buffers = []
        for part in (m[det > 0], m[det < 0]):
            columns = np.ascontiguousarray(part.transpose(0, 2, 1), dtype=np.float32)  # GL mat4: column-major
            buffers.append(self.ctx.buffer(columns.tobytes()) if len(part) else None)
        scale = float(np.sqrt((m[:, :3, :3] ** 2).sum(axis=1)).max()) if len(m) else 0.0
        positive = int((det > 0).sum())
        return GpuInstances(matrices, version, buffers[0], buffers[1], len(m), positive, scale, m[:, :3, 3].copy(),
                            kept=keep, mirror=mirror)

    def end_frame(self) -> list[str]:
        """Release the batches not drawn since the last call; returns their keys."""
        gone = [key for key in self._entries if key not in self._seen]
        for key in gone:
            self._release(self._entries.pop(key))
        self._seen.clear()
        return gone

    def _release(self, entry: GpuInstances) -> None:
        self._release_previous(entry)
        for buffer in (entry.buffer, entry.mirrored):
            if buffer is not None:
                self.meshes.forget_instances(buffer)
                buffer.release()
        entry.buffer = entry.mirrored = None

    def _release_previous(self, entry: GpuInstances) -> None:
        for buffer in (entry.previous, entry.previous_mirrored):
            if buffer is not None:
                self.meshes.forget_instances(buffer)
                buffer.release()
        entry.previous = entry.previous_mirrored = None

    def __len__(self) -> int:
        return len(self._entries)

    def release(self) -> None:
        for entry in self._entries.values():
            self._release(entry)
        self._entries.clear()


@dataclass(slots=True, eq=False)
class GpuSkin:
    """One skin on the GPU. joints, weights: the (N, 4) influence vertex buffers; buffer: the joint
    records (storage buffer); version: the Skin.version they hold. previous: the records the
    previous frame drew, or None when they are `buffer`'s."""

    source: Skin
    version: int
    joints: moderngl.Buffer
    weights: moderngl.Buffer
    buffer: moderngl.Buffer
    previous: moderngl.Buffer | None = None

    def bind(self) -> None:
        """Bind the joint records to SKIN_BINDING for the next draws."""
        self.buffer.bind_to_storage_buffer(SKIN_BINDING)

    def bind_previous(self, current: bool = False) -> None:
        """Bind the previous frame's joint records (this frame's with `current`) to
        SKIN_PREVIOUS_BINDING for the next draws."""
        previous = self.previous if self.previous is not None and not current else self.buffer
        previous.bind_to_storage_buffer(SKIN_PREVIOUS_BINDING)

    def release(self) -> None:
        for buffer in (self.joints, self.weights, self.buffer, self.previous):
            if buffer is not None:
                buffer.release()
        self.previous = None


def joint_records(skin: Skin) -> np.ndarray:
    """(J, JOINT_FLOATS) float32 the storage buffer's records of `skin` (see the module docstring)."""
    from engine.scene.skel import dual_quaternions

    matrices = np.asarray(skin.matrices, dtype=np.float64).reshape(-1, 4, 4)
    bind = np.asarray(skin.geom_bind, dtype=np.float64)
    out = np.zeros((len(matrices), JOINT_FLOATS), dtype=np.float32)
    out[:, :16] = (matrices @ bind).transpose(0, 2, 1).reshape(-1, 16)  # column-major for GLSL
    if skin.dual_quaternion and len(matrices):
        real, dual, scale = dual_quaternions(matrices)
        pre = np.tile(np.eye(4), (len(matrices), 1, 1))
        pre[:, :3, :3] = scale
        out[:, 16:20] = real
        out[:, 20:24] = dual
        out[:, 24:40] = (pre @ bind).transpose(0, 2, 1).reshape(-1, 16)
    return out


class SkinCache:
    """Skin -> GpuSkin by Skin.key, on `ctx`; vertex arrays of `meshes` binding a skin's buffers are
    released with them. Entries not drawn since the last :meth:`end_frame` are released there."""

    def __init__(self, ctx: moderngl.Context, meshes: MeshCache) -> None:
        self.ctx = ctx
        self.meshes = meshes
        self._entries: dict[str, GpuSkin] = {}
        self._seen: set[str] = set()
        self._warned: set[str] = set()
        #: How many joint buffer writes happened (first uploads and pose changes), for tests and stats.
        self.writes = 0

    def get(self, skin: Skin, vertices: int) -> GpuSkin | None:
        """The GPU copy of `skin`, its joints rewritten when its version changed; None when its
        influences do not fit the `vertices` of the mesh drawn (the mesh is then drawn unskinned)."""
        key = skin.key or f"#{id(skin)}"
        first = key not in self._seen
        self._seen.add(key)
        entry = self._entries.get(key)
        joints = np.asarray(skin.joints)
        if joints.shape != (vertices, 4) or np.shape(skin.weights) != (vertices, 4) or not len(skin.matrices):
            if key not in self._warned:
                self._warned.add(key)
                log.warning("%s: its skin's influences (%s) do not fit the mesh's %d vertices; drawn unskinned",
                            key, "x".join(map(str, joints.shape)), vertices)
            return None
        if entry is not None and entry.source is not skin:
            self._release(self._entries.pop(key))
            entry = None
        if entry is None:
            records = joint_records(skin)
            entry = GpuSkin(
                skin, skin.version,
                self.ctx.buffer(np.ascontiguousarray(joints, dtype=np.int32).tobytes()),
                self.ctx.buffer(np.ascontiguousarray(skin.weights, dtype=np.float32).tobytes()),
                self.ctx.buffer(records.tobytes()),
            )
            self._entries[key] = entry
            self.writes += 1
        elif entry.version != skin.version:
            records = joint_records(skin)
            if first:  # the records the previous frame drew become the previous ones
                if entry.previous is not None:
                    entry.previous.release()
                entry.previous, entry.buffer = entry.buffer, self.ctx.buffer(records.tobytes())
            elif entry.buffer.size != records.nbytes:
                entry.buffer.release()
                entry.buffer = self.ctx.buffer(records.tobytes())
            else:
                entry.buffer.write(records.tobytes())
            if entry.previous is not None and entry.previous.size != entry.buffer.size:
                entry.previous.release()  # another joint count: nothing lines up
                entry.previous = None
            entry.version = skin.version
            self.writes += 1
        elif first and entry.previous is not None:  # unchanged since the last frame: its own previous
            entry.previous.release()
            entry.previous = None
        return entry

    def end_frame(self) -> list[str]:
        """Release the skins not drawn since the last call; returns their keys."""
        gone = [key for key in self._entries if key not in self._seen]
        for key in gone:
            self._release(self._entries.pop(key))
        self._seen.clear()
        return gone

    def _release(self, entry: GpuSkin) -> None:
        self.meshes.forget_skin(entry.joints)
        entry.release()

    def __len__(self) -> int:
        return len(self._entries)

    def release(self) -> None:
        for entry in self._entries.values():
            self._release(entry)
        self._entries.clear()
