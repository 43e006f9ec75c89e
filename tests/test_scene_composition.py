"""Composition as USD composes it, and instancing (engine/scene/load.py, convert.py, instancing.py).

Layers are written as .usda text in tmp_path, the way other tools leave them on disk.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from pxr import Gf, Sdf, Usd, UsdGeom
from usd_helpers import bind, engine_world_matrices, new_stage, preview_material, quad_mesh

from engine.components import DEFAULT_MATERIAL, InstanceBatch, MeshRenderer, PointInstances
from engine.scene import load_scene
from engine.scene.load import DEFAULT_CAMERA
from engine.world import World

HEADER = '#usda 1.0\n(\n    metersPerUnit = 1\n    upAxis = "Y"\n{extra})\n\n'
QUAD = """def Mesh "{name}"
{{
    int[] faceVertexCounts = [4]
    int[] faceVertexIndices = [0, 1, 2, 3]
    point3f[] points = [(0, 0, 0), ({w}, 0, 0), ({w}, 1, 0), (0, 1, 0)]
    uniform token subdivisionScheme = "none"
}}
"""


def write(path: Path, body: str, extra: str = "") -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(HEADER.format(extra=extra) + body)
    return path


@pytest.fixture
def world():
    w = World("composition-test")
    yield w
    w.close()


def paths(world: World) -> set[str]:
    return set(world.paths()) - {DEFAULT_CAMERA}


def width(world: World, key: str) -> float:
    p = world.meshes[key].positions
    return float(p[:, 0].max() - p[:, 0].min())


# -- layers ----------------------------------------------------------------------------------------


def test_sublayers_references_and_payloads_compose_and_payloads_load(tmp_path, world):
    write(tmp_path / "lib" / "asset.usda", 'def Xform "Asset"\n{\n' + QUAD.format(name="Geom", w=2) + "}\n",
          '    defaultPrim = "Asset"\n')
    write(tmp_path / "lib" / "heavy.usda", 'def Xform "Heavy"\n{\n' + QUAD.format(name="Geom", w=3) + "}\n",
          '    defaultPrim = "Heavy"\n')
    write(tmp_path / "under.usda", QUAD.format(name="FromSublayer", w=5))
    scene = write(
        tmp_path / "scene.usda",
        'def Xform "Ref" (\n    prepend references = @./lib/asset.usda@\n)\n{\n}\n'
        'def Xform "Lazy" (\n    prepend payload = @./lib/heavy.usda@\n)\n{\n}\n',
        "    subLayers = [@./under.usda@]\n",
    )

    loaded = load_scene(scene, world)

    assert {"/Ref/Geom", "/Lazy/Geom", "/FromSublayer"} <= set(world.meshes)
    assert width(world, "/Ref/Geom") == pytest.approx(2) and width(world, "/Lazy/Geom") == pytest.approx(3)
    layers = {p.name for p in loaded.layers}
    assert {"scene.usda", "under.usda", "asset.usda", "heavy.usda"} <= layers


def test_variant_selection_switches_the_geometry(tmp_path, world):
    body = """def Xform "Model" (
    variants = {
        string shape = "SELECTED"
    }
    prepend variantSets = "shape"
)
{
    variantSet "shape" = {
        "small" {
""" + QUAD.format(name="Geom", w=1) + """        }
        "big" {
""" + QUAD.format(name="Geom", w=4) + """        }
    }
}
"""
    small = write(tmp_path / "small.usda", body.replace("SELECTED", "small"))
    big = write(tmp_path / "big.usda", body.replace("SELECTED", "big"))

    load_scene(small, world)
    other = World("variant-big")
    load_scene(big, other)

    assert width(world, "/Model/Geom") == pytest.approx(1)
    assert width(other, "/Model/Geom") == pytest.approx(4)
    other.close()


def test_inherits_and_specializes_apply_their_opinions(tmp_path, world):
    scene = write(
        tmp_path / "scene.usda",
        'class Xform "_class_Spin"\n{\n    double3 xformOp:translate = (0, 7, 0)\n'
        '    uniform token[] xformOpOrder = ["xformOp:translate"]\n}\n'
        'def Xform "Base"\n{\n    double3 xformOp:translate = (3, 0, 0)\n'
        '    uniform token[] xformOpOrder = ["xformOp:translate"]\n}\n'
        'def Xform "Inherits" (\n    prepend inherits = </_class_Spin>\n)\n{\n}\n'
        'def Xform "Specializes" (\n    prepend specializes = </Base>\n)\n{\n}\n',
    )

    load_scene(scene, world)

    worlds = engine_world_matrices(world)
    assert worlds["/Inherits"][:3, 3] == pytest.approx((0, 7, 0))
    assert worlds["/Specializes"][:3, 3] == pytest.approx((3, 0, 0))
    assert "/_class_Spin" not in paths(world)  # abstract prims are not entities


def test_inactive_guide_and_proxy_prims_are_skipped_render_is_kept(tmp_path, world):
    stage, path = new_stage(tmp_path)
    UsdGeom.Xform.Define(stage, "/Model")
    for name, purpose in (("Render", "render"), ("Proxy", "proxy"), ("Guide", "guide"), ("Default", None)):
        mesh = quad_mesh(stage, f"/Model/{name}")
        if purpose:
            mesh.CreatePurposeAttr(purpose)
    guides = UsdGeom.Xform.Define(stage, "/Model/Guides")
    guides.CreatePurposeAttr("guide")
    quad_mesh(stage, "/Model/Guides/Inside")  # inherits the guide purpose
    quad_mesh(stage, "/Model/Off").GetPrim().SetActive(False)
    stage.GetRootLayer().Save()

    loaded = load_scene(path, world)

    assert set(world.meshes) == {"/Model/Render", "/Model/Default"}
    skipped = dict(loaded.skipped)
    assert skipped["/Model/Proxy"] == "purpose = proxy" and skipped["/Model/Guide"] == "purpose = guide"
    assert skipped["/Model/Guides"] == "purpose = guide" and "/Model/Guides/Inside" not in paths(world)
    assert skipped["/Model/Off"].startswith("inactive")


def test_visibility_is_inherited_through_several_levels(tmp_path, world):
    stage, path = new_stage(tmp_path)
    UsdGeom.Xform.Define(stage, "/A").MakeInvisible()
    UsdGeom.Xform.Define(stage, "/A/B")
    quad_mesh(stage, "/A/B/Deep")
    quad_mesh(stage, "/Seen")
    stage.GetRootLayer().Save()

    load_scene(path, world)

    assert world.component(world.entity("/A/B/Deep"), MeshRenderer).visible is False
    assert world.component(world.entity("/Seen"), MeshRenderer).visible is True


# -- instancing -----------------------------------------------------------------------------------


def test_instanceable_prims_share_one_mesh_and_one_material(tmp_path, world):
    stage, path = new_stage(tmp_path)
    UsdGeom.Xform.Define(stage, "/Library/Ball")
    quad_mesh(stage, "/Library/Ball/Geom")
    material = preview_material(stage, "/Library/Ball/Looks/Red", diffuse=(1, 0, 0))
    bind(stage.GetPrimAtPath("/Library/Ball/Geom"), material)
    stage.GetPrimAtPath("/Library").SetSpecifier(Sdf.SpecifierClass)
    for i in range(3):
        xform = UsdGeom.Xform.Define(stage, f"/World/Ball{i}")
        xform.GetPrim().GetReferences().AddInternalReference("/Library/Ball")
        xform.GetPrim().SetInstanceable(True)
        xform.AddTranslateOp().Set((2.0 * i, 0, 0))
    stage.GetRootLayer().Save()

    load_scene(path, world)

    renderers = [world.component(world.entity(f"/World/Ball{i}/Geom"), MeshRenderer) for i in range(3)]
    assert len({r.mesh for r in renderers}) == 1 and len(world.meshes) == 1
    assert len({r.material for r in renderers}) == 1
    assert world.materials[renderers[0].material].diffuse_color == pytest.approx((1, 0, 0))
    worlds = engine_world_matrices(world)
    assert [worlds[f"/World/Ball{i}/Geom"][0, 3] for i in range(3)] == pytest.approx([0, 2, 4])


def _point_instancer(stage, path: str = "/World/Scatter"):
    instancer = UsdGeom.PointInstancer.Define(stage, path)
    UsdGeom.Xform.Define(stage, f"{path}/Protos")
    tall = UsdGeom.Xform.Define(stage, f"{path}/Protos/Tall")
    tall.AddTranslateOp().Set((0, 10, 0))  # the prototype root's own transform: part of each instance
    inner = UsdGeom.Xform.Define(stage, f"{path}/Protos/Tall/Offset")
    inner.AddScaleOp().Set((1, 2, 1))
    quad_mesh(stage, f"{path}/Protos/Tall/Offset/Geom")
    UsdGeom.Xform.Define(stage, f"{path}/Protos/Flat")
    quad_mesh(stage, f"{path}/Protos/Flat/A")
    quad_mesh(stage, f"{path}/Protos/Flat/B")
    instancer.CreatePrototypesRel().SetTargets([f"{path}/Protos/Tall", f"{path}/Protos/Flat"])
    return instancer


@pytest.mark.parametrize("orientation_type", ["quath", "quatf"])
def test_point_instancer_batches_hold_each_prototype_mesh_with_instance_matrices(tmp_path, world, orientation_type):
    stage, path = new_stage(tmp_path)
    instancer = _point_instancer(stage)
    instancer.CreatePositionsAttr([(i, 0, 0) for i in range(5)])
    instancer.CreateProtoIndicesAttr([0, 1, 0, 1, 0])
    instancer.CreateIdsAttr([10, 11, 12, 13, 14])
    instancer.CreateInvisibleIdsAttr([12])  # the third instance (a Tall one) is hidden
    instancer.CreateScalesAttr([(1, 1, 1), (1, 1, 1), (1, 1, 1), (3, 3, 3), (1, 1, 1)])
    turn = Gf.Quatf(math.cos(math.pi / 4), 0, math.sin(math.pi / 4), 0)  # 90 degrees about +Y
    rotations = [Gf.Quatf(1, 0, 0, 0)] * 4 + [turn]
    if orientation_type == "quath":
        instancer.CreateOrientationsAttr([Gf.Quath(q) for q in rotations])
    else:
        instancer.CreateOrientationsfAttr(rotations)
    stage.GetRootLayer().Save()

    load_scene(path, world)

    entity = world.entity("/World/Scatter")
    instances = world.component(entity, PointInstances)
    assert world.entity("/World/Scatter/Protos/Flat/A") is None  # prototypes are not entities
    by_mesh = {b.mesh: b for b in instances.batches}
    assert set(by_mesh) == {
        "/World/Scatter/Protos/Tall/Offset/Geom",
        "/World/Scatter/Protos/Flat/A",
        "/World/Scatter/Protos/Flat/B",
    }
    assert set(world.meshes) == set(by_mesh)  # one MeshData per prototype mesh
    tall = by_mesh["/World/Scatter/Protos/Tall/Offset/Geom"]
    assert isinstance(tall, InstanceBatch) and tall.matrices.shape == (2, 4, 4)
    assert tall.matrices.dtype == np.float32
    # Instance 0 at x = 0 and instance 4 at x = 4 (turned 90 degrees), both lifted by the root's +10
    # and stretched by Offset's y scale of 2.
    np.testing.assert_allclose(tall.matrices[:, :3, 3], [(0, 10, 0), (4, 10, 0)], atol=1e-5)
    np.testing.assert_allclose(tall.matrices[0, :3, :3], np.diag([1, 2, 1]), atol=1e-5)
    precision = 1e-3 if orientation_type == "quath" else 1e-5  # half-float quaternions
    np.testing.assert_allclose(tall.matrices[1, :3, :3] @ (1, 0, 0), (0, 0, -1), atol=precision)
    flat_a = by_mesh["/World/Scatter/Protos/Flat/A"]
    np.testing.assert_allclose(flat_a.matrices[:, :3, 3], [(1, 0, 0), (3, 0, 0)], atol=1e-5)
    np.testing.assert_allclose(flat_a.matrices[1, :3, :3], np.eye(3) * 3, atol=1e-5)


def test_nested_point_instancers_multiply_through(tmp_path, world):
    stage, path = new_stage(tmp_path)
    outer = UsdGeom.PointInstancer.Define(stage, "/Outer")
    inner = UsdGeom.PointInstancer.Define(stage, "/Outer/Proto/Inner")
    quad_mesh(stage, "/Outer/Proto/Inner/Leaf/Geom")
    inner.CreatePrototypesRel().SetTargets(["/Outer/Proto/Inner/Leaf"])
    inner.CreatePositionsAttr([(0, 0, 1), (0, 0, 2)])
    inner.CreateProtoIndicesAttr([0, 0])
    outer.CreatePrototypesRel().SetTargets(["/Outer/Proto"])
    outer.CreatePositionsAttr([(10, 0, 0), (20, 0, 0), (30, 0, 0)])
    outer.CreateProtoIndicesAttr([0, 0, 0])
    stage.GetRootLayer().Save()

    load_scene(path, world)

    (batch,) = world.component(world.entity("/Outer"), PointInstances).batches
    assert batch.matrices.shape == (6, 4, 4)
    offsets = sorted(map(tuple, np.round(batch.matrices[:, :3, 3], 5)))
    assert offsets == [(x, 0, z) for x in (10, 20, 30) for z in (1, 2)]


def test_point_instancer_prototype_material_and_default_camera_bounds(tmp_path, world):
    stage, path = new_stage(tmp_path)
    instancer = _point_instancer(stage)
    instancer.CreatePositionsAttr([(-50, 0, 0), (50, 0, 0)])
    instancer.CreateProtoIndicesAttr([1, 1])
    material = preview_material(stage, "/World/Looks/Blue", diffuse=(0, 0, 1))
    bind(stage.GetPrimAtPath("/World/Scatter/Protos/Flat"), material)
    stage.GetRootLayer().Save()

    loaded = load_scene(path, world)

    batches = world.component(world.entity("/World/Scatter"), PointInstances).batches
    assert {b.material for b in batches} == {"/World/Looks/Blue"}
    # No camera in the scene: the default one frames the instances, 100 m apart.
    assert loaded.camera == DEFAULT_CAMERA
    camera = world.entity(DEFAULT_CAMERA)
    position = np.asarray(world.transforms.translation[world.transforms.row_of(camera)])
    assert np.linalg.norm(position - (0, 0.5, 0)) > 50.0


def test_default_camera_looks_at_the_scene(tmp_path, world):
    stage, path = new_stage(tmp_path, up_axis="Z")
    xform = UsdGeom.Xform.Define(stage, "/Far")
    xform.AddTranslateOp().Set((100.0, 0.0, 0.0))
    quad_mesh(stage, "/Far/Quad")
    stage.GetRootLayer().Save()

    loaded = load_scene(path, world)

    assert loaded.camera == DEFAULT_CAMERA
    from engine.systems.transform import flush

    flush(world.transforms)
    camera = world.transforms.world_matrix(world.transforms.row_of(world.entity(DEFAULT_CAMERA)))
    target = engine_world_matrices(world)["/Far/Quad"] @ (1.0, 0.5, 0.0, 1.0)  # the quad's centre
    to_target = target[:3] - camera[:3, 3]
    forward = -camera[:3, 2]
    cos = float(forward @ to_target / np.linalg.norm(to_target))
    assert cos > 0.999  # the camera looks at the quad's centre


def test_materials_inside_instances_are_read_once(tmp_path, world):
    stage, path = new_stage(tmp_path)
    stage.CreateClassPrim("/Proto")  # abstract: drawn only through its instances
    quad_mesh(stage, "/Proto/Geom")
    material = preview_material(stage, "/Proto/Looks/M", diffuse=(0.2, 0.3, 0.4))
    bind(stage.GetPrimAtPath("/Proto/Geom"), material)
    for i in range(4):
        prim = stage.DefinePrim(f"/I{i}", "Xform")
        prim.GetReferences().AddInternalReference("/Proto")
        prim.SetInstanceable(True)
    stage.GetRootLayer().Save()

    load_scene(path, world)

    keys = {world.component(world.entity(f"/I{i}/Geom"), MeshRenderer).material for i in range(4)}
    assert len(keys) == 1
    (key,) = keys
    assert key.startswith("/__Prototype") and key.endswith("/Looks/M")
    assert set(world.materials) == {DEFAULT_MATERIAL, key}
    assert world.materials[key].diffuse_color == pytest.approx((0.2, 0.3, 0.4))


def test_time_samples_read_at_start_time_not_the_default(tmp_path, world):
    stage, path = new_stage(tmp_path)
    mesh = quad_mesh(stage, "/Quad")
    points = mesh.GetPointsAttr()
    points.Set([(0, 0, 0), (5, 0, 0), (5, 1, 0), (0, 1, 0)], Usd.TimeCode(1.0))
    points.Set([(0, 0, 0), (9, 0, 0), (9, 1, 0), (0, 1, 0)], Usd.TimeCode(2.0))
    stage.SetStartTimeCode(2.0)
    stage.GetRootLayer().Save()

    loaded = load_scene(path, world)

    assert loaded.time_code == Usd.TimeCode(2.0)
    assert width(world, "/Quad") == pytest.approx(9)
