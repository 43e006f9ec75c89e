"""The batched load (issue 18): plain polygon meshes read together (mesh.read_polygons), material
bindings computed at once, entities spawned in one go, implicit prims of equal shapes sharing one
mesh. What the load makes is checked against what the per-prim readers make of each prim on
its own (read_mesh, primitives.tessellate, UsdShade, Gf), not against stored numbers."""

from __future__ import annotations

import re

import numpy as np
import pytest
from pxr import Gf, Sdf, Usd, UsdGeom, UsdShade, Vt
from usd_helpers import engine_world_matrices, new_stage

from engine.components import MeshRenderer
from engine.components.render import DEFAULT_MATERIAL
from engine.scene import load_scene, primitives
from engine.scene.mesh import plain_polygons, read_mesh, read_polygons
from engine.scene.problems import Problems
from engine.scene.reconcile import SceneReloader
from engine.world import World

ARRAYS = ("positions", "normals", "indices", "uvs", "tangents", "colors")


@pytest.fixture
def world():
    w = World("scale-test")
    yield w
    w.close()


def renderer(world: World, path: str) -> MeshRenderer:
    entity = world.entity(path)
    assert entity is not None, path
    return world.component(entity, MeshRenderer)


def assert_same_mesh(a, b, what: str) -> None:
    """Bit for bit: the same dtypes, shapes and bytes in every array, the same groups."""
    for name in ARRAYS:
        x, y = getattr(a, name), getattr(b, name)
        assert (x is None) == (y is None), (what, name)
        if x is not None:
            assert x.dtype == y.dtype and x.shape == y.shape, (what, name)
            assert x.tobytes() == y.tobytes(), (what, name)
    assert a.groups == b.groups, what


# -- implicit prims share one mesh ------------------------------------------------------------------


def shapes_stage(tmp_path):
    stage, path = new_stage(tmp_path, "shapes.usda")
    looks = UsdShade.Material.Define(stage, "/Looks/Red")
    shader = UsdShade.Shader.Define(stage, "/Looks/Red/Surface")
    shader.CreateIdAttr("UsdPreviewSurface")
    shader.CreateInput("diffuseColor", Sdf.ValueTypeNames.Color3f).Set(Gf.Vec3f(1, 0, 0))
    looks.CreateSurfaceOutput().ConnectToSource(shader.ConnectableAPI(), "surface")
    for name, size in (("A", 1.0), ("B", 1.0), ("C", 1.0), ("D", 3.0), ("Z0", 0.0), ("Z1", 0.0)):
        cube = UsdGeom.Cube.Define(stage, f"/{name}")
        cube.CreateSizeAttr(size)
        cube.AddTranslateOp().Set(Gf.Vec3d(len(name) * 2.0, 0, 0))
    c = UsdGeom.Cube(stage.GetPrimAtPath("/C"))
    c.CreateDisplayColorAttr([Gf.Vec3f(0, 1, 0)])  # colour and sidedness are the renderer's, not the mesh's
    c.CreateDoubleSidedAttr(True)
    UsdShade.MaterialBindingAPI.Apply(stage.GetPrimAtPath("/B")).Bind(looks)
    for name in ("E", "F"):
        UsdGeom.Sphere.Define(stage, f"/{name}").CreateRadiusAttr(0.5)
    for name, axis in (("G", "Y"), ("H", "X")):
        cylinder = UsdGeom.Cylinder.Define(stage, f"/{name}")
        cylinder.CreateAxisAttr(axis)
        cylinder.CreateRadiusAttr(0.25)
    UsdGeom.Cone.Define(stage, "/Lone")
    stage.GetRootLayer().Save()
    return stage, path


def test_identical_implicit_prims_share_one_mesh_and_different_ones_do_not(tmp_path, world):
    stage, path = shapes_stage(tmp_path)
    loaded = load_scene(path, world)
    time = loaded.time_code
    keys = {name: renderer(world, f"/{name}").mesh for name in "ABCDEFGH"}
    assert keys["A"] == keys["B"] == keys["C"]
    assert keys["E"] == keys["F"]
    assert len({keys["A"], keys["D"], keys["E"], keys["G"], keys["H"]}) == 5
    assert keys["A"] == primitives.shape_name(primitives.shape(stage.GetPrimAtPath("/A"), time, Problems()))
    assert keys["D"] == "/D" and keys["G"] == "/G" and keys["H"] == "/H"  # a shape of its own: the prim path
    assert renderer(world, "/Lone").mesh == "/Lone"
    assert not any(key.startswith("/") and key[1:] in "ABCEF" for key in world.meshes)
    for name in "ABCDEFGH":
        expected = primitives.tessellate(stage.GetPrimAtPath(f"/{name}"), time, Problems())
        assert_same_mesh(world.meshes[keys[name]], expected, name)
    assert world.meshes[keys["A"]] is world.meshes[keys["C"]]
    # what differs between the sharing prims stays on their renderers
    assert renderer(world, "/C").double_sided and not renderer(world, "/A").double_sided
    assert renderer(world, "/B").material == "/Looks/Red"
    assert len({renderer(world, f"/{n}").material for n in "ABC"}) == 3
    # size-zero cubes are not drawn, each warned
    assert world.entity("/Z0") is not None and not world.has_component(world.entity("/Z0"), MeshRenderer)
    assert [w for w in loaded.warnings if "of size zero" in w] == [
        "/Z0: Cube of size zero; not drawn", "/Z1: Cube of size zero; not drawn"]


def test_a_reload_keeps_the_shared_mesh_and_moves_only_the_edited_prim(tmp_path, world):
    stage, path = shapes_stage(tmp_path)
    loaded = load_scene(path, world)
    shared = renderer(world, "/B").mesh
    before = world.meshes[shared]
    text = path.read_text()
    edited = re.sub(r'(def Cube "A"\s*\{\s*double size = )1\b', r"\g<1>2", text)
    assert edited != text
    path.write_text(edited)
    result = SceneReloader(world, loaded).reload({path})
    assert result.error is None
    assert renderer(world, "/B").mesh == renderer(world, "/C").mesh == shared
    assert world.meshes[shared] is before
    moved = renderer(world, "/A").mesh
    assert moved != shared
    a = loaded.stage.GetPrimAtPath("/A")
    assert_same_mesh(world.meshes[moved], primitives.tessellate(a, loaded.time_code, Problems()), "/A")
    assert np.abs(world.meshes[moved].positions).max() == pytest.approx(1.0)  # size 2


# -- a large scene loads as its prims read one by one -----------------------------------------------


def scale_stage(tmp_path, count: int = 2000):
    """`count` meshes of many kinds under groups of 100, 8 materials, some instances, two broken."""
    stage, path = new_stage(tmp_path, "many.usda")
    rng = np.random.default_rng(18)
    looks = []
    for m in range(8):
        material = UsdShade.Material.Define(stage, f"/Looks/M{m}")
        shader = UsdShade.Shader.Define(stage, f"/Looks/M{m}/Surface")
        shader.CreateIdAttr("UsdPreviewSurface")
        shader.CreateInput("roughness", Sdf.ValueTypeNames.Float).Set(0.1 * m)
        material.CreateSurfaceOutput().ConnectToSource(shader.ConnectableAPI(), "surface")
        looks.append(material)
    proto = UsdGeom.Mesh.Define(stage, "/Proto/Geom")
    proto.CreatePointsAttr([(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0)])
    proto.CreateFaceVertexCountsAttr([4])
    proto.CreateFaceVertexIndicesAttr([0, 1, 2, 3])
    proto.CreateSubdivisionSchemeAttr("none")
    stage.GetPrimAtPath("/Proto").SetSpecifier(Sdf.SpecifierClass)
    for i in range(count):
        group = f"/World/G{i // 100}"
        if i % 100 == 0:
            xform = UsdGeom.Xform.Define(stage, group)
            xform.AddTranslateOp().Set(Gf.Vec3d(i / 10.0, 0.5, -1.0))
            xform.AddRotateYOp().Set(float(i % 360))
        mesh = UsdGeom.Mesh.Define(stage, f"{group}/M{i}")
        n_points = int(rng.integers(3, 12))
        points = rng.normal(size=(n_points, 3)).astype(np.float32)
        if i % 4 == 0:
            points = np.round(points * 2) / 2  # repeated points: more to weld
        counts = rng.integers(3, 6, size=int(rng.integers(1, 8)))
        corners = rng.integers(0, n_points, size=int(counts.sum()))
        if i == 500:
            points[1, 2] = np.nan
        if i == 1500:
            corners[0] = n_points + 4
        mesh.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(points))
        mesh.CreateFaceVertexCountsAttr(Vt.IntArray.FromNumpy(counts.astype(np.int32)))
        mesh.CreateFaceVertexIndicesAttr(Vt.IntArray.FromNumpy(corners.astype(np.int32)))
        if i % 10 != 7:  # every tenth a subdivision surface (the schema's fallback, catmullClark)
            mesh.CreateSubdivisionSchemeAttr("none")
        if i % 3 == 1:
            mesh.CreateOrientationAttr(UsdGeom.Tokens.leftHanded)
        if i % 10 == 3:
            mesh.CreateNormalsAttr(Vt.Vec3fArray.FromNumpy(rng.normal(size=(n_points, 3)).astype(np.float32)))
            mesh.SetNormalsInterpolation(UsdGeom.Tokens.vertex)
        if i % 10 == 5:
            st = UsdGeom.PrimvarsAPI(mesh).CreatePrimvar("st", Sdf.ValueTypeNames.TexCoord2fArray,
                                                         UsdGeom.Tokens.vertex)
            st.Set(Vt.Vec2fArray.FromNumpy(rng.random((n_points, 2)).astype(np.float32)))
        if i % 25 == 9:
            mesh.CreateDisplayColorAttr([Gf.Vec3f(0.2, 0.4, 0.6)])
        else:
            UsdShade.MaterialBindingAPI.Apply(mesh.GetPrim()).Bind(looks[i % 8])
        mesh.AddTranslateOp().Set(Gf.Vec3d(float(i % 7), float(i % 5), float(i % 3)))
        if i % 6 == 0:
            mesh.AddScaleOp().Set(Gf.Vec3f(1.0, 2.0, 0.5))
    for k in range(20):
        instance = stage.DefinePrim(f"/World/Instances/I{k}", "Xform")
        instance.GetInherits().AddInherit("/Proto")
        instance.SetInstanceable(True)
        UsdGeom.Xformable(instance).AddTranslateOp().Set(Gf.Vec3d(k, 10, 0))
    stage.GetRootLayer().Save()
    return stage, path


def test_a_generated_2000_mesh_scene_loads_as_each_prim_reads_alone(tmp_path, world):
    _, path = scale_stage(tmp_path)
    loaded = load_scene(path, world)
    stage, time = loaded.stage, loaded.time_code
    gprims = [p for p in Usd.PrimRange.Stage(stage, Usd.TraverseInstanceProxies()) if p.IsA(UsdGeom.Mesh)]
    assert len(gprims) == 2020
    cache = UsdGeom.XformCache(time)
    matrices = engine_world_matrices(world)
    for index, prim in enumerate(gprims):
        path_ = str(prim.GetPath())
        if path_.endswith(("/M500", "/M1500")):  # broken: no mesh
            assert not world.has_component(world.entity(path_), MeshRenderer)
            continue
        drawn = renderer(world, path_)
        source = prim.GetPrimInPrototype() if prim.IsInstanceProxy() else prim
        assert drawn.mesh == str(source.GetPath())
        if index % 7 == 0 or prim.IsInstanceProxy() or int(path_.rsplit("M", 1)[1]) % 10 in (3, 5, 7):
            alone = read_mesh(UsdGeom.Mesh(source), time, Problems())
            assert alone is not None
            assert_same_mesh(world.meshes[drawn.mesh], alone.data, path_)
        material, _ = UsdShade.MaterialBindingAPI(prim).ComputeBoundMaterial(UsdShade.Tokens.preview)
        if material:
            assert drawn.material == str(material.GetPath())
        elif UsdGeom.Gprim(prim).GetDisplayColorAttr().HasAuthoredValue():
            assert drawn.material == f"{path_}.primvars:displayColor"
        else:
            assert drawn.material == DEFAULT_MATERIAL
        expected = np.array(cache.GetLocalToWorldTransform(prim)).T
        np.testing.assert_allclose(matrices[path_], expected, rtol=1e-5, atol=1e-4)
    assert len(world.meshes) == 2020 - 20 + 1 - 2  # the instances' prototype once, the broken none
    broken = [p.message for p in loaded.problems if "/M500" in p.message or "/M1500" in p.message]
    assert len(broken) == 2 and "/M500.points" in broken[0] and "/M1500.faceVertexIndices" in broken[1]
    assert [path_ for path_, why in loaded.skipped if why == "mesh not drawable"] == [
        "/World/G5/M500", "/World/G15/M1500"]


def test_read_polygons_is_read_mesh_bit_for_bit_on_random_meshes(tmp_path):
    stage = Usd.Stage.CreateInMemory()
    rng = np.random.default_rng(7)
    meshes = []
    for i in range(200):
        mesh = UsdGeom.Mesh.Define(stage, f"/M{i}")
        n_points = int(rng.integers(3, 40))
        points = rng.normal(size=(n_points, 3)).astype(np.float32)
        if i % 2:
            points = np.round(points)
        counts = rng.integers(3, 9, size=int(rng.integers(1, 20)))
        mesh.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(points))
        mesh.CreateFaceVertexCountsAttr(Vt.IntArray.FromNumpy(counts.astype(np.int32)))
        corners = rng.integers(0, n_points, size=int(counts.sum())).astype(np.int32)
        mesh.CreateFaceVertexIndicesAttr(Vt.IntArray.FromNumpy(corners))
        mesh.CreateSubdivisionSchemeAttr("none")
        if i % 3 == 0:
            mesh.CreateOrientationAttr(UsdGeom.Tokens.leftHanded)
        meshes.append(mesh)
    time = Usd.TimeCode.Default()
    plain = [plain_polygons(m, time, Problems(), m.GetPrim().GetAuthoredPropertyNames()) for m in meshes]
    assert all(p is not None for p in plain)
    for mesh, data in zip(meshes, read_polygons(plain), strict=True):
        alone = read_mesh(mesh, time, Problems())
        assert alone is not None
        assert_same_mesh(data, alone.data, str(mesh.GetPath()))


def test_meshes_read_mesh_must_read_are_not_plain(tmp_path):
    stage = Usd.Stage.CreateInMemory()
    time = Usd.TimeCode.Default()

    def mesh(name: str, counts=(3,), corners=(0, 1, 2), scheme: bool = True) -> UsdGeom.Mesh:
        m = UsdGeom.Mesh.Define(stage, f"/{name}")
        m.CreatePointsAttr([(0, 0, 0), (1, 0, 0), (0, 1, 0)])
        m.CreateFaceVertexCountsAttr(list(counts))
        m.CreateFaceVertexIndicesAttr(list(corners))
        if scheme:
            m.CreateSubdivisionSchemeAttr("none")
        return m

    def plain(m: UsdGeom.Mesh) -> bool:
        return plain_polygons(m, time, Problems(), m.GetPrim().GetAuthoredPropertyNames()) is not None

    assert plain(mesh("Ok"))
    assert not plain(mesh("Subdivided", scheme=False))
    assert not plain(mesh("Line", counts=[2, 3], corners=[0, 1, 0, 1, 2]))
    assert not plain(mesh("Outside", corners=[0, 1, 3]))
    holes = mesh("Holes")
    holes.CreateHoleIndicesAttr([0])
    assert not plain(holes)
    normals = mesh("Normals")
    normals.CreateNormalsAttr([(0, 0, 1)] * 3)
    assert not plain(normals)
    uvs = mesh("Uvs")
    UsdGeom.PrimvarsAPI(uvs).CreatePrimvar("st", Sdf.ValueTypeNames.TexCoord2fArray).Set([(0, 0)] * 3)
    assert not plain(uvs)
    colored = mesh("Colored")
    colored.CreateDisplayColorAttr([(1, 0, 0)])
    assert plain(colored)  # displayColor is read only when a material asks for vertex colours


def test_the_batched_load_makes_the_world_the_per_prim_path_makes(tmp_path, monkeypatch):
    """The same scene loaded with the batching turned off (every mesh through read_mesh, bindings
    one prim at a time, entities spawned one by one) gives a world equal in every mesh array,
    component, transform row and problem."""
    import engine.scene.convert as convert
    from engine.scene.material import bound_material

    _, path = scale_stage(tmp_path, 600)
    batched = World("batched")
    together: list[int] = []
    real = convert.read_polygons
    monkeypatch.setattr(convert, "read_polygons", lambda meshes: together.append(len(meshes)) or real(meshes))
    fast = load_scene(path, batched)
    assert together == [len([i for i in range(600) if i % 10 not in (3, 5, 7) and i != 500]) + 1]  # + the prototype

    def spawn_one_by_one(self, paths, components, parents, translation, rotation, scale, type_names):
        out: list[int] = []
        for i, p in enumerate(paths):
            parent = out[parents[i]] if parents[i] >= 0 else None
            out.append(self.spawn(p, *components[i], parent=parent, translation=translation[i],
                                  rotation=rotation[i], scale=scale[i], type_name=type_names[i]))
        return out

    monkeypatch.setattr(convert, "plain_polygons", lambda *args: None)
    monkeypatch.setattr(convert.Converter, "bound_material", lambda self, prim: bound_material(prim))
    monkeypatch.setattr(World, "spawn_many", spawn_one_by_one)
    single = World("single")
    slow = load_scene(path, single)
    try:
        assert list(batched.meshes) == list(single.meshes)
        for key in batched.meshes:
            assert_same_mesh(batched.meshes[key], single.meshes[key], key)
        assert batched.paths() == single.paths()
        for p in batched.paths():
            a = [c for c in batched.components_of(batched.entity(p)) if type(c).__name__ != "Transform"]
            b = [c for c in single.components_of(single.entity(p)) if type(c).__name__ != "Transform"]
            assert a == b, p
        n = batched.transforms.count
        assert n == single.transforms.count
        for column in ("translation", "rotation", "scale", "parent", "entity", "alive", "dirty"):
            x, y = getattr(batched.transforms, column)[:n], getattr(single.transforms, column)[:n]
            assert x.tobytes() == y.tobytes(), column
        assert [(p.severity, p.message) for p in fast.problems] == [(p.severity, p.message) for p in slow.problems]
        assert fast.skipped == slow.skipped
        assert batched.materials.keys() == single.materials.keys()
    finally:
        batched.close()
        single.close()


def test_spawn_many_refuses_a_taken_path_and_spawns_nothing(world):
    world.spawn("/A")
    with pytest.raises(ValueError, match="/A already exists"):
        world.spawn_many(["/B", "/A"], [[], []], [-1, 0], np.zeros((2, 3)), np.tile([1.0, 0, 0, 0], (2, 1)),
                         np.ones((2, 3)), ["", ""])
    with pytest.raises(ValueError, match="/C already exists"):
        world.spawn_many(["/C", "/C"], [[], []], [-1, -1], np.zeros((2, 3)), np.tile([1.0, 0, 0, 0], (2, 1)),
                         np.ones((2, 3)), ["", ""])
    with pytest.raises(ValueError, match="cannot be normalised"):
        world.spawn_many(["/D"], [[]], [-1], np.zeros((1, 3)), np.zeros((1, 4)), np.ones((1, 3)), [""])
    assert world.paths() == ["/A"] and world.transforms.count == 1
    b, c = world.spawn_many(["/B", "/B/C"], [[], []], [-1, 0], np.array([[1.0, 2, 3], [4, 5, 6]]),
                            np.array([[2.0, 0, 0, 0], [1, 0, 0, 0]]), np.ones((2, 3)), ["Xform", "Mesh"])
    from engine.components import Transform

    assert world.component(c, Transform).parent == b
    assert world.component(b, Transform).rotation.w == 1.0  # normalised
    assert tuple(world.component(c, Transform).translation) == (4.0, 5.0, 6.0)
