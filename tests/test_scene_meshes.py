"""Meshes as real tools write them (engine/scene/mesh.py, primitives.py): primvar interpolations,
UV sets, winding, subsets, tangents, subdivision, degenerate data, implicit surfaces."""

from __future__ import annotations

import logging
import math

import numpy as np
import pytest
from pxr import Gf, Sdf, UsdGeom, UsdShade
from usd_helpers import add_mesh, bind, new_stage, preview_material, quad_mesh, triangle_areas, triangle_normals

from engine.components import MeshRenderer
from engine.scene import load_scene
from engine.world import World


@pytest.fixture
def world():
    w = World("mesh-test")
    yield w
    w.close()


def save(stage) -> None:
    stage.GetRootLayer().Save()


def warnings_about(caplog, text: str) -> list[str]:
    return [r.getMessage() for r in caplog.records if r.levelno >= logging.WARNING and text in r.getMessage()]


def renderer(world: World, path: str) -> MeshRenderer:
    entity = world.entity(path)
    assert entity is not None, path
    return world.component(entity, MeshRenderer)


# Two faces, a quad and a triangle sharing an edge: 5 points, 7 face corners.
TWO_POINTS = [(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0), (2, 0, 0)]
TWO_COUNTS = [4, 3]
TWO_INDICES = [0, 1, 2, 3, 1, 4, 2]
# Its triangles (fans from each face's first corner) in face-corner numbering.
TWO_TRIANGLES = np.array([[0, 1, 2], [0, 2, 3], [4, 5, 6]])


def two_mesh_corners(world: World, attribute: str) -> np.ndarray:
    """(3, 3, k) values of `attribute` of the /Two mesh read at its triangles' corners: what the
    triangles draw, however the loader shares (welds) vertices."""
    data = world.meshes["/Two"]
    values = getattr(data, attribute)
    assert values is not None
    assert data.indices.shape == (3, 3)
    return values[data.indices]


def two_faces(stage, path="/Two"):
    return add_mesh(stage, path, TWO_POINTS, TWO_COUNTS, TWO_INDICES)


# -- primvar interpolation, indexed or not -----------------------------------------------------

# interpolation -> (authored values, indices or None, expected value per face corner)
UV_CASES = {
    "constant": ([(0.5, 0.25)], None, [(0.5, 0.25)] * 7),
    "uniform": ([(0.1, 0.1), (0.9, 0.9)], None, [(0.1, 0.1)] * 4 + [(0.9, 0.9)] * 3),
    "vertex": (
        [(0, 0), (1, 0), (1, 1), (0, 1), (2, 0)],
        None,
        [(0, 0), (1, 0), (1, 1), (0, 1), (1, 0), (2, 0), (1, 1)],
    ),
    "varying": (
        [(0, 0), (1, 0), (1, 1), (0, 1), (2, 0)],
        None,
        [(0, 0), (1, 0), (1, 1), (0, 1), (1, 0), (2, 0), (1, 1)],
    ),
    "faceVarying": (
        [(0.0, 0.1), (0.2, 0.3), (0.4, 0.5), (0.6, 0.7), (0.8, 0.9), (1.0, 1.1), (1.2, 1.3)],
        None,
        [(0.0, 0.1), (0.2, 0.3), (0.4, 0.5), (0.6, 0.7), (0.8, 0.9), (1.0, 1.1), (1.2, 1.3)],
    ),
    "faceVarying indexed": (
        [(0, 0), (1, 1)],
        [0, 1, 1, 0, 0, 0, 1],
        [(0, 0), (1, 1), (1, 1), (0, 0), (0, 0), (0, 0), (1, 1)],
    ),
    "vertex indexed": (
        [(0, 0), (3, 3)],
        [0, 1, 0, 1, 1],
        [(0, 0), (3, 3), (0, 0), (3, 3), (3, 3), (1 * 3, 3), (0, 0)],
    ),
}


@pytest.mark.parametrize("case", list(UV_CASES))
def test_uv_primvar_interpolations(tmp_path, world, case):
    values, indices, expected = UV_CASES[case]
    stage, path = new_stage(tmp_path)
    mesh = two_faces(stage)
    interpolation = case.split()[0]
    st = UsdGeom.PrimvarsAPI(mesh).CreatePrimvar("st", Sdf.ValueTypeNames.TexCoord2fArray, interpolation)
    st.Set([Gf.Vec2f(*v) for v in values])
    if indices is not None:
        st.SetIndices(indices)
    save(stage)

    load_scene(path, world)

    np.testing.assert_allclose(two_mesh_corners(world, "uvs"), np.asarray(expected)[TWO_TRIANGLES], atol=1e-6)


@pytest.mark.parametrize("interpolation", ["constant", "uniform", "varying", "faceVarying"])
def test_normal_primvar_interpolations(tmp_path, world, interpolation):
    stage, path = new_stage(tmp_path)
    mesh = two_faces(stage)
    count = {"constant": 1, "uniform": 2, "varying": 5, "faceVarying": 7}[interpolation]
    values = [(0.0, math.sin(0.1 * i), math.cos(0.1 * i)) for i in range(count)]
    UsdGeom.PrimvarsAPI(mesh).CreatePrimvar("normals", Sdf.ValueTypeNames.Normal3fArray, interpolation).Set(values)
    save(stage)

    load_scene(path, world)

    expand = {
        "constant": [0] * 7,
        "uniform": [0, 0, 0, 0, 1, 1, 1],
        "varying": TWO_INDICES,
        "faceVarying": list(range(7)),
    }[interpolation]
    expected = np.asarray([values[i] for i in expand])[TWO_TRIANGLES]
    np.testing.assert_allclose(two_mesh_corners(world, "normals"), expected, atol=1e-6)


def test_primvar_of_the_wrong_length_warns_and_is_ignored(tmp_path, world, caplog):
    stage, path = new_stage(tmp_path)
    mesh = two_faces(stage)
    UsdGeom.PrimvarsAPI(mesh).CreatePrimvar("st", Sdf.ValueTypeNames.TexCoord2fArray, "faceVarying").Set(
        [(0, 0)] * 3
    )
    save(stage)

    load_scene(path, world)

    assert world.meshes["/Two"].uvs is None
    found = warnings_about(caplog, "/Two.primvars:st")
    assert len(found) == 1 and "faceVarying" in found[0]


def test_uv_set_is_the_one_the_material_reads(tmp_path, world):
    stage, path = new_stage(tmp_path)
    mesh = quad_mesh(stage, "/Quad")
    api = UsdGeom.PrimvarsAPI(mesh)
    api.CreatePrimvar("st", Sdf.ValueTypeNames.TexCoord2fArray, "vertex").Set([(9, 9)] * 4)
    api.CreatePrimvar("uvmap1", Sdf.ValueTypeNames.TexCoord2fArray, "vertex").Set([(0, 0), (1, 0), (1, 1), (0, 1)])
    (tmp_path / "tex.png").write_bytes(b"")  # missing content is fine: the UV set is what is checked
    material = preview_material(stage, "/Looks/M")
    shader = UsdShade.Shader(stage.GetPrimAtPath("/Looks/M/Surface"))
    reader = UsdShade.Shader.Define(stage, "/Looks/M/Reader")
    reader.CreateIdAttr("UsdPrimvarReader_float2")
    reader.CreateInput("varname", Sdf.ValueTypeNames.String).Set("uvmap1")
    texture = UsdShade.Shader.Define(stage, "/Looks/M/Tex")
    texture.CreateIdAttr("UsdUVTexture")
    texture.CreateInput("file", Sdf.ValueTypeNames.Asset).Set("./tex.png")
    float2 = Sdf.ValueTypeNames.Float2
    texture.CreateInput("st", float2).ConnectToSource(reader.CreateOutput("result", float2))
    shader.GetInput("diffuseColor").ConnectToSource(texture.CreateOutput("rgb", Sdf.ValueTypeNames.Float3))
    bind(mesh.GetPrim(), material)
    save(stage)

    load_scene(path, world)

    np.testing.assert_allclose(world.meshes["/Quad"].uvs, [(0, 0), (1, 0), (1, 1), (0, 1)])
    assert world.materials["/Looks/M"].textures["diffuseColor"].uv_set == "uvmap1"


# -- winding, sidedness, face sizes --------------------------------------------------------------


def test_left_handed_mesh_with_authored_normals_faces_them(tmp_path, world):
    stage, path = new_stage(tmp_path)
    mesh = quad_mesh(stage, "/Left", orientation=UsdGeom.Tokens.leftHanded)
    mesh.CreateNormalsAttr([(0, 0, -1)] * 4)
    mesh.SetNormalsInterpolation("vertex")
    save(stage)

    load_scene(path, world)

    data = world.meshes["/Left"]
    geometric = triangle_normals(data.positions, data.indices)
    assert np.allclose(geometric, (0, 0, -1))  # counter-clockwise about the authored normal
    assert np.allclose(data.normals, (0, 0, -1))


def test_double_sided_reaches_the_renderer(tmp_path, world):
    stage, path = new_stage(tmp_path)
    quad_mesh(stage, "/One")
    quad_mesh(stage, "/Two").CreateDoubleSidedAttr(True)
    save(stage)

    load_scene(path, world)

    assert renderer(world, "/One").double_sided is False
    assert renderer(world, "/Two").double_sided is True


def test_mixed_face_sizes_keep_area_and_winding(tmp_path, world):
    stage, path = new_stage(tmp_path)
    hexagon = [(math.cos(a), math.sin(a), 0) for a in np.linspace(0, 2 * math.pi, 6, endpoint=False)]
    points = [(0, 0, 0), (1, 0, 0), (0, 1, 0), *[(x + 3, y, z) for x, y, z in hexagon], (5, 0, 0), (6, 0, 0),
              (6, 1, 0), (5, 1, 0)]
    add_mesh(stage, "/Mixed", points, [3, 6, 4], [0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12])
    save(stage)

    load_scene(path, world)

    data = world.meshes["/Mixed"]
    assert data.indices.shape == (1 + 4 + 2, 3)
    assert triangle_areas(data.positions, data.indices).sum() == pytest.approx(0.5 + 3 * math.sqrt(3) / 2 + 1)
    assert np.allclose(triangle_normals(data.positions, data.indices), (0, 0, 1))


# -- GeomSubsets ------------------------------------------------------------------------------------


def test_geom_subsets_give_contiguous_groups_and_their_materials(tmp_path, world):
    stage, path = new_stage(tmp_path)
    # Four quads in a row; faces 0 and 2 red, face 3 blue, face 1 in no subset.
    points = [(x, y, 0) for x in range(5) for y in (0, 1)]
    indices = [i for f in range(4) for i in (2 * f, 2 * f + 2, 2 * f + 3, 2 * f + 1)]
    mesh = add_mesh(stage, "/Strip", points, [4] * 4, indices)
    red = preview_material(stage, "/Looks/Red", diffuse=(1, 0, 0))
    blue = preview_material(stage, "/Looks/Blue", diffuse=(0, 0, 1))
    grey = preview_material(stage, "/Looks/Grey")
    binding = UsdShade.MaterialBindingAPI.Apply(mesh.GetPrim())
    binding.Bind(grey)
    for name, faces, material in (("Red", [0, 2], red), ("Blue", [3], blue)):
        subset = binding.CreateMaterialBindSubset(name, faces)
        bind(subset.GetPrim(), material)
    save(stage)

    load_scene(path, world)

    data = world.meshes["/Strip"]
    r = renderer(world, "/Strip")
    assert data.groups == [(0, 4), (4, 2), (6, 2)]  # red (2 quads), blue (1), the rest (1)
    assert r.materials == ["/Looks/Red", "/Looks/Blue", "/Looks/Grey"] and r.material == "/Looks/Grey"
    centre_x = data.positions[data.indices].mean(axis=1)[:, 0]
    assert set(np.floor(centre_x[0:4]).astype(int)) == {0, 2}  # the red group holds faces 0 and 2
    assert set(np.floor(centre_x[4:6]).astype(int)) == {3}
    assert set(np.floor(centre_x[6:8]).astype(int)) == {1}


# -- tangents ------------------------------------------------------------------------------------------


def test_tangents_follow_u_with_handedness(tmp_path, world):
    stage, path = new_stage(tmp_path)
    for name, st in (("Right", [(0, 0), (1, 0), (1, 1), (0, 1)]), ("Mirrored", [(1, 0), (0, 0), (0, 1), (1, 1)])):
        mesh = quad_mesh(stage, f"/{name}")  # in the XY plane, normal +Z
        UsdGeom.PrimvarsAPI(mesh).CreatePrimvar("st", Sdf.ValueTypeNames.TexCoord2fArray, "vertex").Set(st)
    save(stage)

    load_scene(path, world)

    right = world.meshes["/Right"].tangents
    mirrored = world.meshes["/Mirrored"].tangents
    assert right is not None and right.shape == (4, 4) and right.dtype == np.float32
    np.testing.assert_allclose(right, [(1, 0, 0, 1)] * 4, atol=1e-6)  # +u along +X, bitangent +Y: right-handed
    np.testing.assert_allclose(mirrored, [(-1, 0, 0, -1)] * 4, atol=1e-6)  # +u along -X: mirrored
    assert world.meshes["/Right"].uvs is not None


def test_tangents_are_smooth_across_faces_sharing_points_and_uvs(tmp_path, world):
    stage, path = new_stage(tmp_path)
    # A cylinder strip around Z: the tangent (along +u, around the cylinder) must turn smoothly.
    n = 8
    points = [(math.cos(2 * math.pi * i / n), math.sin(2 * math.pi * i / n), z) for i in range(n + 1) for z in (0, 1)]
    indices = [j for i in range(n) for j in (2 * i, 2 * i + 2, 2 * i + 3, 2 * i + 1)]
    mesh = add_mesh(stage, "/Strip", points, [4] * n, indices)
    st = [(i / n, z) for i in range(n + 1) for z in (0, 1)]
    UsdGeom.PrimvarsAPI(mesh).CreatePrimvar("st", Sdf.ValueTypeNames.TexCoord2fArray, "vertex").Set(st)
    save(stage)

    load_scene(path, world)

    data = world.meshes["/Strip"]
    assert data.tangents is not None
    angle = np.arctan2(data.positions[:, 1], data.positions[:, 0])
    expected = np.stack([-np.sin(angle), np.cos(angle), np.zeros_like(angle)], axis=1)  # d/du around +Z
    shared = ~np.isclose(data.positions[:, 0], 1.0)  # the seam's points (x = 1) belong to one face each
    np.testing.assert_allclose(data.tangents[shared, :3], expected[shared], atol=1e-5)
    np.testing.assert_allclose(data.normals[shared], np.cross(expected[shared], (0, 0, 1)), atol=1e-5)
    assert np.allclose(np.einsum("ij,ij->i", data.tangents[:, :3], data.normals), 0.0, atol=1e-5)


# -- subdivision, degenerate and empty meshes -----------------------------------------------------------


@pytest.mark.parametrize(
    ("points", "counts", "indices", "expected"),
    [
        ([(0, 0, 0), (1, 0, 0), (float("nan"), 1, 0)], [3], [0, 1, 2], "NaN or infinite"),
        ([(0, 0, 0), (1, 0, 0), (float("inf"), 1, 0)], [3], [0, 1, 2], "NaN or infinite"),
        ([(0, 0, 0), (1, 0, 0), (0, 1, 0)], [3], [0, 1, 3], "outside the 3 points"),
        ([(0, 0, 0), (1, 0, 0), (0, 1, 0)], [3], [0, -1, 2], "outside the 3 points"),
        ([(0, 0, 0), (1, 0, 0), (0, 1, 0)], [4], [0, 1, 2], "sum to 4"),
        ([(0, 0, 0), (1, 0, 0), (0, 1, 0)], [], [], "zero faces"),
        ([], [], [], "zero faces"),
        ([(0, 0, 0), (1, 0, 0)], [2], [0, 1], "no face with 3 or more"),
    ],
)
def test_degenerate_meshes_are_skipped_with_one_warning(tmp_path, world, caplog, points, counts, indices, expected):
    stage, path = new_stage(tmp_path)
    mesh = UsdGeom.Mesh.Define(stage, "/Bad")
    mesh.CreatePointsAttr(points)
    mesh.CreateFaceVertexCountsAttr(counts)
    mesh.CreateFaceVertexIndicesAttr(indices)
    mesh.CreateSubdivisionSchemeAttr("none")
    quad_mesh(stage, "/Good")
    save(stage)

    loaded = load_scene(path, world)

    assert "/Bad" not in world.meshes and not world.has_component(world.entity("/Bad"), MeshRenderer)
    assert "/Good" in world.meshes
    found = [w for w in warnings_about(caplog, "/Bad") if expected in w]
    assert len(found) == 1, warnings_about(caplog, "/Bad")
    assert ("/Bad", "mesh not drawable") in loaded.skipped


def test_points_of_the_wrong_type_are_a_warning_not_a_crash(tmp_path, world, caplog):
    path = tmp_path / "types.usda"
    path.write_text(
        '#usda 1.0\n(\n    metersPerUnit = 1\n    upAxis = "Y"\n)\n\n'
        'def Mesh "IntPoints"\n{\n    int[] points = [0, 1, 2]\n    int[] faceVertexCounts = [3]\n'
        '    int[] faceVertexIndices = [0, 1, 2]\n}\n'
        'def Mesh "Scalar"\n{\n    point3f points = (0, 0, 0)\n    int[] faceVertexCounts = [3]\n'
        '    int[] faceVertexIndices = [0, 1, 2]\n}\n'
    )

    load_scene(path, world)

    assert world.meshes == {}
    for prim in ("/IntPoints", "/Scalar"):
        (message,) = warnings_about(caplog, f"{prim}.points")
        assert "not drawn" in message


# -- implicit surfaces ------------------------------------------------------------------------------


def test_implicit_surfaces_are_tessellated_to_their_schema_sizes(tmp_path, world):
    stage, path = new_stage(tmp_path)
    UsdGeom.Sphere.Define(stage, "/Sphere").CreateRadiusAttr(2.0)
    UsdGeom.Cube.Define(stage, "/Cube").CreateSizeAttr(3.0)
    cylinder = UsdGeom.Cylinder.Define(stage, "/Cylinder")
    cylinder.CreateRadiusAttr(0.5)
    cylinder.CreateHeightAttr(4.0)
    cylinder.CreateAxisAttr("X")
    cone = UsdGeom.Cone.Define(stage, "/Cone")
    cone.CreateRadiusAttr(1.0)
    cone.CreateHeightAttr(2.0)
    cone.CreateAxisAttr("Y")
    capsule = UsdGeom.Capsule.Define(stage, "/Capsule")
    capsule.CreateRadiusAttr(0.5)
    capsule.CreateHeightAttr(1.0)
    plane = UsdGeom.Plane.Define(stage, "/Plane")
    plane.CreateWidthAttr(2.0)
    plane.CreateLengthAttr(6.0)
    plane.CreateAxisAttr("Y")
    save(stage)

    load_scene(path, world)

    def extent(key):
        p = world.meshes[key].positions
        return p.min(axis=0), p.max(axis=0)

    lo, hi = extent("/Sphere")
    assert np.allclose(lo, -2, atol=1e-5) and np.allclose(hi, 2, atol=1e-5)
    assert np.allclose(np.linalg.norm(world.meshes["/Sphere"].positions, axis=1), 2.0, atol=1e-5)
    lo, hi = extent("/Cube")
    assert np.allclose(lo, -1.5) and np.allclose(hi, 1.5)
    lo, hi = extent("/Cylinder")  # spine along X
    assert np.allclose(lo, (-2, -0.5, -0.5), atol=1e-5) and np.allclose(hi, (2, 0.5, 0.5), atol=1e-5)
    lo, hi = extent("/Cone")  # apex at +height/2 along Y
    assert np.allclose([lo[1], hi[1]], [-1, 1], atol=1e-5)
    cone_points = world.meshes["/Cone"].positions
    top = cone_points[cone_points[:, 1] > 0.999]
    assert np.allclose(top[:, [0, 2]], 0.0, atol=1e-5)
    lo, hi = extent("/Capsule")  # Z axis: the cylinder plus hemispheres of radius 0.5
    assert np.allclose(lo, (-0.5, -0.5, -1.0), atol=1e-5) and np.allclose(hi, (0.5, 0.5, 1.0), atol=1e-5)
    lo, hi = extent("/Plane")  # axis Y: width along x, length along z
    assert np.allclose(lo, (-1, 0, -3)) and np.allclose(hi, (1, 0, 3))
    for key in ("/Sphere", "/Cube", "/Cylinder", "/Cone", "/Capsule", "/Plane"):
        data = world.meshes[key]
        assert data.uvs is not None and data.tangents is not None
        centre = (data.positions.min(axis=0) + data.positions.max(axis=0)) / 2
        faces = data.positions[data.indices]
        geometric = np.cross(faces[:, 1] - faces[:, 0], faces[:, 2] - faces[:, 0])
        big = np.linalg.norm(geometric, axis=1) > 1e-9
        outward = np.einsum("ij,ij->i", geometric[big], faces[big].mean(axis=1) - centre)
        assert (outward >= -1e-9).all(), key  # counter-clockwise seen from outside
    assert renderer(world, "/Plane").double_sided is True  # UsdGeomPlane's fallback


def test_identical_corners_are_welded_into_one_vertex(tmp_path, world):
    """A 2 x 2 grid of quads with vertex UVs (and computed smooth normals): its 16 face corners hold
    9 distinct vertices, which is what comes out; each triangle still draws the same corners. A
    faceVarying primvar that differs across faces keeps those corners apart."""
    stage, path = new_stage(tmp_path)
    points = [(x, y, 0) for y in range(3) for x in range(3)]
    faces = [(0, 1, 4, 3), (1, 2, 5, 4), (3, 4, 7, 6), (4, 5, 8, 7)]
    grid = add_mesh(stage, "/Grid", points, [4] * 4, [i for f in faces for i in f])
    st = UsdGeom.PrimvarsAPI(grid).CreatePrimvar("st", Sdf.ValueTypeNames.TexCoord2fArray, "vertex")
    st.Set([Gf.Vec2f(x / 2, y / 2) for x, y, _ in points])
    split = add_mesh(stage, "/Split", points, [4] * 4, [i for f in faces for i in f])
    st = UsdGeom.PrimvarsAPI(split).CreatePrimvar("st", Sdf.ValueTypeNames.TexCoord2fArray, "faceVarying")
    st.Set([Gf.Vec2f(face, corner) for face in range(4) for corner in range(4)])  # no two corners alike
    save(stage)

    load_scene(path, world)

    data = world.meshes["/Grid"]
    assert len(data.positions) == 9 and data.indices.shape == (8, 3)
    assert data.uvs is not None and data.tangents is not None
    fans = np.array([[c, c + 1, c + 2] for c in range(0, 16, 4)] + [[c, c + 2, c + 3] for c in range(0, 16, 4)])
    corner_points = np.asarray(points, dtype=np.float32)[[i for f in faces for i in f]]
    drawn = {tuple(map(tuple, data.positions[t])) for t in data.indices}
    assert drawn == {tuple(map(tuple, corner_points[t])) for t in fans}  # the same 8 triangles, same winding
    np.testing.assert_allclose(data.uvs, data.positions[:, :2] / 2, atol=1e-6)  # each vertex kept its own UV
    assert np.unique(data.indices).size == 9  # every vertex is used
    assert len(world.meshes["/Split"].positions) == 16  # all corners differ: nothing welded
