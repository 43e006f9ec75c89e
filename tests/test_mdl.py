"""Omniverse MDL materials (engine/scene/mdl.py): OmniPBR and OmniGlass read by their parameters, on
USD files written here as Omniverse writes them (sourceAsset shaders on outputs:mdl:surface)."""

from __future__ import annotations

import logging
import math

import numpy as np
import OpenImageIO as oiio
import pytest
from pxr import Gf, Sdf, UsdShade
from usd_helpers import bind, new_stage, quad_mesh

from engine.components import MeshRenderer
from engine.scene import load_scene
from engine.world import World

T = Sdf.ValueTypeNames


@pytest.fixture
def world():
    w = World("mdl-test")
    yield w
    w.close()


def write_image(path, pixels: np.ndarray):
    spec = oiio.ImageSpec(pixels.shape[1], pixels.shape[0], pixels.shape[2], "uint8")
    out = oiio.ImageOutput.create(str(path))
    assert out is not None and out.open(str(path), spec) and out.write_image(np.ascontiguousarray(pixels))
    out.close()


def mdl_material(stage, path: str, asset: str, sub: str, **inputs) -> UsdShade.Material:
    """A Material whose outputs:mdl:surface is an MDL sourceAsset Shader with `inputs` (name -> (type,
    value); an asset value may be (path, colorSpace))."""
    material = UsdShade.Material.Define(stage, path)
    shader = UsdShade.Shader.Define(stage, f"{path}/Shader")
    shader.SetSourceAsset(Sdf.AssetPath(asset), "mdl")
    shader.SetSourceAssetSubIdentifier(sub, "mdl")
    for name, (kind, value) in inputs.items():
        attr_input = shader.CreateInput(name, kind)
        if kind == T.Asset and isinstance(value, tuple):
            attr_input.Set(value[0])
            attr_input.GetAttr().SetColorSpace(value[1])
        else:
            attr_input.Set(value)
    material.CreateSurfaceOutput("mdl").ConnectToSource(shader.ConnectableAPI(), "out")
    return material


def test_omnipbr_constants_and_textures(tmp_path, world):
    write_image(tmp_path / "albedo.png", np.full((2, 2, 3), (255, 0, 0), np.uint8))
    write_image(tmp_path / "rough.png", np.full((2, 2, 1), 204, np.uint8))
    write_image(tmp_path / "orm.png", np.full((2, 2, 3), (255, 51, 102), np.uint8))
    write_image(tmp_path / "normal.png", np.full((2, 2, 3), (128, 128, 255), np.uint8))
    write_image(tmp_path / "mask.png", np.full((2, 2, 4), (0, 0, 0, 128), np.uint8))
    stage, path = new_stage(tmp_path)
    plain = mdl_material(
        stage, "/Looks/Plain", "OmniPBR.mdl", "OmniPBR",
        diffuse_color_constant=(T.Color3f, Gf.Vec3f(0.5, 0.25, 0.125)), diffuse_tint=(T.Color3f, Gf.Vec3f(1, 1, 0.5)),
        albedo_brightness=(T.Float, 2.0), reflection_roughness_constant=(T.Float, 0.3),
        metallic_constant=(T.Float, 0.6),
        enable_emission=(T.Bool, True), emissive_color=(T.Color3f, Gf.Vec3f(1, 0.5, 0)),
        emissive_intensity=(T.Float, 10.0), enable_opacity=(T.Bool, True), opacity_constant=(T.Float, 0.4),
        opacity_threshold=(T.Float, 0.2), specular_level=(T.Float, 0.5),
    )
    textured = mdl_material(
        stage, "/Looks/Textured", "OmniPBR.mdl", "OmniPBR",
        diffuse_texture=(T.Asset, ("./albedo.png", "sRGB")), diffuse_tint=(T.Color3f, Gf.Vec3f(0.5, 0.5, 0.5)),
        reflectionroughness_texture=(T.Asset, "./rough.png"), reflection_roughness_constant=(T.Float, 0.2),
        reflection_roughness_texture_influence=(T.Float, 0.5),
        metallic_texture=(T.Asset, "./rough.png"),  # influence 0 (the default): the constant
        enable_ORM_texture=(T.Bool, False), normalmap_texture=(T.Asset, ("./normal.png", "raw")),
        bump_factor=(T.Float, 0.5), texture_scale=(T.Float2, Gf.Vec2f(2, 4)), texture_rotate=(T.Float, 30.0),
        texture_translate=(T.Float2, Gf.Vec2f(0.1, 0.2)), enable_opacity=(T.Bool, True),
        enable_opacity_texture=(T.Bool, True), opacity_texture=(T.Asset, "./mask.png"), opacity_mode=(T.Int, 0),
    )
    orm = mdl_material(stage, "/Looks/Orm", "OmniPBR.mdl", "OmniPBR", enable_ORM_texture=(T.Bool, True),
                       ORM_texture=(T.Asset, "./orm.png"), reflection_roughness_texture_influence=(T.Float, 1.0),
                       metallic_texture_influence=(T.Float, 1.0))
    for name, m in (("Plain", plain), ("Textured", textured), ("Orm", orm)):
        bind(quad_mesh(stage, f"/{name}").GetPrim(), m)
    stage.GetRootLayer().Save()

    loaded = load_scene(path, world)

    assert loaded.problems == []
    assert world.component(world.entity("/Plain"), MeshRenderer).material == "/Looks/Plain"
    p = world.materials["/Looks/Plain"]
    assert p.diffuse_color == pytest.approx((1.0, 0.5, 0.125))  # (c + 0) * 2 * tint, clamped to 1
    assert (p.roughness, p.metallic, p.opacity, p.opacity_threshold) == pytest.approx((0.3, 0.6, 0.4, 0.2))
    assert p.emissive_color == pytest.approx((10.0, 5.0, 0.0)) and p.ior == pytest.approx(1.5) and p.textures == {}
    t = world.materials["/Looks/Textured"]
    base = t.textures["diffuseColor"]
    assert base.texture == str((tmp_path / "albedo.png").resolve()) and base.color_space == "sRGB"
    assert base.scale == pytest.approx((0.5, 0.5, 0.5, 1.0)) and t.diffuse_color == pytest.approx((0.5, 0, 0))
    assert base.uv_transform == pytest.approx((2, 4, 30, 0.1, 0.2)) and base.uv_set == "st"
    rough = t.textures["roughness"]  # lerp(0.2, texel, 0.5) = 0.5 texel + 0.1
    assert rough.channel == "r" and rough.scale[0] == pytest.approx(0.5) and rough.bias[0] == pytest.approx(0.1)
    assert t.roughness == pytest.approx(0.5 * 0.8 + 0.1)
    assert "metallic" not in t.textures and t.metallic == 0.0
    normal = t.textures["normal"]
    assert normal.color_space == "raw" and normal.scale == pytest.approx((1, 1, 2, 1))
    assert normal.bias == pytest.approx((-0.5, -0.5, -1, 0))
    opacity = t.textures["opacity"]
    assert opacity.channel == "a" and t.opacity == pytest.approx(128 / 255)
    o = world.materials["/Looks/Orm"]
    assert {k: o.textures[k].channel for k in ("occlusion", "roughness", "metallic")} == {
        "occlusion": "r", "roughness": "g", "metallic": "b"}
    assert (o.occlusion, o.roughness, o.metallic) == pytest.approx((1.0, 0.2, 0.4))


def test_omniglass_is_transmissive(tmp_path, world):
    stage, path = new_stage(tmp_path)
    glass = mdl_material(stage, "/Looks/Glass", "OmniGlass.mdl", "OmniGlass",
                         glass_color=(T.Color3f, Gf.Vec3f(0.9, 1.0, 0.95)), glass_ior=(T.Float, 1.33),
                         frosting_roughness=(T.Float, 0.1))
    bind(quad_mesh(stage, "/Pane").GetPrim(), glass)
    stage.GetRootLayer().Save()

    load_scene(path, world)

    g = world.materials["/Looks/Glass"]
    assert g.transmission == 1.0 and g.metallic == 0.0 and g.ior == pytest.approx(1.33)
    assert g.diffuse_color == pytest.approx((0.9, 1.0, 0.95)) and g.roughness == pytest.approx(0.1)


def test_specular_level_gives_the_ior_of_its_f0(tmp_path, world):
    stage, path = new_stage(tmp_path)
    bind(quad_mesh(stage, "/Q").GetPrim(), mdl_material(stage, "/Looks/M", "OmniPBR.mdl", "OmniPBR",
                                                       specular_level=(T.Float, 1.0)))
    stage.GetRootLayer().Save()

    load_scene(path, world)

    f0 = math.sqrt(0.08)  # OmniPBR: f0 = 0.08 * specular_level
    assert world.materials["/Looks/M"].ior == pytest.approx((1 + f0) / (1 - f0))


def test_other_mdl_materials_warn_and_use_display_color(tmp_path, world, caplog):
    stage, path = new_stage(tmp_path)
    material = mdl_material(stage, "/Looks/Surface", "OmniSurface.mdl", "OmniSurface")
    mesh = quad_mesh(stage, "/Q")
    mesh.CreateDisplayColorAttr([Gf.Vec3f(0.2, 0.4, 0.6)])
    bind(mesh.GetPrim(), material)
    stage.GetRootLayer().Save()

    loaded = load_scene(path, world)

    key = world.component(world.entity("/Q"), MeshRenderer).material
    assert key == "/Q.primvars:displayColor"
    found = [r.getMessage() for r in caplog.records if r.levelno >= logging.WARNING and "OmniSurface" in r.getMessage()]
    assert len(found) == 1 and "/Looks/Surface" in found[0]
    assert [p.feature for p in loaded.problems] == ["MDL OmniSurface"]
