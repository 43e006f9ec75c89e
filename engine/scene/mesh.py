"""UsdGeom.Mesh -> MeshData: triangulation, winding, normals and UVs, de-indexed per face corner.

What comes out (see :class:`engine.components.render.MeshData`): one vertex per face corner of
every kept face (no sharing between faces, so faceVarying normals and UVs need no splitting),
float32 positions (N, 3) in the prim's local units, unit float32 normals (N, 3), optional float32
UVs (N, 2) and uint32 triangles (M, 3), counter-clockwise seen from the front.

- Faces are triangulated as fans from their first corner: exact for convex faces, which is what
  USD exporters write; a concave n-gon may come out folded (documented limitation).
- Faces with fewer than three corners and faces listed in ``holeIndices`` are dropped.
- ``orientation = "leftHanded"`` meshes have their winding flipped so fronts stay counter-clockwise.
- Normals: ``primvars:normals`` if authored, else the ``normals`` attribute, with constant,
  uniform, vertex, varying or faceVarying interpolation (indexed primvars are flattened); else
  smooth area-weighted vertex normals computed from the (re-wound) triangles.
- UVs: ``primvars:st`` if authored, else the first texCoord2f-role float2 primvar, else None.
- Subdivision surfaces (``subdivisionScheme`` other than ``none``) are drawn as their control cage.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
from pxr import Sdf, UsdGeom

from engine.components.render import MeshData

Warn = Callable[[str], None]


def read_mesh(mesh: Any, time: Any, warn: Warn) -> MeshData | None:
    """Triangulated MeshData of UsdGeom.Mesh `mesh` at Usd.TimeCode `time`, or None (with a
    warning through `warn`) when it has nothing drawable or its topology is broken."""
    path = str(mesh.GetPath())
    points_value = mesh.GetPointsAttr().Get(time)
    counts_value = mesh.GetFaceVertexCountsAttr().Get(time)
    indices_value = mesh.GetFaceVertexIndicesAttr().Get(time)
    if not points_value or not counts_value or not indices_value:
        warn(f"{path}: mesh has no points, faceVertexCounts or faceVertexIndices; not drawn")
        return None
    points = np.asarray(points_value, dtype=np.float64).reshape(-1, 3)
    counts = np.asarray(counts_value, dtype=np.int64)
    corners = np.asarray(indices_value, dtype=np.int64)
    if int(counts.sum()) != corners.size or (counts < 0).any():
        warn(
            f"{path}: faceVertexCounts sum to {int(counts.sum())} but faceVertexIndices has "
            f"{corners.size} entries; mesh not drawn"
        )
        return None
    if corners.size and (corners.min() < 0 or corners.max() >= len(points)):
        warn(
            f"{path}: faceVertexIndices reach outside the {len(points)} points "
            f"(range {int(corners.min())}..{int(corners.max())}); mesh not drawn"
        )
        return None

    keep = counts >= 3
    small = int((~keep).sum())
    if small:
        warn(f"{path}: {small} face(s) with fewer than 3 vertices in faceVertexCounts skipped")
    holes = mesh.GetHoleIndicesAttr().Get(time)
    if holes:
        hole_ids = np.asarray(holes, dtype=np.int64)
        keep[hole_ids[(hole_ids >= 0) & (hole_ids < counts.size)]] = False
    if not keep.any():
        warn(f"{path}: mesh has no face with 3 or more vertices; not drawn")
        return None

    # Fan triangles over the kept faces, as indices into the original face-corner array.
    starts = np.cumsum(counts) - counts
    kept_counts = counts[keep]
    kept_starts = starts[keep]
    fan = kept_counts - 2
    tri_start = np.repeat(kept_starts, fan)
    k = np.arange(int(fan.sum())) - np.repeat(np.cumsum(fan) - fan, fan)
    triangles = np.stack([tri_start, tri_start + k + 1, tri_start + k + 2], axis=1)
    if mesh.GetOrientationAttr().Get(time) == UsdGeom.Tokens.leftHanded:
        triangles = triangles[:, [0, 2, 1]]

    # Keep only the corners of kept faces and renumber the triangles onto them.
    corner_kept = np.repeat(keep, counts)
    renumber = np.cumsum(corner_kept) - 1
    point_of_corner = corners[corner_kept]
    positions = points[point_of_corner]
    indices = renumber[triangles]

    def per_corner(values: Any, interpolation: str, what: str, width: int) -> np.ndarray | None:
        flat = _per_corner(values, interpolation, counts, corners, len(points), width)
        if flat is None:
            warn(
                f"{path}: {what} has {len(values)} values, which does not fit {interpolation!r} "
                f"interpolation ({len(points)} points, {counts.size} faces, {corners.size} corners); "
                "ignored"
            )
            return None
        return flat[corner_kept]

    normals: np.ndarray | None = None
    authored = _authored_normals(mesh, time)
    if authored is not None:
        values, interpolation, what = authored
        normals = per_corner(values, interpolation, what, 3)
    smooth = _smooth_normals(points, point_of_corner, indices)
    if normals is None:
        normals = smooth
    else:
        length = np.linalg.norm(normals, axis=1)
        bad = length < 1e-12
        normals = np.where(bad[:, None], smooth, normals / np.where(bad, 1.0, length)[:, None])

    uvs: np.ndarray | None = None
    st = _uv_primvar(mesh)
    if st is not None:
        values = st.ComputeFlattened(time)
        if values is not None and len(values):
            uvs = per_corner(values, st.GetInterpolation(), st.GetAttr().GetName(), 2)

    return MeshData(
        positions=np.ascontiguousarray(positions, dtype=np.float32),
        normals=np.ascontiguousarray(normals, dtype=np.float32),
        indices=np.ascontiguousarray(indices, dtype=np.uint32),
        uvs=None if uvs is None else np.ascontiguousarray(uvs, dtype=np.float32),
    )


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


def _uv_primvar(mesh: Any) -> Any:
    """The primvar holding the mesh's texture coordinates, or None."""
    api = UsdGeom.PrimvarsAPI(mesh.GetPrim())
    st = api.GetPrimvar("st")
    if st and st.HasAuthoredValue():
        return st
    for primvar in api.GetPrimvarsWithAuthoredValues():
        if primvar.GetTypeName().scalarType in _TEXCOORD2_TYPES:
            return primvar
    return None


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


def _smooth_normals(points: np.ndarray, point_of_corner: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """(N, 3) unit normals per output corner: the area-weighted average of the face normals
    around the corner's point (the cross product's length is twice the triangle's area)."""
    p = points[point_of_corner]
    a, b, c = p[triangles[:, 0]], p[triangles[:, 1]], p[triangles[:, 2]]
    face = np.cross(b - a, c - a)
    owners = point_of_corner[triangles].reshape(-1)  # the point of each triangle corner
    weights = np.repeat(face, 3, axis=0)
    accumulated = np.stack(
        [np.bincount(owners, weights=weights[:, k], minlength=len(points)) for k in range(3)], axis=1
    )
    length = np.linalg.norm(accumulated, axis=1, keepdims=True)
    fallback = np.array([0.0, 1.0, 0.0])
    unit = np.where(length > 1e-30, accumulated / np.where(length > 1e-30, length, 1.0), fallback)
    return np.asarray(unit[point_of_corner])
