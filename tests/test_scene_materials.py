"""Materials, textures, lights and cameras from USD (engine/scene/material.py, textures.py,
lights.py, camera.py), on files written here with usd-core and OpenImageIO."""

from __future__ import annotations

import logging
import math
from pathlib import Path

import numpy as np
import OpenImageIO as oiio
import pytest
from pxr import Gf, Sdf, UsdGeom, UsdLux, UsdShade
from usd_helpers import bind, new_stage, preview_material, quad_mesh

from engine.components import Camera, DirectionalLight, Environment, MeshRenderer, TextureData
from engine.components.render import LocalLight
from engine.scene import load_scene
from engine.scene.textures import checker, decode
from engine.world import World


@pytest.fixture
def world():
    w = World("material-test")
    yield w
    w.close()


def warnings_about(caplog, text: str) -> list[str]:
    return [r.getMessage() for r in caplog.records if r.levelno >= logging.WARNING and text in r.getMessage()]


def write_image(path: Path, pixels: np.ndarray, fmt: str) -> Path:
    """Write (H, W, C) `pixels` with OpenImageIO as `fmt` (uint8, uint16, half, float)."""
    spec = oiio.ImageSpec(pixels.shape[1], pixels.shape[0], pixels.shape[2], fmt)
    out = oiio.ImageOutput.create(str(path))
    assert out is not None and out.open(str(path), spec) and out.write_image(np.ascontiguousarray(pixels))
    out.close()
    return path


def textured(stage, path: str, file: str, *, input_name="diffuseColor", output="rgb", **inputs) -> UsdShade.Material:
    """A material whose `input_name` reads `file` through a UsdUVTexture; `inputs` set on the texture."""
    material = preview_material(stage, path)
    surface = UsdShade.Shader(stage.GetPrimAtPath(f"{path}/Surface"))
    texture = UsdShade.Shader.Define(stage, f"{path}/Texture")
    texture.CreateIdAttr("UsdUVTexture")
    texture.CreateInput("file", Sdf.ValueTypeNames.Asset).Set(file)
    types = {"wrapS": Sdf.ValueTypeNames.Token, "wrapT": Sdf.ValueTypeNames.Token,
             "sourceColorSpace": Sdf.ValueTypeNames.Token, "scale": Sdf.ValueTypeNames.Float4,
             "bias": Sdf.ValueTypeNames.Float4, "fallback": Sdf.ValueTypeNames.Float4}
    for name, value in inputs.items():
        texture.CreateInput(name, types[name]).Set(value)
    value_type = Sdf.ValueTypeNames.Float3 if output == "rgb" else Sdf.ValueTypeNames.Float
    surface_input = surface.GetInput(input_name) or surface.CreateInput(input_name, value_type)
    surface_input.ConnectToSource(texture.CreateOutput(output, value_type))
    return material


# -- textures ------------------------------------------------------------------------------------------


def test_texture_reference_carries_every_usduvtexture_input(tmp_path, world):
    pixels = np.zeros((4, 8, 3), np.uint8)
    pixels[0] = (255, 0, 0)  # the top row red: row 0 is the top of the image
    write_image(tmp_path / "tex.png", pixels, "uint8")
    stage, path = new_stage(tmp_path)
    material = textured(
        stage, "/Looks/M", "./tex.png", wrapS="clamp", wrapT="mirror", sourceColorSpace="raw",
        scale=Gf.Vec4f(2, 2, 2, 1), bias=Gf.Vec4f(-1, -1, -1, 0), fallback=Gf.Vec4f(0.1, 0.2, 0.3, 1),
    )
    # st through a UsdTransform2d from a reader whose varname comes from the material's interface.
    texture = UsdShade.Shader(stage.GetPrimAtPath("/Looks/M/Texture"))
    name = material.CreateInput("frame:stPrimvarName", Sdf.ValueTypeNames.Token)
    name.Set("uv0")
    reader = UsdShade.Shader.Define(stage, "/Looks/M/Reader")
    reader.CreateIdAttr("UsdPrimvarReader_float2")
    reader.CreateInput("varname", Sdf.ValueTypeNames.Token).ConnectToSource(name)
    transform = UsdShade.Shader.Define(stage, "/Looks/M/Transform")
    transform.CreateIdAttr("UsdTransform2d")
    float2 = Sdf.ValueTypeNames.Float2
    transform.CreateInput("in", float2).ConnectToSource(reader.CreateOutput("result", float2))
    transform.CreateInput("scale", Sdf.ValueTypeNames.Float2).Set(Gf.Vec2f(4, 2))
    transform.CreateInput("rotation", Sdf.ValueTypeNames.Float).Set(30.0)
    transform.CreateInput("translation", Sdf.ValueTypeNames.Float2).Set(Gf.Vec2f(0.5, 0.25))
    texture.CreateInput("st", float2).ConnectToSource(transform.CreateOutput("result", float2))
    mesh = quad_mesh(stage, "/Quad")
    UsdGeom.PrimvarsAPI(mesh).CreatePrimvar("uv0", Sdf.ValueTypeNames.TexCoord2fArray, "vertex").Set(
        [(0, 0), (1, 0), (1, 1), (0, 1)]
    )
    bind(mesh.GetPrim(), material)
    stage.GetRootLayer().Save()

    loaded = load_scene(path, world)

    key = str((tmp_path / "tex.png").resolve())
    ref = world.materials["/Looks/M"].textures["diffuseColor"]
    assert (ref.texture, ref.channel, ref.color_space, ref.wrap_s, ref.wrap_t) == (key, "rgb", "raw", "clamp", "mirror")
    assert ref.scale == pytest.approx((2, 2, 2, 1)) and ref.bias == pytest.approx((-1, -1, -1, 0))
    assert ref.fallback == pytest.approx((0.1, 0.2, 0.3, 1))
    assert ref.uv_set == "uv0" and ref.uv_transform == pytest.approx((4, 2, 30, 0.5, 0.25))
    data = world.textures[key]
    assert data.pixels.shape == (4, 8, 3) and data.pixels.dtype == np.uint8
    assert tuple(data.pixels[0, 0]) == (255, 0, 0) and tuple(data.pixels[-1, 0]) == (0, 0, 0)
    np.testing.assert_allclose(world.meshes["/Quad"].uvs, [(0, 0), (1, 0), (1, 1), (0, 1)])
    assert loaded.assets == [Path(key)] and loaded.problems == []
    # The constant stands in for the texture: its mean, scale and bias applied (raw: no decoding).
    assert world.materials["/Looks/M"].diffuse_color == pytest.approx((0.0, 0.0, 0.0))  # 0.25 * 2 - 1 < 0: clamped


def test_a_file_read_by_two_materials_is_decoded_once(tmp_path, world, monkeypatch):
    write_image(tmp_path / "shared.png", np.full((2, 2, 3), 128, np.uint8), "uint8")
    stage, path = new_stage(tmp_path)
    for name in ("A", "B"):
        bind(quad_mesh(stage, f"/{name}").GetPrim(), textured(stage, f"/Looks/{name}", "./shared.png"))
    stage.GetRootLayer().Save()
    calls = []
    import engine.scene.textures as textures

    real = textures.load
    monkeypatch.setattr(textures, "load", lambda file: calls.append(file) or real(file))

    load_scene(path, world)

    assert len(calls) == 1
    key = str((tmp_path / "shared.png").resolve())
    assert world.materials["/Looks/A"].textures["diffuseColor"].texture == key
    assert world.materials["/Looks/B"].textures["diffuseColor"].texture == key
    assert list(world.textures) == [key]
    # auto colour space on an 8-bit sRGB file read as a colour: the stand-in is decoded to linear.
    assert world.materials["/Looks/A"].diffuse_color == pytest.approx((0.2158605,) * 3, abs=1e-4)


def test_missing_texture_is_one_warning_and_a_checker(tmp_path, world, caplog):
    stage, path = new_stage(tmp_path)
    for name in ("A", "B"):
        material = textured(stage, f"/Looks/{name}", "./nowhere/wood.png", fallback=Gf.Vec4f(0.5, 0.25, 0.125, 1))
        bind(quad_mesh(stage, f"/{name}").GetPrim(), material)
    stage.GetRootLayer().Save()

    loaded = load_scene(path, world)

    expected = (tmp_path / "nowhere" / "wood.png").resolve()
    found = warnings_about(caplog, "wood.png")
    assert len(found) == 1 and "not found" in found[0] and "/Looks/A/Texture.inputs:file" in found[0]
    checker_pixels = world.textures[str(expected)].pixels
    np.testing.assert_array_equal(checker_pixels, checker().pixels)
    assert world.materials["/Looks/B"].diffuse_color == pytest.approx((0.5, 0.25, 0.125))  # the fallback
    assert loaded.failed_textures == [expected] and loaded.errors == []


def test_corrupt_and_truncated_textures_are_one_error_each(tmp_path, world, caplog, capfd):
    good = write_image(tmp_path / "good.png", np.full((64, 64, 3), 200, np.uint8), "uint8")
    (tmp_path / "truncated.png").write_bytes(good.read_bytes()[:100])
    (tmp_path / "junk.exr").write_bytes(b"definitely not an exr")
    stage, path = new_stage(tmp_path)
    for i, name in enumerate(("truncated.png", "junk.exr")):
        bind(quad_mesh(stage, f"/M{i}").GetPrim(), textured(stage, f"/Looks/M{i}", f"./{name}"))
    stage.GetRootLayer().Save()
    capfd.readouterr()

    loaded = load_scene(path, world)

    assert len(loaded.errors) == 2
    for name, message in zip(("truncated.png", "junk.exr"), loaded.errors, strict=True):
        assert name in message and "cannot decode" in message and "checker" in message
    assert "libpng" not in capfd.readouterr().err  # the decoder's own complaint is folded into the error


def test_hdr_and_16_bit_files_decode_to_float32(tmp_path):
    ramp = np.linspace(0, 4, 12, dtype=np.float32).reshape(2, 2, 3)
    write_image(tmp_path / "sky.exr", ramp, "half")
    write_image(tmp_path / "deep.png", np.full((2, 2, 1), 65535, np.uint16), "uint16")

    hdr = decode(tmp_path / "sky.exr")
    deep = decode(tmp_path / "deep.png")

    assert hdr.pixels.dtype == np.float32 and hdr.srgb is False
    np.testing.assert_allclose(hdr.pixels, ramp, rtol=1e-3)
    assert deep.pixels.dtype == np.float32 and deep.pixels.shape == (2, 2, 1)
    assert deep.pixels.max() == pytest.approx(1.0)


def test_materialx_only_material_reads_its_surface_defaults(tmp_path, world):
    stage, path = new_stage(tmp_path)
    material = UsdShade.Material.Define(stage, "/Looks/Mtlx")
    shader = UsdShade.Shader.Define(stage, "/Looks/Mtlx/Surface")
    shader.CreateIdAttr("ND_standard_surface_surfaceshader")
    material.CreateSurfaceOutput("mtlx").ConnectToSource(shader.ConnectableAPI(), "surface")
    for name in ("A", "B"):
        mesh = quad_mesh(stage, f"/{name}")
        mesh.CreateDisplayColorAttr([Gf.Vec3f(0.9, 0.5, 0.1)])
        bind(mesh.GetPrim(), material)
    stage.GetRootLayer().Save()

    loaded = load_scene(path, world)

    assert world.component(world.entity("/A"), MeshRenderer).material == "/Looks/Mtlx"
    m = world.materials["/Looks/Mtlx"]  # standard_surface's defaults: base 1 x base_color 0.8, roughness 0.2
    assert m.diffuse_color == pytest.approx((0.8, 0.8, 0.8)) and m.roughness == pytest.approx(0.2)
    assert m.ior == pytest.approx(1.5) and m.textures == {} and loaded.problems == []


def test_unknown_materialx_surface_falls_back_to_display_color_with_one_warning(tmp_path, world, caplog):
    stage, path = new_stage(tmp_path)
    material = UsdShade.Material.Define(stage, "/Looks/Mtlx")
    shader = UsdShade.Shader.Define(stage, "/Looks/Mtlx/Surface")
    shader.CreateIdAttr("ND_studio_surface_surfaceshader")  # no such node definition
    material.CreateSurfaceOutput("mtlx").ConnectToSource(shader.ConnectableAPI(), "surface")
    for name in ("A", "B"):
        mesh = quad_mesh(stage, f"/{name}")
        mesh.CreateDisplayColorAttr([Gf.Vec3f(0.9, 0.5, 0.1)])
        bind(mesh.GetPrim(), material)
    stage.GetRootLayer().Save()

    loaded = load_scene(path, world)

    key = world.component(world.entity("/A"), MeshRenderer).material
    assert key == "/A.primvars:displayColor"
    assert world.materials[key].diffuse_color == pytest.approx((0.9, 0.5, 0.1))
    found = warnings_about(caplog, "/Looks/Mtlx")
    assert len(found) == 1 and "ND_studio_surface_surfaceshader" in found[0]
    assert [p.feature for p in loaded.problems] == ["MaterialX material"]


def test_preview_surface_inputs_occlusion_opacity_and_normal(tmp_path, world):
    write_image(tmp_path / "n.png", np.full((2, 2, 3), (128, 128, 255), np.uint8), "uint8")
    stage, path = new_stage(tmp_path)
    material = textured(stage, "/Looks/M", "./n.png", input_name="normal", sourceColorSpace="raw")
    surface = UsdShade.Shader(stage.GetPrimAtPath("/Looks/M/Surface"))
    surface.CreateInput("occlusion", Sdf.ValueTypeNames.Float).Set(0.25)
    surface.CreateInput("opacity", Sdf.ValueTypeNames.Float).Set(1.0)
    bind(quad_mesh(stage, "/Q").GetPrim(), material)
    stage.GetRootLayer().Save()

    load_scene(path, world)

    m = world.materials["/Looks/M"]
    assert m.occlusion == pytest.approx(0.25) and m.opacity == pytest.approx(1.0)
    assert set(m.textures) == {"normal"} and m.textures["normal"].color_space == "raw"


def test_preview_surface_specular_workflow_clearcoat_ior_and_opacity_threshold(tmp_path, world, caplog):
    write_image(tmp_path / "spec.png", np.full((2, 2, 3), (255, 128, 0), np.uint8), "uint8")
    write_image(tmp_path / "coat.png", np.full((2, 2, 1), 51, np.uint8), "uint8")
    stage, path = new_stage(tmp_path)
    material = textured(stage, "/Looks/M", "./spec.png", input_name="specularColor")
    surface = UsdShade.Shader(stage.GetPrimAtPath("/Looks/M/Surface"))
    surface.CreateInput("useSpecularWorkflow", Sdf.ValueTypeNames.Int).Set(1)
    surface.CreateInput("clearcoat", Sdf.ValueTypeNames.Float).Set(0.75)
    surface.CreateInput("ior", Sdf.ValueTypeNames.Float).Set(1.33)
    surface.CreateInput("opacity", Sdf.ValueTypeNames.Float).Set(0.5)
    surface.CreateInput("opacityThreshold", Sdf.ValueTypeNames.Float).Set(0.25)
    coat = UsdShade.Shader.Define(stage, "/Looks/M/Coat")
    coat.CreateIdAttr("UsdUVTexture")
    coat.CreateInput("file", Sdf.ValueTypeNames.Asset).Set("./coat.png")
    surface.CreateInput("clearcoatRoughness", Sdf.ValueTypeNames.Float).ConnectToSource(
        coat.CreateOutput("r", Sdf.ValueTypeNames.Float))
    bind(quad_mesh(stage, "/Q").GetPrim(), material)
    metal = preview_material(stage, "/Looks/Metal", metallic=1.0)
    UsdShade.Shader(stage.GetPrimAtPath("/Looks/Metal/Surface")).CreateInput(
        "specularColor", Sdf.ValueTypeNames.Color3f).Set(Gf.Vec3f(1, 0, 0))  # unused: metallic workflow
    bind(quad_mesh(stage, "/R").GetPrim(), metal)
    stage.GetRootLayer().Save()

    loaded = load_scene(path, world)

    m = world.materials["/Looks/M"]
    spec = m.textures["specularColor"]
    assert spec.texture == str((tmp_path / "spec.png").resolve()) and spec.channel == "rgb"
    assert m.specular_color == pytest.approx((1.0, 0.2158605, 0.0), abs=1e-4)  # auto: sRGB for a colour input
    assert (m.clearcoat, m.ior, m.opacity, m.opacity_threshold) == pytest.approx((0.75, 1.33, 0.5, 0.25))
    assert m.textures["clearcoatRoughness"].channel == "r" and m.clearcoat_roughness == pytest.approx(0.2)
    other = world.materials["/Looks/Metal"]
    assert other.specular_color is None and "specularColor" not in other.textures
    assert other.clearcoat_roughness == pytest.approx(0.01) and other.ior == pytest.approx(1.5)
    assert [p for p in loaded.problems if "inputs:st" not in p.message] == []  # (no primvar readers here)
    assert warnings_about(caplog, "not supported") == []


# -- lights -------------------------------------------------------------------------------------------


def test_dome_light_with_a_latlong_image_becomes_the_environment(tmp_path, world):
    sky = np.ones((8, 16, 3), np.float32)
    sky[:4] = (0.2, 0.4, 3.0)  # a bright blue upper half
    write_image(tmp_path / "sky.exr", sky, "float")
    stage, path = new_stage(tmp_path)
    dome = UsdLux.DomeLight.Define(stage, "/Sky")
    dome.CreateTextureFileAttr("./sky.exr")
    dome.CreateTextureFormatAttr("latlong")
    dome.CreateIntensityAttr(2.0)
    dome.CreateExposureAttr(1.0)
    dome.CreateColorAttr(Gf.Vec3f(1.0, 0.5, 0.25))
    stage.GetRootLayer().Save()

    loaded = load_scene(path, world)

    environment = world.component(world.entity("/Sky"), Environment)
    assert environment.intensity == pytest.approx(4.0) and environment.color == pytest.approx((1.0, 0.5, 0.25))
    data = world.textures[environment.texture]
    assert environment.texture == str((tmp_path / "sky.exr").resolve())
    assert data.pixels.dtype == np.float32 and data.pixels.shape == (8, 16, 3)
    np.testing.assert_allclose(data.pixels[0, 0], (0.2, 0.4, 3.0))  # row 0 is the top: the zenith
    assert loaded.problems == []


def test_untextured_and_8_bit_domes(tmp_path, world):
    write_image(tmp_path / "ldr.png", np.full((4, 8, 3), 255, np.uint8), "uint8")
    stage, path = new_stage(tmp_path)
    UsdLux.DomeLight.Define(stage, "/Plain").CreateColorAttr(Gf.Vec3f(0.1, 0.2, 0.3))
    stage.GetRootLayer().Save()
    other, other_path = new_stage(tmp_path, "ldr.usda")  # one dome a stage: of several, one is drawn
    UsdLux.DomeLight.Define(other, "/Ldr").CreateTextureFileAttr("./ldr.png")
    other.GetRootLayer().Save()

    load_scene(path, world)
    ldr_world = World("material-test-ldr")
    load_scene(other_path, ldr_world)

    plain = world.component(world.entity("/Plain"), Environment)
    assert plain.texture is None and plain.color == pytest.approx((0.1, 0.2, 0.3)) and plain.intensity == 1.0
    ldr = ldr_world.component(ldr_world.entity("/Ldr"), Environment)
    data: TextureData = ldr_world.textures[ldr.texture]
    ldr_world.close()
    assert data.pixels.dtype == np.float32 and data.srgb is False and data.pixels.max() == pytest.approx(1.0)


def test_dome_light_1_with_a_z_pole_is_turned_so_its_y_is_the_pole(tmp_path, world):
    stage, path = new_stage(tmp_path)
    UsdLux.DomeLight_1.Define(stage, "/Dome").CreatePoleAxisAttr("Z")
    stage.GetRootLayer().Save()

    load_scene(path, world)

    from engine.systems.transform import flush

    flush(world.transforms)
    matrix = world.transforms.world_matrix(world.transforms.row_of(world.entity("/Dome")))
    np.testing.assert_allclose(matrix[:3, 1], (0, 0, 1), atol=1e-6)  # the entity's +Y is the prim's +Z


def test_other_lights_warn_once_per_type_and_distant_light_values(tmp_path, world, caplog):
    stage, path = new_stage(tmp_path)
    sun = UsdLux.DistantLight.Define(stage, "/Sun")
    sun.CreateIntensityAttr(2.0)
    sun.CreateExposureAttr(2.0)
    sun.CreateAngleAttr(2.0)
    for name, kind in (("Portal", UsdLux.PortalLight), ("Portal2", UsdLux.PortalLight), ("Glow", UsdLux.GeometryLight),
                       ("Bulb", UsdLux.SphereLight)):
        kind.Define(stage, f"/{name}")
    stage.GetRootLayer().Save()

    loaded = load_scene(path, world)

    light = world.component(world.entity("/Sun"), DirectionalLight)
    assert light.illuminance == pytest.approx(8.0) and light.angle == pytest.approx(2.0)
    for kind in ("PortalLight", "GeometryLight"):
        assert len(warnings_about(caplog, kind)) == 1
    assert [p.feature for p in loaded.problems] == ["PortalLight", "GeometryLight"]
    assert world.has_component(world.entity("/Bulb"), LocalLight)


# -- cameras ---------------------------------------------------------------------------------------------


def test_camera_exposure_and_lens_fields(tmp_path, world):
    stage, path = new_stage(tmp_path, meters_per_unit=0.01)
    camera = UsdGeom.Camera.Define(stage, "/Cam")
    camera.CreateFStopAttr(2.8)
    camera.CreateFocusDistanceAttr(250.0)  # centimetres
    camera.CreateExposureAttr(1.5)
    prim = camera.GetPrim()
    for name, value in (("exposure:iso", 400.0), ("exposure:time", 0.01), ("exposure:fStop", 4.0),
                        ("exposure:responsivity", 0.9)):
        prim.GetAttribute(name).Set(value)
    stage.GetRootLayer().Save()

    load_scene(path, world)

    c = world.component(world.entity("/Cam"), Camera)
    assert (c.f_stop, c.focus_distance) == pytest.approx((2.8, 2.5))
    assert (c.exposure, c.exposure_iso, c.exposure_time, c.exposure_f_stop, c.exposure_responsivity) == pytest.approx(
        (1.5, 400.0, 0.01, 4.0, 0.9)
    )
    assert c.vertical_fov == pytest.approx(2 * math.atan(15.2908 / (2 * 50.0)))  # USD's fallback lens
