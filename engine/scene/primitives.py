"""UsdGeom implicit surfaces -> MeshData: Sphere, Cube, Cylinder, Cone, Capsule and Plane tessellated.

Shapes follow the UsdGeom schema definitions (openusd.org, UsdGeomSphere ... UsdGeomPlane): centred
on the origin, in the prim's units, the spine along ``axis`` (``X``, ``Y`` or ``Z``; default Z).
Cylinder and Cone span ``height`` along the spine (the cone's apex at +height/2), Capsule adds
hemispherical caps of ``radius`` beyond it; ``Cylinder_1`` and ``Capsule_1`` have a ``radiusTop``
and a ``radiusBottom``. Plane lies across its axis with ``width`` and ``length`` along
(X: z, y), (Y: x, z), (Z: x, y) as the schema's table says.

Shapes are built around +Z and turned onto X or Y by a cyclic permutation of the axes (x, y, z) ->
(z, x, y) or (y, z, x): a rotation, the same basis UsdImaging's mesh generators use. Surfaces of
revolution get :data:`SEGMENTS` slices around the spine and smooth normals, caps flat normals;
uvs run u = angle / 2 pi around the spine and v from 0 at the bottom to 1 at the top. Triangles are
counter-clockwise seen from outside.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from engine.components.render import MeshData
from engine.geometry import box
from engine.scene import read
from engine.scene.mesh import tangent_frames
from engine.scene.problems import Problems

#: Slices around the spine of every surface of revolution.
SEGMENTS = 48
#: Rings from pole to pole of a sphere (a capsule's caps get half as many each).
RINGS = 24

#: Schema classes handled here, by the name their prims carry.
TYPES = ("Sphere", "Cube", "Cylinder", "Cylinder_1", "Cone", "Capsule", "Capsule_1", "Plane")


def is_primitive(prim: Any) -> bool:
    return str(prim.GetTypeName()) in TYPES


#: What an implicit surface's tessellation is made from: (type name, ((parameter, value), ...)).
Shape = tuple[str, tuple[tuple[str, Any], ...]]


#: (type name, attribute) -> the schema's fallback dimension (the schemas do not change in a process).
_FALLBACKS: dict[tuple[str, str], float] = {}


def tessellate(prim: Any, time: Any, problems: Problems) -> MeshData:
    """The MeshData of implicit-surface prim `prim` (one of :data:`TYPES`) at `time`. A dimension
    that is not a finite number in [0, read.MAX_MATRIX_ENTRY] is the schema's fallback (warned)."""
    return build(shape(prim, time, problems))


def shape(prim: Any, time: Any, problems: Problems) -> Shape:
    """Everything :func:`build` reads of implicit-surface prim `prim` at `time`: its type, ``axis``
    where the type has one, and its dimensions, each checked (see tessellate; the warnings are the
    prim's). Two prims of equal shapes tessellate to identical MeshData, so a load shares one mesh
    between them (engine/scene/convert.py); nothing else of the prim (colours, doubleSided, its
    material) enters the tessellation."""
    kind = str(prim.GetTypeName())

    def get(name: str) -> float:
        default = _FALLBACKS.get((kind, name))
        if default is None:
            fallback = prim.GetPrimDefinition().GetAttributeFallbackValue(name)
            default = _FALLBACKS[(kind, name)] = float(fallback) if fallback is not None else 1.0
        return read.number(prim.GetAttribute(name), time, problems, default, ge=0, le=read.MAX_MATRIX_ENTRY)

    if kind not in TYPES:
        raise ValueError(f"{prim.GetPath()}: {kind} is not an implicit surface this module tessellates")
    axis = "Z"
    if kind not in ("Sphere", "Cube"):
        axis = read.token(prim.GetAttribute("axis"), time, problems, "Z", ("X", "Y", "Z"))
    # Read in the order (and as often) as tessellation always has, so the warnings stay the same.
    if kind == "Sphere":
        params: tuple[tuple[str, Any], ...] = (("radius", get("radius")),)
    elif kind == "Cube":
        params = (("size", get("size")),)
    elif kind in ("Cylinder", "Capsule"):
        radius, _, height = get("radius"), get("radius"), get("height")
        params = (("radius", radius), ("height", height))
    elif kind in ("Cylinder_1", "Capsule_1"):
        params = (("radiusBottom", get("radiusBottom")), ("radiusTop", get("radiusTop")), ("height", get("height")))
    elif kind == "Cone":
        params = (("radius", get("radius")), ("height", get("height")))
    else:  # Plane
        params = (("width", get("width")), ("length", get("length")))
    if kind != "Cube" and kind != "Sphere":
        params = (("axis", axis), *params)
    return kind, params


def shape_name(of: Shape) -> str:
    """A readable key for a mesh tessellated from `of`, which no prim path can equal:
    ``Cube(size=1.0)``, ``Cylinder(axis='Y', radius=0.5, height=2.0)`` (values by repr, exact)."""
    kind, params = of
    return f"{kind}({', '.join(f'{name}={value!r}' for name, value in params)})"


def build(of: Shape) -> MeshData:
    """The MeshData of shape `of` (see :func:`shape`); a new one every call."""
    kind, params = of
    p = dict(params)
    axis = p.get("axis", "Z")
    if kind == "Sphere":
        mesh = sphere(p["radius"])
    elif kind == "Cube":
        size = p["size"]
        if size <= 0:
            return _empty()
        mesh = box(size)
        assert mesh.uvs is not None
        mesh.tangents = tangent_frames(mesh.positions, mesh.normals, mesh.uvs, mesh.indices, np.arange(24))
    elif kind == "Cylinder":
        mesh = cylinder(p["radius"], p["radius"], p["height"])
    elif kind == "Cylinder_1":
        mesh = cylinder(p["radiusBottom"], p["radiusTop"], p["height"])
    elif kind == "Cone":
        mesh = cylinder(p["radius"], 0.0, p["height"])
    elif kind == "Capsule":
        mesh = capsule(p["radius"], p["radius"], p["height"])
    elif kind == "Capsule_1":
        mesh = capsule(p["radiusBottom"], p["radiusTop"], p["height"])
    elif kind == "Plane":
        return plane(p["width"], p["length"], axis)
    else:
        raise ValueError(f"{kind} is not an implicit surface this module tessellates")
    return _onto_axis(mesh, axis)


def sphere(radius: float, segments: int = SEGMENTS, rings: int = RINGS) -> MeshData:
    """Sphere of `radius`, poles on +-Z."""
    theta = np.linspace(0.0, math.pi, rings + 1)  # from the +Z pole down
    normal_r, normal_z = np.sin(theta), np.cos(theta)
    return _revolve(radius * normal_r, radius * normal_z, normal_r, normal_z, segments)


def cylinder(radius_bottom: float, radius_top: float, height: float, segments: int = SEGMENTS) -> MeshData:
    """Capped cylinder (a cone when `radius_top` is 0) from z = -height/2 to +height/2."""
    h = height / 2.0
    slope = math.atan2(radius_bottom - radius_top, height) if height > 0 else 0.0
    side = _revolve(
        np.array([radius_top, radius_bottom]),
        np.array([h, -h]),
        np.full(2, math.cos(slope)),
        np.full(2, math.sin(slope)),
        segments,
    )
    parts = [side]
    if radius_top > 0:
        parts.append(_disk(radius_top, h, 1.0, segments))
    if radius_bottom > 0:
        parts.append(_disk(radius_bottom, -h, -1.0, segments))
    return _merge(parts)


def capsule(radius_bottom: float, radius_top: float, height: float, segments: int = SEGMENTS) -> MeshData:
    """Cylinder of `height` between z = -height/2 and +height/2 with hemispherical caps beyond."""
    h = height / 2.0
    half = max(RINGS // 2, 2)
    top = np.linspace(0.0, math.pi / 2.0, half + 1)
    bottom = np.linspace(math.pi / 2.0, math.pi, half + 1)
    nr = np.concatenate([np.sin(top), np.sin(bottom)])
    nz = np.concatenate([np.cos(top), np.cos(bottom)])
    r = np.concatenate([radius_top * np.sin(top), radius_bottom * np.sin(bottom)])
    z = np.concatenate([h + radius_top * np.cos(top), -h + radius_bottom * np.cos(bottom)])
    return _revolve(r, z, nr, nz, segments)


def plane(width: float, length: float, axis: str = "Z") -> MeshData:
    """Two triangles across `axis`, facing +axis, `width` and `length` along the schema's axes."""
    hw, hl = width / 2.0, length / 2.0
    u_axis, v_axis, n_axis = {"X": (2, 1, 0), "Y": (0, 2, 1), "Z": (0, 1, 2)}.get(axis, (0, 1, 2))
    corners = np.array([(-hw, -hl), (hw, -hl), (hw, hl), (-hw, hl)])
    positions = np.zeros((4, 3))
    positions[:, u_axis], positions[:, v_axis] = corners[:, 0], corners[:, 1]
    normal = np.zeros(3)
    normal[n_axis] = 1.0
    indices = np.array([[0, 1, 2], [0, 2, 3]])
    if np.dot(np.cross(positions[1] - positions[0], positions[2] - positions[0]), normal) < 0:
        indices = indices[:, [0, 2, 1]]  # keep counter-clockwise seen from +axis
    uvs = np.array([(0, 0), (1, 0), (1, 1), (0, 1)], dtype=np.float64)
    return _finish(positions, np.tile(normal, (4, 1)), uvs, indices)


def _revolve(r: np.ndarray, z: np.ndarray, nr: np.ndarray, nz: np.ndarray, segments: int) -> MeshData:
    """Surface of revolution of the profile (r, z) listed top to bottom, with profile normals
    (nr, nz), around +Z; the seam column is duplicated for its uvs."""
    phi = np.linspace(0.0, 2.0 * math.pi, segments + 1)
    c, s = np.cos(phi)[None, :], np.sin(phi)[None, :]
    positions = np.stack(np.broadcast_arrays(r[:, None] * c, r[:, None] * s, z[:, None]), axis=-1).reshape(-1, 3)
    normals = np.stack(np.broadcast_arrays(nr[:, None] * c, nr[:, None] * s, nz[:, None]), axis=-1).reshape(-1, 3)
    span = float(z[0] - z[-1]) or 1.0
    v = (z - z[-1]) / span
    uvs = np.stack(np.broadcast_arrays(phi[None, :] / (2.0 * math.pi), v[:, None]), axis=-1).reshape(-1, 2)
    i, j = np.meshgrid(np.arange(len(r) - 1), np.arange(segments), indexing="ij")
    a = (i * (segments + 1) + j).ravel()
    b, cc, d = a + 1, a + segments + 1, a + segments + 2
    indices = np.concatenate([np.stack([a, cc, b], 1), np.stack([b, cc, d], 1)])
    return _finish(positions, normals, uvs, indices)


def _disk(radius: float, z: float, facing: float, segments: int) -> MeshData:
    """A flat cap of `radius` at height `z`, facing +Z (`facing` 1) or -Z (-1)."""
    phi = np.linspace(0.0, 2.0 * math.pi, segments + 1)
    ring = np.stack([radius * np.cos(phi), radius * np.sin(phi), np.full_like(phi, z)], axis=1)
    positions = np.concatenate([[(0.0, 0.0, z)], ring])
    uvs = np.concatenate([[(0.5, 0.5)], np.stack([0.5 + 0.5 * np.cos(phi), 0.5 + 0.5 * facing * np.sin(phi)], 1)])
    j = np.arange(segments)
    indices = np.stack([np.zeros_like(j), j + 1, j + 2], axis=1)
    if facing < 0:
        indices = indices[:, [0, 2, 1]]
    return _finish(positions, np.tile((0.0, 0.0, facing), (len(positions), 1)), uvs, indices)


def _finish(positions: np.ndarray, normals: np.ndarray, uvs: np.ndarray, indices: np.ndarray) -> MeshData:
    normals = normals / np.maximum(np.linalg.norm(normals, axis=1, keepdims=True), 1e-30)
    indices = np.asarray(indices, dtype=np.int64)
    return MeshData(
        positions=np.ascontiguousarray(positions, dtype=np.float32),
        normals=np.ascontiguousarray(normals, dtype=np.float32),
        indices=np.ascontiguousarray(indices, dtype=np.uint32),
        uvs=np.ascontiguousarray(uvs, dtype=np.float32),
        tangents=tangent_frames(positions, normals, uvs, indices, np.arange(len(positions))),
    )


def _merge(parts: list[MeshData]) -> MeshData:
    offsets = np.cumsum([0] + [len(p.positions) for p in parts[:-1]])
    uvs = [p.uvs for p in parts if p.uvs is not None]
    tangents = [p.tangents for p in parts if p.tangents is not None]
    return MeshData(
        positions=np.concatenate([p.positions for p in parts]),
        normals=np.concatenate([p.normals for p in parts]),
        indices=np.concatenate([p.indices + np.uint32(o) for p, o in zip(parts, offsets, strict=True)]),
        uvs=np.concatenate(uvs) if len(uvs) == len(parts) else None,
        tangents=np.concatenate(tangents) if len(tangents) == len(parts) else None,
    )


def _onto_axis(mesh: MeshData, axis: str) -> MeshData:
    """`mesh` built around +Z, turned so that +Z becomes +`axis` (a cyclic axis permutation)."""
    order = {"X": [2, 0, 1], "Y": [1, 2, 0]}.get(axis)
    if order is None:
        return mesh
    mesh.positions = np.ascontiguousarray(mesh.positions[:, order])
    mesh.normals = np.ascontiguousarray(mesh.normals[:, order])
    if mesh.tangents is not None:
        mesh.tangents = np.ascontiguousarray(mesh.tangents[:, [*order, 3]])
    return mesh


def _empty() -> MeshData:
    empty = np.zeros((0, 3), np.float32)
    return MeshData(positions=empty, normals=empty.copy(), indices=np.zeros((0, 3), np.uint32))

