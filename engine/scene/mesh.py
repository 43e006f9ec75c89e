"""UsdGeom.Mesh -> MeshData: triangulation, winding, normals, UVs, tangents and GeomSubset groups.

What comes out (see :class:`engine.components.render.MeshData`): float32 positions (N, 3) in the
prim's local units, unit float32 normals (N, 3), optional float32 UVs (N, 2) and tangents (N, 4),
and uint32 triangles (M, 3), counter-clockwise seen from the front. Everything is computed with one
vertex per face corner of every kept face (so faceVarying normals and UVs need no splitting), then
corners that came out bit-identical in every attribute are welded into one vertex, numbered in the
order of their first use (Assimp's JoinIdenticalVertices; meshoptimizer's vertex remap): what is
drawn does not change, the vertex buffers shrink (3.6x on the shaderball, whose quads share corners)
and the vertex stage shades each shared vertex once. Everything is vectorised with numpy over the
whole mesh (no Python loop per face).

- Faces are triangulated as fans from their first corner: exact for convex faces, which is what
  USD exporters write; a concave n-gon may come out folded (documented limitation). Mixed face sizes
  are fine. Faces with fewer than three corners and faces listed in ``holeIndices`` are dropped.
- ``orientation = "leftHanded"`` meshes have their winding flipped so fronts stay counter-clockwise.
- Primvars (normals, UVs) may have any interpolation, ``constant``, ``uniform``, ``vertex``,
  ``varying`` or ``faceVarying``, indexed or not (``ComputeFlattened`` expands the indices).
- Normals: ``primvars:normals`` if authored, else the ``normals`` attribute; else smooth
  area-weighted vertex normals computed from the (re-wound) triangles. Subdivision surfaces ignore
  authored normals (as the UsdGeomMesh spec says) and get the computed ones.
- UVs: the primvar the material reads (``uv_set``, a UsdPrimvarReader's varname), else ``st``, else
  the first texCoord2f-role float2 primvar, else None.
- Tangents (when there are UVs): per-triangle tangents by Lengyel's method (E. Lengyel, "Computing
  Tangent Space Basis Vectors for an Arbitrary Mesh", Terathon Software, 2001), area-weighted,
  accumulated over the corners that share a point, a UV and a handedness (so UV seams and mirrored
  halves keep their own, as MikkTSpace does), Gram-Schmidt orthogonalised against each corner's
  normal; w = +-1 the handedness of (tangent, bitangent, normal).
- GeomSubsets: ``subsets`` lists the face indices of each material subset; triangles are reordered
  so each subset's are contiguous, in the order given, and ``MeshData.groups`` holds (first
  triangle, count) per subset, plus a last group for the faces in no subset when there are any.
  A face listed by two subsets goes to the first.
- Subdivision surfaces (``subdivisionScheme`` ``catmullClark``, ``loop``, ``bilinear``) are refined
  before everything else (engine/scene/subdiv.py: uniform refinement to a level, vertices on the
  limit surface, normals from it, creases, corners, holes, interpolateBoundary,
  faceVaryingLinearInterpolation), so triangulation, UVs, tangents, subsets, colours and the weld
  work on the refined faces; each refined face remembers its cage face, for GeomSubsets and
  ``uniform`` primvars. The level: `subdivision_level` when given (a global override), else the
  prim's ``engine:subdivision:level`` (int, 0..8; 0 draws the cage), else subdiv.default_level's
  rule. Loop on a mesh with non-triangle faces warns and uses Catmull-Clark. Creases or corners
  that do not fit the mesh are dropped with one warning; the mesh is still drawn.
  :attr:`MeshRead.scheme` and :attr:`MeshRead.level` say what was done; :attr:`MeshRead.refined`
  keeps what :func:`refined_vertices` needs to place new points (animation) without refining the
  topology again.
- Degenerate meshes are not drawn, with a warning naming the prim: no points or faces, NaN or
  infinite points, index arrays that disagree or reach outside the points.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from pxr import Sdf, UsdGeom

from engine.components.render import MeshData
from engine.scene import read, subdiv
from engine.scene.problems import Problems
from engine.scene.subdiv import Refiner, RefinerCache


@dataclass(slots=True)
class MeshRead:
    """A converted mesh: `data`, the subdivision scheme it was authored with (``none`` for a
    polygonal mesh), and how many of `data.groups` are the given subsets (the rest: one last group
    for faces in no subset, when `rest_group`). `level`: the subdivision level it was refined to
    (0: drawn as authored); `refined`: for a refined one, what refined_vertices needs."""

    data: MeshData
    scheme: str
    rest_group: bool
    level: int = 0
    refined: Refined | None = None


def read_mesh(
    mesh: Any,
    time: Any,
    problems: Problems,
    uv_set: str | None = None,
    subsets: list[np.ndarray] | None = None,
    colors: tuple[str | None, str | None] | None = None,
    subdivision_level: int | None = None,
    refiners: RefinerCache | None = None,
) -> MeshRead | None:
    """Triangulated MeshData of UsdGeom.Mesh `mesh` at Usd.TimeCode `time`, or None (with a
    warning) when it has nothing drawable or its data is broken. `uv_set`: the UV primvar the
    bound material reads. `subsets`: face indices of each GeomSubset with its own material.
    `colors`: (colour primvar, opacity primvar) to read per vertex into MeshData.colors (a float3
    and a float primvar, any interpolation; an absent one reads as 1). `subdivision_level`: the
    level of every subdivision surface (0..8, 0 the cage), overriding the prim's and the default
    rule. `refiners`: where refinement topology is kept between meshes (a load's; None: a new one)."""
    path = str(mesh.GetPath())
    try:
        points = _array(mesh.GetPointsAttr(), time, 3)
        counts = _array(mesh.GetFaceVertexCountsAttr(), time, 0)
        corners = _array(mesh.GetFaceVertexIndicesAttr(), time, 0)
    except _WrongType as exc:
        problems.warn(f"{exc}; mesh not drawn", path)
        return None
    if not len(points) or not len(counts) or not len(corners):
        problems.warn(
            f"{path}: mesh has no points, faceVertexCounts or faceVertexIndices (zero faces); not drawn", path
        )
        return None
    points = points.astype(np.float64)
    counts = counts.astype(np.int64)
    corners = corners.astype(np.int64)
    if not np.isfinite(points).all():
        bad = int((~np.isfinite(points)).any(axis=1).sum())
        problems.warn(f"{path}.points: {bad} of {len(points)} points are NaN or infinite; mesh not drawn", path)
        return None
    if int(counts.sum()) != corners.size or (counts < 0).any():
        problems.warn(
            f"{path}.faceVertexCounts: they sum to {int(counts.sum())} but faceVertexIndices has "
            f"{corners.size} entries; mesh not drawn",
            path,
        )
        return None
    if corners.min() < 0 or corners.max() >= len(points):
        problems.warn(
            f"{path}.faceVertexIndices: indices reach outside the {len(points)} points "
            f"(range {int(corners.min())}..{int(corners.max())}); mesh not drawn",
            path,
        )
        return None

    keep = counts >= 3
    small = int((~keep).sum())
    if small:
        problems.warn(f"{path}.faceVertexCounts: {small} face(s) with fewer than 3 vertices skipped", path)
    holes = mesh.GetHoleIndicesAttr().Get(time)
    hole = np.zeros(counts.size, dtype=bool)
    if holes:
        hole_ids = np.asarray(holes, dtype=np.int64)
        hole[hole_ids[(hole_ids >= 0) & (hole_ids < counts.size)]] = True
    valid = keep.copy()
    keep &= ~hole
    if not keep.any():
        problems.warn(f"{path}: mesh has no face with 3 or more vertices; not drawn", path)
        return None

    # Subdivision: the refined faces replace the cage from here on (see the module docstring).
    cage_points, cage_counts, cage_corners = points, counts, corners
    scheme = str(mesh.GetSubdivisionSchemeAttr().Get(time))
    left_handed = mesh.GetOrientationAttr().Get(time) == UsdGeom.Tokens.leftHanded
    surface: _Surface | None = None
    level = 0
    if scheme in subdiv.SCHEMES:
        surface = _subdivide(mesh, time, problems, scheme, points, counts, corners, valid, hole,
                             subdivision_level, refiners if refiners is not None else RefinerCache())
        level = 0 if surface is None else surface.refiner.level
    if surface is not None:
        points = surface.positions
        counts = surface.refiner.counts
        corners = surface.refiner.indices
        keep = ~surface.refiner.hole

    # Fan triangles over the kept faces, as indices into the original face-corner array.
    starts = np.cumsum(counts) - counts
    kept_faces = np.flatnonzero(keep)
    fan = counts[keep] - 2
    n_triangles = int(fan.sum())
    tri_start = np.repeat(starts[keep], fan)
    k = np.arange(n_triangles) - np.repeat(np.cumsum(fan) - fan, fan)
    triangles = np.stack([tri_start, tri_start + k + 1, tri_start + k + 2], axis=1)
    if left_handed:
        triangles = triangles[:, [0, 2, 1]]

    # Which kept face each triangle and each kept corner belongs to (0 .. kept faces - 1).
    tri_face = np.repeat(np.arange(len(kept_faces)), fan)
    corner_face = np.repeat(np.arange(len(kept_faces)), counts[keep])
    groups: list[tuple[int, int]] | None = None
    rest_group = False
    if subsets:
        cage_face = kept_faces[tri_face] if surface is None else surface.origin[kept_faces[tri_face]]
        order, groups, rest_group = _group_triangles(path, cage_face, cage_counts.size, subsets, problems)
        triangles = triangles[order]
        tri_face = tri_face[order]
    faces = (tri_face, corner_face)

    # Keep only the corners of kept faces and renumber the triangles onto them.
    corner_kept = np.repeat(keep, counts)
    renumber = np.cumsum(corner_kept) - 1
    point_of_corner = corners[corner_kept]
    positions = points[point_of_corner]
    indices = renumber[triangles]

    def per_corner(values: Any, interpolation: str, what: str, width: int) -> np.ndarray | None:
        try:
            numbers = np.asarray(values, dtype=np.float64)
        except (TypeError, ValueError):
            problems.warn(f"{path}.{what}: holds {type(values).__name__} values, not numbers; ignored", path)
            return None
        if not np.isfinite(numbers).all():
            bad = int((~np.isfinite(numbers)).sum())
            problems.warn(f"{path}.{what}: {bad} of its values are NaN or infinite; ignored", path)
            return None
        if surface is None:
            flat = _per_corner(numbers, interpolation, counts, corners, len(points), width)
        else:
            flat = surface.per_corner(numbers, interpolation, width)
        if flat is None:
            problems.warn(
                f"{path}.{what}: {len(values)} values do not fit {interpolation!r} interpolation "
                f"({len(cage_points)} points, {cage_counts.size} faces, {cage_corners.size} face corners); ignored",
                path,
            )
            return None
        return flat[corner_kept]

    normals: np.ndarray | None = None
    authored = _authored_normals(mesh, time) if scheme == "none" else None
    if authored is not None:
        values, interpolation, what = authored
        normals = per_corner(values, interpolation, what, 3)
    if surface is not None:
        normals = surface.normals[corner_kept] * (-1.0 if left_handed else 1.0)
    elif normals is None:
        normals = _smooth_normals(points, point_of_corner, indices, faces)
    else:
        length = np.linalg.norm(normals, axis=1)
        bad = (length < 1e-12) | ~np.isfinite(length)
        normals = normals / np.where(bad, 1.0, length)[:, None]
        if bad.any():
            normals[bad] = _smooth_normals(points, point_of_corner, indices, faces)[bad]

    uvs: np.ndarray | None = None
    st = _uv_primvar(mesh, uv_set, problems)
    if st is not None:
        values = st.ComputeFlattened(time)
        if values is not None and len(values):
            uvs = per_corner(values, st.GetInterpolation(), st.GetAttr().GetName(), 2)
    tangents = None if uvs is None else tangent_frames(positions, normals, uvs, indices, point_of_corner, faces)
    vertex_colors: np.ndarray | None = None
    if colors is not None:
        vertex_colors = np.ones((len(positions), 4))
        api = UsdGeom.PrimvarsAPI(mesh.GetPrim())
        for name, columns in zip(colors, (slice(0, 3), slice(3, 4)), strict=True):
            primvar = api.GetPrimvar(name) if name else None
            if not primvar or not primvar.HasAuthoredValue():
                continue
            values = primvar.ComputeFlattened(time)
            if values is None or not len(values):
                continue
            width = columns.stop - columns.start
            found = per_corner(values, primvar.GetInterpolation(), primvar.GetAttr().GetName(), width)
            if found is not None:
                vertex_colors[:, columns] = np.clip(found.reshape(len(positions), width), 0.0, None)
        vertex_colors[:, 3] = np.clip(vertex_colors[:, 3], 0.0, 1.0)

    data, first = _weld(MeshData(
        positions=np.ascontiguousarray(positions, dtype=np.float32),
        normals=np.ascontiguousarray(normals, dtype=np.float32),
        indices=np.ascontiguousarray(indices, dtype=np.uint32),
        uvs=None if uvs is None else np.ascontiguousarray(uvs, dtype=np.float32),
        tangents=tangents,
        groups=groups,
        colors=None if vertex_colors is None else np.ascontiguousarray(vertex_colors, dtype=np.float32),
    ))
    refined = None
    if surface is not None:
        corner_of_vertex = np.flatnonzero(corner_kept)
        refined = Refined(surface.refiner, corner_of_vertex if first is None else corner_of_vertex[first],
                          left_handed)
    return MeshRead(data, scheme, rest_group, level, refined)


@dataclass(slots=True)
class Polygons:
    """A polygonal mesh that :func:`read_polygons` converts together with others: what read_mesh
    would read from it, already validated. points (P, 3) float64, counts (F,) int64 (every face 3
    or more corners), corners (C,) int64 into the points; left_handed: its orientation."""

    points: np.ndarray
    counts: np.ndarray
    corners: np.ndarray
    left_handed: bool


#: Primvars a plain polygon mesh may author: read_mesh reads them only into colours it is asked for.
_PLAIN_PRIMVARS = frozenset(("primvars:displayColor", "primvars:displayOpacity", "primvars:displayColor:indices",
                             "primvars:displayOpacity:indices"))


def plain_polygons(mesh: Any, time: Any, problems: Problems, names: Any, uv_set: str | None = None,
                   cage: bool = False) -> Polygons | None:
    """The Polygons of UsdGeom.Mesh `mesh` when read_mesh (without subsets or colours) would make
    of it nothing but fan triangles and smooth normals: ``subdivisionScheme = "none"``, no holes, no
    authored normals, no UV primvar, valid data with no face under three corners. None otherwise
    (read_mesh then reads it, with its warnings); nothing is warned here except what read_mesh
    warns for such a mesh (a material's UV set it lacks). `names`: the prim's authored property
    names (Usd.Prim.GetAuthoredPropertyNames), which decide most of this without reading values.
    `cage`: a subdivision surface drawn as its cage (level 0, no level of its own authored) is plain
    too: read_mesh would fan it and give it smooth normals the same way."""
    if "holeIndices" in names or "normals" in names:
        return None
    if cage and any(name in names for name in LEVEL_ATTRIBUTES):
        return None  # it asks for a level of its own
    if "subdivisionScheme" not in names and not cage:
        return None
    for name in names:
        if name.startswith("primvars:") and name not in _PLAIN_PRIMVARS:
            return None
    if not cage and mesh.GetSubdivisionSchemeAttr().Get(time) != UsdGeom.Tokens.none:
        return None
    left_handed = "orientation" in names and mesh.GetOrientationAttr().Get(time) == UsdGeom.Tokens.leftHanded
    try:
        points = _array(mesh.GetPointsAttr(), time, 3)
        counts = _array(mesh.GetFaceVertexCountsAttr(), time, 0)
        corners = _array(mesh.GetFaceVertexIndicesAttr(), time, 0)
    except _WrongType:
        return None
    if not len(points) or not len(counts) or not len(corners):
        return None
    points = points.astype(np.float64)
    counts = counts.astype(np.int64)
    corners = corners.astype(np.int64)
    if int(counts.min()) < 3 or int(counts.sum()) != corners.size or not np.isfinite(points).all():
        return None
    if int(corners.min()) < 0 or int(corners.max()) >= len(points):
        return None
    if uv_set:
        _uv_primvar(mesh, uv_set, problems)  # finds none (no primvar above), warns as read_mesh does
    return Polygons(points, counts, corners, left_handed)


def read_polygons(meshes: list[Polygons]) -> list[MeshData]:
    """The MeshData read_mesh makes of each of `meshes`, bit for bit, computed for all of them in
    one vectorised pass: fans, smooth normals and the weld run over the concatenated arrays (every
    face, point and vertex keeps to its own mesh), so a small mesh costs no fixed numpy overhead of
    its own. Tens of thousands of 8-point boxes take a fraction of a second instead of seconds."""
    n = len(meshes)
    if not n:
        return []
    n_points = np.array([len(m.points) for m in meshes], dtype=np.int64)
    n_faces = np.array([len(m.counts) for m in meshes], dtype=np.int64)
    n_corners = np.array([len(m.corners) for m in meshes], dtype=np.int64)
    point_start = np.cumsum(n_points) - n_points
    points = np.concatenate([m.points for m in meshes])
    counts = np.concatenate([m.counts for m in meshes])
    corners = np.concatenate([m.corners for m in meshes]) + np.repeat(point_start, n_corners)

    # Fans over every face, as indices into the concatenated corners (see read_mesh).
    starts = np.cumsum(counts) - counts
    fan = counts - 2
    n_triangles = int(fan.sum())
    tri_start = np.repeat(starts, fan)
    k = np.arange(n_triangles) - np.repeat(np.cumsum(fan) - fan, fan)
    triangles = np.stack([tri_start, tri_start + k + 1, tri_start + k + 2], axis=1)
    face_start = np.cumsum(n_faces) - n_faces
    per_mesh = np.add.reduceat(fan, face_start)  # triangles of each mesh
    tri_mesh = np.repeat(np.arange(n), per_mesh)
    flip = np.array([m.left_handed for m in meshes])
    if flip.any():
        flipped = flip[tri_mesh]
        triangles[flipped] = triangles[flipped][:, [0, 2, 1]]
    all_faces = np.arange(len(counts))
    faces = (np.repeat(all_faces, fan), np.repeat(all_faces, counts))
    normals = _smooth_normals(points, corners, triangles, faces)
    positions = np.ascontiguousarray(points[corners], dtype=np.float32)

    # The weld of each mesh (see _weld), its mesh number hashed in and checked so nothing crosses.
    corner_mesh = np.repeat(np.arange(n, dtype=np.int64), n_corners)
    words = np.ascontiguousarray(np.concatenate([positions, normals], axis=1)).view(np.uint32)
    key = corner_mesh.astype(np.uint64)
    for column in words.T:
        key = (key ^ column.astype(np.uint64)) * np.uint64(0x100000001B3)
    first, group = _groups(key)
    if not (np.array_equal(words[first[group]], words) and np.array_equal(corner_mesh[first[group]], corner_mesh)):
        return [_one_polygon_mesh(m) for m in meshes]  # a hash collision: mesh by mesh
    order = np.argsort(first)
    rank = np.empty_like(order)
    rank[order] = np.arange(len(order))
    keep = first[order]  # ascending: each mesh's vertices in the order of their first use
    kept_per_mesh = np.bincount(corner_mesh[keep], minlength=n)
    kept_start = np.cumsum(kept_per_mesh) - kept_per_mesh
    local = rank[group] - kept_start[corner_mesh]
    indices = local[triangles].astype(np.uint32)
    kept_positions, kept_normals = positions[keep], normals[keep]
    tri_start_of = np.cumsum(per_mesh) - per_mesh
    out = []
    for i in range(n):
        a, b = int(kept_start[i]), int(kept_start[i] + kept_per_mesh[i])
        t = int(tri_start_of[i])
        out.append(MeshData(
            positions=kept_positions[a:b].copy(),
            normals=kept_normals[a:b].copy(),
            indices=indices[t:t + int(per_mesh[i])].copy(),
        ))
    return out


def _one_polygon_mesh(mesh: Polygons) -> MeshData:
    """read_polygons for one mesh (its slow path)."""
    counts = mesh.counts
    starts = np.cumsum(counts) - counts
    fan = counts - 2
    n_triangles = int(fan.sum())
    tri_start = np.repeat(starts, fan)
    k = np.arange(n_triangles) - np.repeat(np.cumsum(fan) - fan, fan)
    triangles = np.stack([tri_start, tri_start + k + 1, tri_start + k + 2], axis=1)
    if mesh.left_handed:
        triangles = triangles[:, [0, 2, 1]]
    faces = np.arange(len(counts))
    normals = _smooth_normals(mesh.points, mesh.corners, triangles, (np.repeat(faces, fan), np.repeat(faces, counts)))
    return _weld(MeshData(
        positions=np.ascontiguousarray(mesh.points[mesh.corners], dtype=np.float32),
        normals=np.ascontiguousarray(normals, dtype=np.float32),
        indices=np.ascontiguousarray(triangles, dtype=np.uint32),
    ))[0]


@dataclass(frozen=True, slots=True)
class Refined:
    """What re-placing a subdivision surface's vertices needs (see refined_vertices): its Refiner,
    the refined face corner each MeshData vertex came from (N,), and whether normals are negated
    (a leftHanded mesh)."""

    refiner: Refiner
    corner_of_vertex: np.ndarray
    flip: bool


def refined_vertices(read: MeshRead, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(positions (N, 3), unit normals (N, 3)), float32, of `read`'s MeshData vertices for new cage
    `points` of the same topology (an animated subdivision surface): only the stencils are applied.
    Tangents and the weld are not redone (two vertices welded because they coincided stay one)."""
    if read.refined is None:
        raise ValueError("not a subdivision surface")
    refined = read.refined
    limit, normals = refined.refiner.refine_points(points)
    corner = refined.corner_of_vertex
    positions = limit[refined.refiner.indices[corner]]
    normal = normals[corner] * (-1.0 if refined.flip else 1.0)
    return np.ascontiguousarray(positions, dtype=np.float32), np.ascontiguousarray(normal, dtype=np.float32)


def weld(mesh: MeshData) -> MeshData:
    """`mesh` with the vertices that are bit-identical in every attribute (position, normal, UV,
    tangent, colour) merged into one, kept in the order of their first appearance; triangles, groups and
    what is drawn are unchanged."""
    return _weld(mesh)[0]


def _weld(mesh: MeshData) -> tuple[MeshData, np.ndarray | None]:
    """(weld(mesh), the index in `mesh` of each kept vertex; None when nothing was merged)."""
    columns = [mesh.positions, mesh.normals] + [a for a in (mesh.uvs, mesh.tangents, mesh.colors) if a is not None]
    table = np.ascontiguousarray(np.concatenate([np.asarray(c, dtype=np.float32) for c in columns], axis=1))
    if not len(table):
        return mesh, None
    words = table.view(np.uint32)
    # Rows are grouped by a 64-bit hash of their bits (sorting integers is far quicker than sorting
    # 48-byte rows), then checked bit for bit; on a collision, grouped by the rows themselves.
    key = np.zeros(len(words), dtype=np.uint64)
    for column in words.T:
        key = (key ^ column.astype(np.uint64)) * np.uint64(0x100000001B3)  # FNV-1a's prime, per word
    first, group = _groups(key)
    if not np.array_equal(words[first[group]], words):
        rows = table.view(np.dtype((np.void, table.dtype.itemsize * table.shape[1]))).ravel()
        _, first, group = np.unique(rows, return_index=True, return_inverse=True)
        group = group.ravel()
    if len(first) == len(words):
        return mesh, None  # nothing shared
    order = np.argsort(first)  # the groups by first appearance
    rank = np.empty_like(order)
    rank[order] = np.arange(len(order))
    keep = first[order]
    remap = rank[group].astype(np.uint32)

    def kept(a: np.ndarray | None) -> np.ndarray | None:
        return None if a is None else np.ascontiguousarray(a[keep])

    return MeshData(
        positions=np.ascontiguousarray(mesh.positions[keep]),
        normals=np.ascontiguousarray(mesh.normals[keep]),
        indices=np.ascontiguousarray(remap[mesh.indices]),
        uvs=kept(mesh.uvs),
        tangents=kept(mesh.tangents),
        colors=kept(mesh.colors),
        groups=mesh.groups,
        version=mesh.version,
    ), keep


def _groups(key: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(first index of each distinct value of `key`, group of each element), groups in sorted order
    of the values: np.unique's return_index and return_inverse, with one unstable sort."""
    order = np.argsort(key)
    ordered = key[order]
    starts = np.flatnonzero(np.concatenate([[True], ordered[1:] != ordered[:-1]]))
    group = np.empty(len(key), dtype=np.int64)
    group[order] = np.cumsum(np.concatenate([[True], ordered[1:] != ordered[:-1]])) - 1
    return np.minimum.reduceat(order, starts), group


class _WrongType(Exception):
    """An attribute whose authored value does not have the shape its schema gives it."""


def _array(attr: Any, time: Any, width: int) -> np.ndarray:
    """The attribute's value as an (N, width) numeric array ((N,) integers for width 0); empty when
    unauthored; _WrongType when it is not such an array (USD lets a file author ``int points``)."""
    value = attr.Get(time)
    if value is None:
        return np.zeros((0, width) if width else 0)
    array = np.asarray(value)
    ok = array.dtype.kind in "fiu" and (array.ndim == 2 and array.shape[1] == width if width else array.ndim == 1)
    if width == 0 and ok:
        ok = array.dtype.kind in "iu"
    if not ok:
        expected = f"an array of {width}-vectors" if width else "an int array"
        authored = type(value).__name__
        raise _WrongType(f"{attr.GetPath()} holds a {authored} value, not {expected} as {attr.GetTypeName()} needs")
    return array


#: The per-prim level attribute, as USD tools and as Blender's exporter write it.
LEVEL_ATTRIBUTES = ("engine:subdivision:level", "userProperties:engine:subdivision:level")


@dataclass(slots=True)
class _Surface:
    """A refined subdivision surface during read_mesh: the refiner, limit positions (V, 3) and
    normals per refined corner (C, 3), the cage face of each refined face, and what refining a
    primvar needs (the valid cage faces: sizes, corners, which authored corners they are)."""

    refiner: Refiner
    positions: np.ndarray
    normals: np.ndarray
    origin: np.ndarray
    cage_counts: np.ndarray
    cage_corners: np.ndarray
    corner_valid: np.ndarray
    n_points: int
    n_faces: int
    fvar_rule: str
    refiners: RefinerCache

    def per_corner(self, numbers: np.ndarray, interpolation: str, width: int) -> np.ndarray | None:
        """(refined corners, width) values of a primvar (its flat values), or None when the count
        does not fit the interpolation."""
        array = np.asarray(numbers, dtype=np.float64).reshape(-1, width)
        n = len(array)
        r = self.refiner
        if interpolation == UsdGeom.Tokens.constant and n >= 1:
            return np.repeat(array[:1], r.indices.size, axis=0)
        if interpolation == UsdGeom.Tokens.uniform and n == self.n_faces:
            return array[np.repeat(self.origin, r.counts)]
        if interpolation == UsdGeom.Tokens.vertex and n == self.n_points:
            return r.refine_vertex(array)[r.indices]
        if interpolation == UsdGeom.Tokens.varying and n == self.n_points:
            return self.face_varying(array[self.cage_corners], "all")
        if interpolation == UsdGeom.Tokens.faceVarying and n == self.corner_valid.size:
            return self.face_varying(array[self.corner_valid], self.fvar_rule)
        return None

    def face_varying(self, values: np.ndarray, rule: str) -> np.ndarray:
        """(refined corners, W) of per-cage-corner `values` (valid faces' corners) under
        faceVaryingLinearInterpolation `rule` (engine/scene/subdiv.py's docstring)."""
        r = self.refiner
        cache = self.refiners
        n = len(values)
        if rule == "all" or r.scheme == "bilinear":
            linear = cache.get(self.cage_counts, np.arange(n), n, r.scheme, r.level, linear=True, normals=False)
            return linear.refine_vertex(values)[linear.indices]
        # the face-varying topology: corners of one vertex with bit-identical values share a value
        words = np.concatenate([self.cage_corners[:, None].astype(np.uint64),
                                np.ascontiguousarray(values).view(np.uint64)], axis=1)
        key = np.zeros(len(words), dtype=np.uint64)
        for column in words.T:
            key = (key ^ column) * np.uint64(0x100000001B3)
        first, ids = _groups(key)
        if not np.array_equal(words[first[ids]], words):  # a hash collision: group by the rows
            _, first, ids = np.unique(words, axis=0, return_index=True, return_inverse=True)
            ids = ids.ravel()
        vertex_of_value = self.cage_corners[first]
        pinned = None
        boundary = {"none": "edgeOnly", "boundaries": "pinBoundary"}.get(rule, "edgeAndCorner")
        if rule in ("cornersPlus1", "cornersPlus2"):  # where 3 or more regions meet
            regions = np.bincount(vertex_of_value, minlength=self.n_points)
            pinned = regions[vertex_of_value] >= 3
        smooth = cache.get(self.cage_counts, ids, len(first), r.scheme, r.level, None, boundary, None, pinned,
                           normals=False)
        return smooth.refine_vertex(values[first])[smooth.indices]


def _subdivide(
    mesh: Any,
    time: Any,
    problems: Problems,
    scheme: str,
    points: np.ndarray,
    counts: np.ndarray,
    corners: np.ndarray,
    valid: np.ndarray,
    hole: np.ndarray,
    override: int | None,
    refiners: RefinerCache,
) -> _Surface | None:
    """The refined surface of a subdivision mesh (validated cage data), or None at level 0."""
    path = str(mesh.GetPath())
    cage_counts = counts[valid]
    corner_valid = np.repeat(valid, counts)
    cage_corners = corners[corner_valid]
    if scheme == "loop" and (cage_counts != 3).any():
        problems.warn(
            f"{path}: subdivisionScheme = 'loop' needs a triangle mesh, and {int((cage_counts != 3).sum())} of its "
            f"{cage_counts.size} faces are not triangles; refined with catmullClark instead",
            path,
        )
        scheme = "catmullClark"
    level = _subdivision_level(mesh, time, problems, scheme, cage_counts, cage_corners, points, override,
                               refiners.level_cap)
    if level == 0:
        return None
    arrays = []
    for attr, kind in ((mesh.GetCreaseIndicesAttr(), np.int64), (mesh.GetCreaseLengthsAttr(), np.int64),
                       (mesh.GetCreaseSharpnessesAttr(), np.float64), (mesh.GetCornerIndicesAttr(), np.int64),
                       (mesh.GetCornerSharpnessesAttr(), np.float64)):
        value = read.get(attr, time, problems)
        try:
            arrays.append(None if value is read.MISSING else np.asarray(value, dtype=kind).ravel())
        except (TypeError, ValueError):
            arrays.append(np.array([-1]))  # reported as out of range below
    sharpness, bad = subdiv.read_sharpness(len(points), *arrays)
    if bad:
        problems.warn(f"{path}: {'; '.join(bad)}; those creases or corners are ignored", path)
    boundary = read.token(mesh.GetInterpolateBoundaryAttr(), time, problems, "edgeAndCorner", subdiv.BOUNDARY_RULES)
    fvar = read.token(mesh.GetFaceVaryingLinearInterpolationAttr(), time, problems, "cornersPlus1", subdiv.FVAR_RULES)
    refiner = refiners.get(cage_counts, cage_corners, len(points), scheme, level, sharpness, boundary, hole[valid])
    positions, normals = refiner.refine_points(points)
    origin = np.flatnonzero(valid)[refiner.parent]
    return _Surface(refiner, positions, normals, origin, cage_counts, cage_corners, corner_valid, len(points),
                    counts.size, fvar, refiners)


def _subdivision_level(mesh: Any, time: Any, problems: Problems, scheme: str, counts: np.ndarray,
                       corners: np.ndarray, points: np.ndarray, override: int | None,
                       cap: int | None = None) -> int:
    """The level to refine to: `override`, else the prim's LEVEL_ATTRIBUTES, else the default rule
    kept at most `cap` (the scene's budget, subdiv.scene_level_cap); an asked-for level whose mesh
    would have more than subdiv.FACE_LIMIT faces is lowered (warned)."""
    level: int | None = None
    if override is not None:
        level = min(max(int(override), 0), subdiv.MAX_LEVEL)
    else:
        prim = mesh.GetPrim()
        for name in LEVEL_ATTRIBUTES:
            attr = prim.GetAttribute(name)
            if attr and attr.HasAuthoredValue():
                default = subdiv.default_level(scheme, counts, corners, points)
                level = int(read.number(attr, time, problems, default, ge=0, le=subdiv.MAX_LEVEL, kind="int"))
                break
    if level is None:
        level = subdiv.default_level(scheme, counts, corners, points)
        return level if cap is None else min(level, cap)
    asked = level
    while level > 0 and corners.size * 4 ** (level - 1) > subdiv.FACE_LIMIT:
        level -= 1
    if level < asked:
        path = str(mesh.GetPath())
        problems.warn(f"{path}: subdivision level {asked} would make {corners.size * 4 ** (asked - 1):,} faces "
                      f"(at most {subdiv.FACE_LIMIT:,}); refined to level {level}", path)
    return level


def _group_triangles(
    path: str, tri_face: np.ndarray, n_faces: int, subsets: list[np.ndarray], problems: Problems
) -> tuple[np.ndarray, list[tuple[int, int]], bool]:
    """(triangle order, groups, whether a last group holds faces in no subset)."""
    n = len(subsets)
    group_of_face = np.full(n_faces, n, dtype=np.int64)
    for i in range(n - 1, -1, -1):  # backwards, so the first subset listing a face wins
        faces = np.asarray(subsets[i], dtype=np.int64)
        outside = (faces < 0) | (faces >= n_faces)
        if outside.any():
            problems.warn(
                f"{path}: GeomSubset {i} lists {int(outside.sum())} face indices outside the mesh's {n_faces} faces; "
                "they are ignored",
                path,
            )
            faces = faces[~outside]
        group_of_face[faces] = i
    tri_group = group_of_face[tri_face]
    order = np.argsort(tri_group, kind="stable")
    sizes = np.bincount(tri_group, minlength=n + 1)
    firsts = np.cumsum(sizes) - sizes
    groups = [(int(firsts[i]), int(sizes[i])) for i in range(n)]
    rest = bool(sizes[n] > 0)
    if rest:
        groups.append((int(firsts[n]), int(sizes[n])))
    return order, groups, rest


def tangent_frames(
    positions: np.ndarray,
    normals: np.ndarray,
    uvs: np.ndarray,
    indices: np.ndarray,
    point_of_corner: np.ndarray,
    faces: tuple[np.ndarray, np.ndarray] | None = None,
) -> np.ndarray:
    """(N, 4) float32 tangents (xyz unit, along +u; w = +-1 handedness) per output vertex.

    positions (N, 3), normals (N, 3) unit, uvs (N, 2), indices (M, 3) triangles over the N
    vertices, point_of_corner (N,): the authored point each vertex came from (vertices of one point
    with the same UV and handedness are smoothed together). faces: (face of each triangle (M,),
    face of each vertex (N,)) when the triangles come from polygons, so that a polygon counts once
    however it was split; None: every triangle is a face of its own (every vertex in one of them).
    See the module docstring for the method.
    """
    p = np.asarray(positions, dtype=np.float32)
    t = np.ascontiguousarray(uvs, dtype=np.float32)
    n = len(p)
    i0, i1, i2 = indices[:, 0], indices[:, 1], indices[:, 2]
    e1, e2 = p[i1] - p[i0], p[i2] - p[i0]
    d1, d2 = t[i1] - t[i0], t[i2] - t[i0]
    r = d1[:, 0] * d2[:, 1] - d2[:, 0] * d1[:, 1]  # twice the signed UV area
    sign = np.sign(r)  # 0 for triangles without a UV gradient: they add nothing
    # Lengyel's sdir, tdir times |r|: the directions of +u and +v, weighted by the triangle's area.
    sdir = (e1 * d2[:, 1:2] - e2 * d1[:, 1:2]) * sign[:, None]
    tdir = (e2 * d1[:, 0:1] - e1 * d2[:, 0:1]) * sign[:, None]
    if faces is None:  # one face per triangle: vertices take the sum over the triangles using them
        owner, source = indices.reshape(-1), np.repeat(np.arange(len(indices)), 3)
    else:  # one contribution per polygon to each of its vertices
        tri_face, corner_face = faces
        n_faces = int(corner_face.max()) + 1 if len(corner_face) else 0
        sign = np.bincount(tri_face, sign, n_faces)
        sdir = np.stack([np.bincount(tri_face, sdir[:, k], n_faces) for k in range(3)], axis=1)
        tdir = np.stack([np.bincount(tri_face, tdir[:, k], n_faces) for k in range(3)], axis=1)
        owner, source = np.arange(n), corner_face
    handed = np.bincount(owner, sign[source], n) < 0.0
    # Weld key: a 64-bit hash of (point, u bits, v bits, handedness); a collision (odds ~N^2 / 2^64)
    # would only smooth two tangents together.
    bits = t.view(np.uint32).astype(np.uint64)
    key = np.asarray(point_of_corner, dtype=np.uint64) * np.uint64(0x9E3779B97F4A7C15)
    key ^= bits[:, 0] * np.uint64(0xC2B2AE3D27D4EB4F)
    key ^= bits[:, 1] * np.uint64(0x165667B19E3779F9)
    key ^= handed.astype(np.uint64)
    _, weld = np.unique(key, return_inverse=True)
    weld = weld.reshape(-1)
    groups = int(weld.max()) + 1
    tan = np.empty((n, 3), dtype=np.float32)
    bit = np.empty((n, 3), dtype=np.float32)
    for k in range(3):
        tan[:, k] = np.bincount(weld[owner], sdir[source, k], groups)[weld]
        bit[:, k] = np.bincount(weld[owner], tdir[source, k], groups)[weld]

    nrm = np.asarray(normals, dtype=np.float32)
    tan -= nrm * np.einsum("ij,ij->i", nrm, tan)[:, None]  # Gram-Schmidt against the normal
    length = np.sqrt(np.einsum("ij,ij->i", tan, tan))
    degenerate = length < 1e-12
    if degenerate.any():  # no UV gradient: any unit vector perpendicular to the normal
        helper = np.where(np.abs(nrm[:, :1]) < 0.9, _X, _Y)
        fallback = cross(nrm[degenerate], helper[degenerate])
        fallback /= np.maximum(np.linalg.norm(fallback, axis=1, keepdims=True), 1e-30)
        tan[degenerate] = fallback
        length[degenerate] = 1.0
    out = np.empty((n, 4), dtype=np.float32)
    out[:, :3] = tan / length[:, None]
    out[:, 3] = np.where(np.einsum("ij,ij->i", cross(nrm, out[:, :3]), bit) < 0.0, -1.0, 1.0)
    return out


_X = np.array([[1.0, 0.0, 0.0]], dtype=np.float32)
_Y = np.array([[0.0, 1.0, 0.0]], dtype=np.float32)


def _authored_normals(mesh: Any, time: Any) -> tuple[Any, str, str] | None:
    """(values, interpolation, attribute name) of the mesh's authored normals, or None."""
    primvar = UsdGeom.PrimvarsAPI(mesh.GetPrim()).GetPrimvar("normals")
    if primvar and primvar.HasAuthoredValue():
        values = primvar.ComputeFlattened(time)
        if values is not None and len(values):
            return values, str(primvar.GetInterpolation()), "primvars:normals"
    attr = mesh.GetNormalsAttr()
    if attr.HasAuthoredValue():
        values = attr.Get(time)
        if values is not None and len(values):
            return values, str(mesh.GetNormalsInterpolation()), "normals"
    return None


_TEXCOORD2_TYPES = (
    Sdf.ValueTypeNames.TexCoord2f,
    Sdf.ValueTypeNames.TexCoord2d,
    Sdf.ValueTypeNames.TexCoord2h,
)
_FLOAT2_TYPES = (*_TEXCOORD2_TYPES, Sdf.ValueTypeNames.Float2, Sdf.ValueTypeNames.Double2, Sdf.ValueTypeNames.Half2)


def _uv_primvar(mesh: Any, uv_set: str | None, problems: Problems) -> Any:
    """The primvar holding the mesh's texture coordinates (see the module docstring), or None."""
    api = UsdGeom.PrimvarsAPI(mesh.GetPrim())
    if uv_set:
        named = api.GetPrimvar(uv_set)
        if named and named.HasAuthoredValue() and named.GetTypeName().scalarType in _FLOAT2_TYPES:
            return named
    st = api.GetPrimvar("st")
    found = st if st and st.HasAuthoredValue() else None
    if found is None:
        found = next(
            (pv for pv in api.GetPrimvarsWithAuthoredValues() if pv.GetTypeName().scalarType in _TEXCOORD2_TYPES), None
        )
    if uv_set and uv_set != "st":
        path = str(mesh.GetPath())
        instead = f"using {found.GetAttr().GetName()}" if found is not None else "the mesh has no UVs"
        problems.warn(f"{path}: its material reads UV set primvars:{uv_set}, which it lacks; {instead}", path)
    return found


def _per_corner(
    values: Any, interpolation: str, counts: np.ndarray, corners: np.ndarray, n_points: int, width: int
) -> np.ndarray | None:
    """(C, width) float64 values for every face corner, or None when the count does not fit."""
    array = np.asarray(values, dtype=np.float64).reshape(-1, width)
    n = len(array)
    if interpolation == UsdGeom.Tokens.constant and n >= 1:
        return np.repeat(array[:1], corners.size, axis=0)
    if interpolation == UsdGeom.Tokens.uniform and n == counts.size:
        return np.repeat(array, counts, axis=0)
    if interpolation in (UsdGeom.Tokens.vertex, UsdGeom.Tokens.varying) and n == n_points:
        return array[corners]
    if interpolation == UsdGeom.Tokens.faceVarying and n == corners.size:
        return array
    return None


def _smooth_normals(
    points: np.ndarray, point_of_corner: np.ndarray, triangles: np.ndarray, faces: tuple[np.ndarray, np.ndarray]
) -> np.ndarray:
    """(N, 3) unit normals per output corner: the area-weighted average of the normals of the faces
    around the corner's point. A face's vector is the sum of its triangles' cross products (each
    twice the triangle's area), so a polygon counts once whatever its triangulation."""
    p = np.asarray(points, dtype=np.float32)
    tri_face, corner_face = faces
    owners = point_of_corner[triangles]  # (M, 3) the point of each triangle corner
    a = p[owners[:, 0]]
    area = cross(p[owners[:, 1]] - a, p[owners[:, 2]] - a)
    n_faces = int(corner_face.max()) + 1
    face = np.stack([np.bincount(tri_face, area[:, k], n_faces) for k in range(3)], axis=1)
    accumulated = np.stack(
        [np.bincount(point_of_corner, face[corner_face, k], len(p)) for k in range(3)], axis=1
    )
    length = np.sqrt(np.einsum("ij,ij->i", accumulated, accumulated))[:, None]
    ok = length > 1e-30
    unit = np.where(ok, accumulated / np.where(ok, length, 1.0), np.array([0.0, 1.0, 0.0]))
    return np.asarray(unit[point_of_corner], dtype=np.float32)


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise cross product of (N, 3) arrays (several times faster than np.cross on small rows)."""
    out = np.empty(np.broadcast_shapes(a.shape, b.shape), dtype=np.result_type(a, b))
    out[:, 0] = a[:, 1] * b[:, 2] - a[:, 2] * b[:, 1]
    out[:, 1] = a[:, 2] * b[:, 0] - a[:, 0] * b[:, 2]
    out[:, 2] = a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]
    return out
