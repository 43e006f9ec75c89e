"""Helpers for tests that write real USD files with usd-core and check what the engine made of them.

Matrices returned here are in the engine's convention (column vectors, translation in the last
column) and are built independently of engine/scene/xform.py: TRS through pyglm, USD's side
through Gf, so a test that compares the two checks the loader rather than itself.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from pxr import Gf, Sdf, Usd, UsdGeom, UsdShade
from pyglm import glm

from engine.world import World


def new_stage(
    tmp_path: Path, name: str = "scene.usda", up_axis: str = "Y", meters_per_unit: float | None = 1.0
) -> tuple[Usd.Stage, Path]:
    """A new stage saved at tmp_path/name, with upAxis and metersPerUnit authored (None: not)."""
    path = tmp_path / name
    stage = Usd.Stage.CreateNew(str(path))
    UsdGeom.SetStageUpAxis(stage, up_axis)
    if meters_per_unit is not None:
        UsdGeom.SetStageMetersPerUnit(stage, meters_per_unit)
    return stage, path


def trs_matrix(translation, rotation, scale) -> np.ndarray:
    """(4, 4) T * R * S by pyglm from translation (3,), quaternion (w, x, y, z) and scale (3,)."""
    w, x, y, z = (float(c) for c in rotation)
    m = (
        glm.translate(glm.dmat4(1.0), glm.dvec3(*map(float, translation)))
        * glm.mat4_cast(glm.dquat(w, x, y, z))
        * glm.scale(glm.dmat4(1.0), glm.dvec3(*map(float, scale)))
    )
    return np.array(m, dtype=np.float64)


def engine_world_matrices(world: World) -> dict[str, np.ndarray]:
    """prim path -> (4, 4) world matrix composed from the TransformStore's TRS and parent arrays."""
    store = world.transforms
    cache: dict[int, np.ndarray] = {}

    def world_of(row: int) -> np.ndarray:
        if row not in cache:
            local = trs_matrix(store.translation[row], store.rotation[row], store.scale[row])
            parent = int(store.parent[row])
            cache[row] = local if parent < 0 else world_of(parent) @ local
        return cache[row]

    out = {}
    for path in world.paths():
        entity = world.entity(path)
        assert entity is not None
        out[path] = world_of(store.row_of(entity))
    return out


def local_matrix(world: World, path: str) -> np.ndarray:
    """(4, 4) local T * R * S of the entity of prim `path`."""
    store = world.transforms
    entity = world.entity(path)
    assert entity is not None, path
    row = store.row_of(entity)
    return trs_matrix(store.translation[row], store.rotation[row], store.scale[row])


def gf_local(stage: Usd.Stage, path: str) -> np.ndarray:
    """(4, 4) engine-convention local matrix of prim `path` as Gf computes it."""
    m = UsdGeom.Xformable(stage.GetPrimAtPath(path)).GetLocalTransformation(Usd.TimeCode.EarliestTime())
    return np.array(m).T


def gf_world(stage: Usd.Stage, path: str, up_axis: str = "Y", meters_per_unit: float = 1.0) -> np.ndarray:
    """(4, 4) engine-convention world matrix of prim `path` by Gf, after the stage correction
    (Z-up turned to Y-up by -90 degrees about X, lengths times metersPerUnit)."""
    xformable = UsdGeom.Xformable(stage.GetPrimAtPath(path))
    usd = xformable.ComputeLocalToWorldTransform(Usd.TimeCode.EarliestTime())
    correction = Gf.Matrix4d(1.0)
    if up_axis == "Z":
        correction = Gf.Matrix4d().SetRotate(Gf.Rotation(Gf.Vec3d(1, 0, 0), -90.0))
    correction = correction * Gf.Matrix4d().SetScale(Gf.Vec3d(meters_per_unit))
    return np.array(usd * correction).T  # row vectors: the correction applies after the prim's world


def add_mesh(
    stage: Usd.Stage,
    path: str,
    points,
    counts,
    indices,
    orientation: str | None = None,
) -> UsdGeom.Mesh:
    """A polygonal (subdivisionScheme none) Mesh prim from plain lists."""
    mesh = UsdGeom.Mesh.Define(stage, path)
    mesh.CreatePointsAttr([Gf.Vec3f(*map(float, p)) for p in points])
    mesh.CreateFaceVertexCountsAttr(list(counts))
    mesh.CreateFaceVertexIndicesAttr(list(indices))
    mesh.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
    if orientation is not None:
        mesh.CreateOrientationAttr(orientation)
    return mesh


def quad_mesh(stage: Usd.Stage, path: str, orientation: str | None = None) -> UsdGeom.Mesh:
    """A 2 x 1 quad in the XY plane, counter-clockwise seen from +Z."""
    return add_mesh(stage, path, [(0, 0, 0), (2, 0, 0), (2, 1, 0), (0, 1, 0)], [4], [0, 1, 2, 3], orientation)


def preview_material(
    stage: Usd.Stage,
    path: str,
    diffuse=(0.18, 0.18, 0.18),
    metallic: float | None = None,
    roughness: float | None = None,
    emissive=None,
) -> UsdShade.Material:
    """A Material with a UsdPreviewSurface at path/Surface holding the given constants."""
    material = UsdShade.Material.Define(stage, path)
    shader = UsdShade.Shader.Define(stage, f"{path}/Surface")
    shader.CreateIdAttr("UsdPreviewSurface")
    shader.CreateInput("diffuseColor", Sdf.ValueTypeNames.Color3f).Set(Gf.Vec3f(*diffuse))
    if metallic is not None:
        shader.CreateInput("metallic", Sdf.ValueTypeNames.Float).Set(metallic)
    if roughness is not None:
        shader.CreateInput("roughness", Sdf.ValueTypeNames.Float).Set(roughness)
    if emissive is not None:
        shader.CreateInput("emissiveColor", Sdf.ValueTypeNames.Color3f).Set(Gf.Vec3f(*emissive))
    material.CreateSurfaceOutput().ConnectToSource(shader.ConnectableAPI(), "surface")
    return material


def bind(prim: Usd.Prim, material: UsdShade.Material) -> None:
    UsdShade.MaterialBindingAPI.Apply(prim).Bind(material)


def triangle_areas(positions: np.ndarray, indices: np.ndarray) -> np.ndarray:
    """(M,) areas of the triangles."""
    p = positions.astype(np.float64)
    a, b, c = p[indices[:, 0]], p[indices[:, 1]], p[indices[:, 2]]
    return 0.5 * np.linalg.norm(np.cross(b - a, c - a), axis=1)


def triangle_normals(positions: np.ndarray, indices: np.ndarray) -> np.ndarray:
    """(M, 3) unit geometric normals by the right-hand rule (counter-clockwise = front)."""
    p = positions.astype(np.float64)
    a, b, c = p[indices[:, 0]], p[indices[:, 1]], p[indices[:, 2]]
    n = np.cross(b - a, c - a)
    return n / np.linalg.norm(n, axis=1, keepdims=True)
