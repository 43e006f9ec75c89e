"""Static batching: many still, distinct meshes with one material drawn as one mesh in world space.

A scene of ten thousand distinct meshes is ten thousand draws, and each costs the renderer Python
(uniforms, a program lookup, culling and shadow bookkeeping per cascade) several times a frame,
however little the mesh is. Most of them never move. :class:`StaticBatcher` merges the meshes of
entities that share a material, sidedness and vertex layout into one MeshData whose vertices are
already in world space (Unity's static batching; Bevy merges meshes the same way in its
``bevy_mod_mesh_tools`` and ``bevy_batching`` helpers): the passes then see one ordinary draw per
group, so the G-buffer, both shadow passes and their caches work unchanged, with a few draws
where there were thousands.

What it takes: entities that would be a draw of their own (not an instanced group of a shared mesh,
not skinned, one material for the whole mesh, opaque), at least :data:`MERGE_MIN` of them per group.
What it costs: building a group's mesh once (numpy over the members' arrays), and each frame one
vectorised comparison of the members' world matrices with those they were merged at. A member
that moved is taken out (it becomes a draw of its own, and its group is merged again without it)
and stays out until it has been still for :data:`SETTLE` frames, so a scripted, animated or
dragged entity costs one rebuild, not one a frame. Mirrored members (a negative determinant) have
their triangles turned, so every merged mesh is counter-clockwise and drawn with the identity.

Merging in world space computes on the CPU, in float64 then rounded to float32, what the vertex
stage would have computed in float32: positions and normals agree to a few units in the last place
(the images match the per-entity path within the goldens' tolerance, tests/test_batching.py).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from engine.components.render import Material, MeshData

#: Members a group needs before it is merged (fewer are drawn one by one, as before).
MERGE_MIN = 8
#: Frames a member that moved must stay still before it is merged again.
SETTLE = 30
#: Vertices a mesh may have to be merged (a big mesh is one draw already; merging copies it).
MAX_MEMBER_VERTICES = 65_536


@dataclass(slots=True)
class Candidate:
    """An entity that may be merged: its transform row, its mesh (key and data), the key of its
    group (material key, sidedness, vertex layout) and its material."""

    row: int
    mesh_key: str
    mesh: MeshData
    group: tuple[Any, ...]
    material: Material


@dataclass(slots=True)
class Group:
    """The merged mesh of one group: its members' rows, the world matrices they were merged at
    ((N, 12) float32, TransformStore.affine rows) and the mesh (key and data)."""

    key: tuple[Any, ...]
    rows: np.ndarray
    affine: np.ndarray
    members: list[Candidate]
    mesh_key: str
    mesh: MeshData
    material: Material
    double_sided: bool
    #: the members' MeshData versions when merged
    versions: tuple[int, ...] = ()


class StaticBatcher:
    """Keeps the merged groups of one World across frames (see the module docstring)."""

    def __init__(self) -> None:
        self.groups: dict[tuple[Any, ...], Group] = {}
        self.generation = 0
        self.frame = 0
        # Members taken out because they moved: their rows, the frame each last moved at, and the
        # affine row each had last frame (all numpy: a frame where thousands move loops over none).
        self._out_rows = np.zeros(0, dtype=np.int64)
        self._out_moved = np.zeros(0, dtype=np.int64)
        self._out_affine = np.zeros((0, 12), dtype=np.float32)
        self._plan_key: tuple[Any, ...] = ()
        self._candidates: list[Candidate] = []
        self._by_row: dict[int, Candidate] = {}

    def update(self, candidates: list[Candidate], plan_key: tuple[Any, ...], affine: np.ndarray) -> list[Candidate]:
        """Bring the groups up to date with this frame's `candidates` (whose identity is
        `plan_key`) and the TransformStore's `affine` rows; returns the candidates not merged (to
        be drawn one by one)."""
        self.frame += 1
        if plan_key != self._plan_key:
            self._plan_key = plan_key
            self._candidates = candidates
            self._by_row = {c.row: c for c in candidates}
            keep = np.isin(self._out_rows, np.fromiter(self._by_row, dtype=np.int64, count=len(self._by_row)))
            self._out_rows, self._out_moved, self._out_affine = (
                self._out_rows[keep], self._out_moved[keep], self._out_affine[keep])
            self._regroup(affine)
        changed: set[tuple[Any, ...]] = set()
        # Members that moved leave their group.
        for key, group in self.groups.items():
            moved = ~(affine[group.rows] == group.affine).all(axis=1)
            if moved.any():
                rows = group.rows[moved]
                self._out_rows = np.concatenate([self._out_rows, rows])
                self._out_moved = np.concatenate([self._out_moved, np.full(len(rows), self.frame)])
                self._out_affine = np.concatenate([self._out_affine, affine[rows]])
                changed.add(key)
        # Those out that have been still for SETTLE frames come back.
        if len(self._out_rows):
            now = affine[self._out_rows]
            self._out_moved[~(now == self._out_affine).all(axis=1)] = self.frame
            self._out_affine = now.copy()
            settled = self.frame - self._out_moved >= SETTLE
            if settled.any():
                changed |= {self._by_row[int(r)].group for r in self._out_rows[settled] if int(r) in self._by_row}
                keep = ~settled
                self._out_rows, self._out_moved, self._out_affine = (
                    self._out_rows[keep], self._out_moved[keep], self._out_affine[keep])
        if changed:
            self._regroup(affine, only=changed)
        if not self.groups:
            return self._candidates
        merged = np.concatenate([g.rows for g in self.groups.values()])
        if len(merged) == len(self._candidates):
            return []
        inside = set(merged.tolist())
        return [c for c in self._candidates if c.row not in inside]

    def _regroup(self, affine: np.ndarray, only: set[tuple[Any, ...]] | None = None) -> None:
        """Merge the groups again (`only` those keys; None: all, after a new plan). A group whose
        members are the same entities with the same meshes and material as before, and still where
        they were merged, keeps its merged mesh: a new plan (one animated mesh elsewhere) merges
        only what changed."""
        out = set(self._out_rows.tolist())
        by_group: dict[tuple[Any, ...], list[Candidate]] = {}
        for candidate in self._candidates:
            if only is not None and candidate.group not in only:
                continue
            if candidate.row in out or len(candidate.mesh.positions) > MAX_MEMBER_VERTICES:
                continue
            by_group.setdefault(candidate.group, []).append(candidate)
        old = self.groups
        if only is None:
            self.groups = {}
        else:
            for key in only:
                self.groups.pop(key, None)
        for key, members in by_group.items():
            if len(members) < MERGE_MIN:
                continue
            rows = np.asarray([m.row for m in members], dtype=np.int64)
            before = old.get(key)
            if only is None and before is not None and _same_members(before, members, rows) and \
                    (affine[rows] == before.affine).all():
                self.groups[key] = before
                continue
            self.generation += 1
            mesh = merge([m.mesh for m in members], affine[rows])
            self.groups[key] = Group(key, rows, affine[rows].copy(), members, f"merged:{self.generation}", mesh,
                                     members[0].material, bool(key[1]), tuple(m.mesh.version for m in members))


def _same_members(group: Group, members: list[Candidate], rows: np.ndarray) -> bool:
    """Whether `members` are `group`'s own: the same rows, meshes (and versions) and material."""
    if len(group.members) != len(members) or not np.array_equal(group.rows, rows):
        return False
    return all(a.mesh is b.mesh and a.material is b.material and a.mesh_key == b.mesh_key
               for a, b in zip(group.members, members, strict=True)) and \
        all(a.mesh.version == v for a, v in zip(members, group.versions, strict=True))


def merge(meshes: list[MeshData], affine: np.ndarray) -> MeshData:
    """One MeshData holding `meshes`, each moved to world space by its (12,) affine row (the top
    three rows of its world matrix, row-major): positions by the matrix, normals by its
    inverse-transpose (not renormalised, as the vertex stage leaves them), tangents by its linear
    part with the handedness flipped for mirrors, whose triangles are also turned."""
    m = affine.astype(np.float64).reshape(-1, 3, 4)
    linear, offset = m[:, :, :3], m[:, :, 3]
    det = np.linalg.det(linear)
    normal_matrix = np.linalg.inv(linear).transpose(0, 2, 1)
    counts = np.array([len(mesh.positions) for mesh in meshes])
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
    member = np.repeat(np.arange(len(meshes)), counts)
    positions = np.concatenate([mesh.positions for mesh in meshes]).astype(np.float64)
    normals = np.concatenate([mesh.normals for mesh in meshes]).astype(np.float64)
    out_positions = np.einsum("nij,nj->ni", linear[member], positions) + offset[member]
    out_normals = np.einsum("nij,nj->ni", normal_matrix[member], normals)
    indices = []
    for i, mesh in enumerate(meshes):
        tri = np.asarray(mesh.indices, dtype=np.int64).reshape(-1, 3) + starts[i]
        indices.append(tri[:, [0, 2, 1]] if det[i] < 0 else tri)
    uvs = np.concatenate([mesh.uvs for mesh in meshes]) if meshes[0].uvs is not None else None
    tangents = None
    if meshes[0].tangents is not None:
        t = np.concatenate([mesh.tangents for mesh in meshes]).astype(np.float64)
        xyz = np.einsum("nij,nj->ni", linear[member], t[:, :3])
        tangents = np.concatenate([xyz, (t[:, 3] * np.sign(det)[member])[:, None]], axis=1).astype(np.float32)
    colors = np.concatenate([mesh.colors for mesh in meshes]) if meshes[0].colors is not None else None
    return MeshData(
        positions=np.ascontiguousarray(out_positions, dtype=np.float32),
        normals=np.ascontiguousarray(out_normals, dtype=np.float32),
        indices=np.ascontiguousarray(np.concatenate(indices), dtype=np.uint32),
        uvs=None if uvs is None else np.ascontiguousarray(uvs, dtype=np.float32),
        tangents=tangents,
        colors=None if colors is None else np.ascontiguousarray(colors, dtype=np.float32),
    )
