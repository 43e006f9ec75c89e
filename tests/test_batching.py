"""Static batching (engine/systems/batching.py): still, distinct meshes of one material merged into
one mesh in world space draw the same image as one draw each; a member that moves leaves its group
and comes back once still; what must stay apart (few members, transparent, several materials) does."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from pxr import Gf, Sdf, Usd, UsdGeom, UsdShade

from engine.app import App
from engine.components.transform import Transform
from engine.render.renderer import Renderer
from engine.scene.load import load_scene
from engine.systems import batching
from engine.systems.render import RenderSystem
from engine.world import World


def _material(stage: Usd.Stage, path: str, color: tuple[float, float, float], opacity: float = 1.0,
              texture: Path | None = None) -> UsdShade.Material:
    material = UsdShade.Material.Define(stage, path)
    shader = UsdShade.Shader.Define(stage, f"{path}/Surface")
    shader.CreateIdAttr("UsdPreviewSurface")
    shader.CreateInput("diffuseColor", Sdf.ValueTypeNames.Color3f).Set(Gf.Vec3f(*color))
    shader.CreateInput("roughness", Sdf.ValueTypeNames.Float).Set(0.4)
    shader.CreateInput("opacity", Sdf.ValueTypeNames.Float).Set(opacity)
    if texture is not None:
        image = UsdShade.Shader.Define(stage, f"{path}/Normal")
        image.CreateIdAttr("UsdUVTexture")
        image.CreateInput("file", Sdf.ValueTypeNames.Asset).Set(str(texture))
        image.CreateInput("scale", Sdf.ValueTypeNames.Float4).Set(Gf.Vec4f(2, 2, 2, 1))
        image.CreateInput("bias", Sdf.ValueTypeNames.Float4).Set(Gf.Vec4f(-1, -1, -1, 0))
        shader.CreateInput("normal", Sdf.ValueTypeNames.Normal3f).ConnectToSource(image.ConnectableAPI(), "rgb")
    material.CreateSurfaceOutput().ConnectToSource(shader.ConnectableAPI(), "surface")
    return material


def write_boxes(path: Path, count: int = 24, *, opacity: float = 1.0) -> Path:
    """`count` distinct boxes (each its own Mesh with UVs), turned, scaled and some mirrored, in two
    materials (one with a normal map), on a floor, lit by a sun, seen by a camera."""
    from PIL import Image

    rng = np.random.default_rng(3)
    bumps = (rng.uniform(0.3, 0.7, (16, 16, 3)) * 255).astype(np.uint8)
    bumps[..., 2] = 230
    Image.fromarray(bumps).save(path.parent / "bumps.png")
    stage = Usd.Stage.CreateNew(str(path))
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y)
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)
    plain = _material(stage, "/Looks/Plain", (0.8, 0.3, 0.2), opacity)
    bumpy = _material(stage, "/Looks/Bumpy", (0.2, 0.6, 0.8), opacity, texture=path.parent / "bumps.png")
    floor = UsdGeom.Mesh.Define(stage, "/Floor")
    floor.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
    floor.CreatePointsAttr([(-6, 0, -6), (-6, 0, 6), (6, 0, 6), (6, 0, -6)])
    floor.CreateFaceVertexCountsAttr([4])
    floor.CreateFaceVertexIndicesAttr([0, 1, 2, 3])
    corners = [(x, y, z) for x in (-0.5, 0.5) for y in (0.0, 1.0) for z in (-0.5, 0.5)]
    faces = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    for i in range(count):
        box = UsdGeom.Mesh.Define(stage, f"/Boxes/B{i}")
        box.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
        h = 0.5 + 0.05 * i  # distinct: no two boxes share a mesh
        box.CreatePointsAttr([Gf.Vec3f(x, y * h, z) for x, y, z in corners])
        box.CreateFaceVertexCountsAttr([4] * 6)
        box.CreateFaceVertexIndicesAttr([v for f in faces for v in f])
        st = UsdGeom.PrimvarsAPI(box).CreatePrimvar("st", Sdf.ValueTypeNames.TexCoord2fArray,
                                                    UsdGeom.Tokens.faceVarying)
        st.Set([(0, 0), (1, 0), (1, 1), (0, 1)] * 6)
        xform = UsdGeom.XformCommonAPI(box)
        xform.SetTranslate(Gf.Vec3d(-4.5 + 1.6 * (i % 6), 0.0, -3 + 1.6 * (i // 6)))
        xform.SetRotate(Gf.Vec3f(0, 17.0 * i, 0))
        xform.SetScale(Gf.Vec3f(-0.8 if i % 5 == 0 else 0.8, 1.0, 0.6 + 0.02 * i))  # some mirrored
        UsdShade.MaterialBindingAPI.Apply(box.GetPrim()).Bind(bumpy if i % 2 else plain)
    camera = UsdGeom.Camera.Define(stage, "/Camera")
    UsdGeom.XformCommonAPI(camera).SetTranslate(Gf.Vec3d(0, 7, 9))
    UsdGeom.XformCommonAPI(camera).SetRotate(Gf.Vec3f(-38, 0, 0))
    from pxr import UsdLux

    sun = UsdLux.DistantLight.Define(stage, "/Sun")
    UsdGeom.XformCommonAPI(sun).SetRotate(Gf.Vec3f(-55, 35, 0))
    sun.CreateIntensityAttr(3.0)
    stage.GetRootLayer().Save()
    return path


def _same_image(a: np.ndarray, b: np.ndarray) -> None:
    """Equal but for a few edge pixels (float32 rounding moves an edge by a hair across a centre)."""
    diff = np.abs(a - b).max(axis=2)
    assert diff.mean() < 1e-4, diff.mean()
    assert (diff > 2e-3).mean() < 1e-3, (diff > 2e-3).sum()


def _render(renderer: Renderer, path: Path, batched: bool, frames: int = 1,
            move: tuple[str, int] | None = None) -> tuple[np.ndarray, RenderSystem, World]:
    world = World("batching")
    load_scene(path, world)
    system = RenderSystem(renderer)
    system.static_batching = batched
    app = App(world, render=system)
    for frame in range(frames):
        if move is not None and frame == move[1]:
            transform = world.component(world.entity(move[0]), Transform)
            transform.translation = transform.translation + (0.0, 0.5, 0.0)
        app.step(1 / 60)
    return renderer.read_hdr(), system, world


@pytest.fixture
def renderer(gl_ctx) -> Renderer:
    r = Renderer(gl_ctx, (160, 120))
    yield r
    r.release()


def test_merged_boxes_draw_what_one_draw_each_draws(tmp_path: Path, renderer: Renderer) -> None:
    path = write_boxes(tmp_path / "boxes.usda")
    merged, system, _ = _render(renderer, path, True)
    assert len(system._batcher.groups) == 2  # the two materials
    draws = system.last_frame.draws
    assert sum(d.mesh_key.startswith("merged:") for d in draws) == 2 and len(draws) == 3  # and the floor
    separate, single, _ = _render(renderer, path, False)
    assert len(single.last_frame.draws) == 25
    _same_image(merged, separate)  # shadows, normal maps and mirrors included
    assert merged.std() > 0.05


def test_a_member_that_moves_leaves_its_group_and_comes_back_when_still(tmp_path: Path, renderer: Renderer,
                                                                       monkeypatch) -> None:
    monkeypatch.setattr(batching, "SETTLE", 3)
    path = write_boxes(tmp_path / "boxes.usda")
    moved, system, world = _render(renderer, path, True, frames=3, move=("/Boxes/B3", 1))
    group = next(g for g in system._batcher.groups.values() if len(g.rows) == 11)  # B3's group lost B3
    row = world.component(world.entity("/Boxes/B3"), Transform).row
    assert row not in group.rows.tolist()
    reference, _, _ = _render(renderer, path, False, frames=3, move=("/Boxes/B3", 1))
    _same_image(moved, reference)  # the moved box is drawn where it went
    app = App(world, render=system)
    for _ in range(3):
        app.step(1 / 60)
    assert row in np.concatenate([g.rows for g in system._batcher.groups.values()]).tolist()  # back in


def test_what_must_stay_apart_does(tmp_path: Path, renderer: Renderer) -> None:
    few = write_boxes(tmp_path / "few.usda", count=batching.MERGE_MIN)  # two materials: 4 a group
    _, system, _ = _render(renderer, few, True)
    assert not system._batcher.groups
    (tmp_path / "glass").mkdir()
    glass = write_boxes(tmp_path / "glass" / "glass.usda", opacity=0.5)  # transparent: sorted one by one
    _, system, _ = _render(renderer, glass, True)
    assert not system._batcher.groups


def test_a_steady_frame_reads_no_entity_and_an_edit_is_seen_the_next_frame(tmp_path: Path, renderer: Renderer,
                                                                           monkeypatch) -> None:
    from engine.components.render import MeshRenderer

    path = write_boxes(tmp_path / "boxes.usda")
    _, system, world = _render(renderer, path, True)
    app = App(world, render=system)
    plans: list[int] = []
    make = RenderSystem._make_plan

    def counted(self, w):  # type: ignore[no-untyped-def]
        plans.append(1)
        return make(self, w)

    monkeypatch.setattr(RenderSystem, "_make_plan", counted)
    app.step(1 / 60)
    app.step(1 / 60)
    assert not plans  # nothing changed: the plan of the first frame serves
    box = world.entity("/Boxes/B4")  # a Plain box
    merged_before = {key[0]: g.mesh_key for key, g in system._batcher.groups.items()}
    world.component(box, MeshRenderer).visible = False  # an edit in place, as a script makes it
    app.step(1 / 60)
    assert len(plans) == 1
    merged_after = {key[0]: g.mesh_key for key, g in system._batcher.groups.items()}
    assert merged_after["/Looks/Bumpy"] == merged_before["/Looks/Bumpy"]  # the other group is not merged again
    assert merged_after["/Looks/Plain"] != merged_before["/Looks/Plain"]
    rows = np.concatenate([g.rows for g in system._batcher.groups.values()]).tolist()
    assert world.component(box, Transform).row not in rows
    assert all(d.mesh_key != world.component(box, MeshRenderer).mesh for d in system.last_frame.draws)
    world.meshes["/Boxes/B6"] = world.meshes["/Boxes/B7"]  # an asset replaced
    app.step(1 / 60)
    assert len(plans) == 2
