"""MaterialX materials (engine/scene/materialx.py, mtlx_nodes.py): .mtlx documents referenced from
USD and USD-native MaterialX networks, on real files written here (usd-core, OpenImageIO, XML), and
the OpenChessSet when ../shared/usd-wg is there."""

from __future__ import annotations

import logging
import time
from pathlib import Path

import numpy as np
import OpenImageIO as oiio
import pytest
from pxr import Gf, Sdf, UsdShade
from usd_helpers import bind, new_stage, quad_mesh

from engine.components import MeshRenderer
from engine.scene import load_scene
from engine.scene import materialx as mtlx_module
from engine.world import World

USD_WG = Path(__file__).resolve().parent.parent.parent / "shared" / "usd-wg"
CHESS = USD_WG / "full_assets" / "OpenChessSet" / "chess_set.usda"


@pytest.fixture
def world():
    w = World("materialx-test")
    yield w
    w.close()


def write_image(path: Path, pixels: np.ndarray) -> Path:
    spec = oiio.ImageSpec(pixels.shape[1], pixels.shape[0], pixels.shape[2], "uint8")
    out = oiio.ImageOutput.create(str(path))
    assert out is not None and out.open(str(path), spec) and out.write_image(np.ascontiguousarray(pixels))
    out.close()
    return path


def srgb_to_linear(c):
    c = np.asarray(c, dtype=np.float64)
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)


def mtlx(body: str, version: str = "1.39") -> str:
    return f'<?xml version="1.0"?>\n<materialx version="{version}" colorspace="lin_rec709">\n{body}\n</materialx>\n'


def material(name: str, shader: str) -> str:
    return (f'<surfacematerial name="{name}" type="material">'
            f'<input name="surfaceshader" type="surfaceshader" nodename="{shader}" /></surfacematerial>')


def referencing_scene(tmp_path: Path, document: str, bindings: dict[str, str], file: str = "look.mtlx") -> Path:
    """A scene whose /Asset/Materials references `file` (written from `document`) and whose quads
    (name -> surfacematerial) bind /Asset/Materials/<name>, as the OpenChessSet does."""
    (tmp_path / file).write_text(document)
    quads = "\n".join(
        f'''    def Mesh "{quad}" (prepend apiSchemas = ["MaterialBindingAPI"])
    {{
        uniform token subdivisionScheme = "none"
        int[] faceVertexCounts = [4]
        int[] faceVertexIndices = [0, 1, 2, 3]
        point3f[] points = [(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0)]
        texCoord2f[] primvars:st = [(0, 0), (1, 0), (1, 1), (0, 1)] (interpolation = "vertex")
        color3f[] primvars:displayColor = [(0.9, 0.5, 0.1)]
        rel material:binding = </Asset/Materials/{name}>
    }}''' for quad, name in bindings.items())
    path = tmp_path / "scene.usda"
    path.write_text(f'''#usda 1.0
(
    metersPerUnit = 1
    upAxis = "Y"
)

def Xform "Asset"
{{
    def Scope "Materials" (
        prepend references = @./{file}@</MaterialX/Materials>
    )
    {{
    }}
{quads}
}}
''')
    return path


def warnings_about(caplog, text: str) -> list[str]:
    return [r.getMessage() for r in caplog.records if r.levelno >= logging.WARNING and text in r.getMessage()]


# -- .mtlx documents ----------------------------------------------------------------------------


STANDARD = mtlx(f'''
  <nodegraph name="NG">
    <image name="albedo" type="color3">
      <input name="file" type="filename" value="tex/albedo.png" colorspace="srgb_texture" />
      <input name="uaddressmode" type="string" value="clamp" />
      <input name="vaddressmode" type="string" value="mirror" />
    </image>
    <tiledimage name="rough" type="float">
      <input name="file" type="filename" value="tex/rough.png" />
      <input name="uvtiling" type="vector2" value="2, 3" />
      <input name="uvoffset" type="vector2" value="0.25, 0.5" />
    </tiledimage>
    <image name="packed" type="color3">
      <input name="file" type="filename" value="tex/packed.png" />
    </image>
    <extract name="metal" type="float">
      <input name="in" type="color3" nodename="packed" />
      <input name="index" type="integer" value="2" />
    </extract>
    <image name="bumps" type="vector3">
      <input name="file" type="filename" value="tex/normal.png" />
    </image>
    <normalmap name="nmap" type="vector3">
      <input name="in" type="vector3" nodename="bumps" />
      <input name="scale" type="float" value="0.5" />
    </normalmap>
    <output name="base_color_out" type="color3" nodename="albedo" />
    <output name="rough_out" type="float" nodename="rough" />
    <output name="metal_out" type="float" nodename="metal" />
    <output name="normal_out" type="vector3" nodename="nmap" />
  </nodegraph>
  <standard_surface name="S" type="surfaceshader">
    <input name="base" type="float" value="0.5" />
    <input name="base_color" type="color3" nodegraph="NG" output="base_color_out" />
    <input name="specular_roughness" type="float" nodegraph="NG" output="rough_out" />
    <input name="metalness" type="float" nodegraph="NG" output="metal_out" />
    <input name="normal" type="vector3" nodegraph="NG" output="normal_out" />
    <input name="coat" type="float" value="0.3" />
    <input name="coat_roughness" type="float" value="0.2" />
    <input name="specular_IOR" type="float" value="1.33" />
    <input name="transmission" type="float" value="0.25" />
    <input name="emission" type="float" value="2" />
    <input name="emission_color" type="color3" value="1, 0.5, 0.25" />
    <input name="opacity" type="color3" value="0.5, 0.5, 0.5" />
  </standard_surface>
  {material("M", "S")}
''')


def textures(tmp_path: Path) -> None:
    (tmp_path / "tex").mkdir()
    write_image(tmp_path / "tex/albedo.png", np.full((4, 4, 3), (255, 128, 0), np.uint8))
    write_image(tmp_path / "tex/rough.png", np.full((2, 2, 1), 51, np.uint8))
    write_image(tmp_path / "tex/packed.png", np.full((2, 2, 3), (0, 0, 204), np.uint8))
    write_image(tmp_path / "tex/normal.png", np.full((2, 2, 3), (128, 128, 255), np.uint8))


def test_a_referenced_document_becomes_the_material_of_its_binding_target(tmp_path, world):
    textures(tmp_path)
    path = referencing_scene(tmp_path, STANDARD, {"A": "M", "B": "M"})

    loaded = load_scene(path, world)

    assert loaded.problems == []
    key = "/Asset/Materials/M"
    assert world.component(world.entity("/Asset/A"), MeshRenderer).material == key
    m = world.materials[key]
    assert (m.clearcoat, m.clearcoat_roughness, m.ior, m.transmission) == pytest.approx((0.3, 0.2, 1.33, 0.25))
    assert m.emissive_color == pytest.approx((2.0, 1.0, 0.5)) and m.opacity == pytest.approx(0.5)
    assert m.specular_color is None
    base = m.textures["diffuseColor"]  # base_color x base: the weight is the texture's scale
    assert base.texture == str((tmp_path / "tex/albedo.png").resolve())
    assert (base.channel, base.color_space, base.wrap_s, base.wrap_t) == ("rgb", "sRGB", "clamp", "mirror")
    assert base.scale == pytest.approx((0.5, 0.5, 0.5, 1.0)) and base.bias == pytest.approx((0, 0, 0, 0))
    assert m.diffuse_color == pytest.approx(0.5 * srgb_to_linear([1.0, 128 / 255, 0.0]), abs=1e-6)
    rough = m.textures["roughness"]  # tiledimage: uv * tiling - offset
    assert (rough.channel, rough.color_space, rough.wrap_s) == ("r", "raw", "repeat")
    assert rough.uv_transform == pytest.approx((2, 3, 0, -0.25, -0.5)) and m.roughness == pytest.approx(0.2)
    metal = m.textures["metallic"]
    assert metal.texture.endswith("packed.png") and metal.channel == "b" and m.metallic == pytest.approx(0.8)
    normal = m.textures["normal"]  # normalmap scale 0.5: xy = (2t - 1) * 0.5
    assert normal.channel == "rgb" and normal.color_space == "raw" and normal.uv_set == "st"
    assert normal.scale == pytest.approx((1.0, 1.0, 2.0, 1.0)) and normal.bias == pytest.approx((-0.5, -0.5, -1, 0))
    assert set(loaded.documents) == {(tmp_path / "look.mtlx").resolve()}
    assert loaded.documents[(tmp_path / "look.mtlx").resolve()].materials == {key: "M"}
    assert set(loaded.assets) == {(tmp_path / "tex" / n).resolve() for n in
                                  ("albedo.png", "rough.png", "packed.png", "normal.png")}


def test_each_document_is_read_once_and_each_binding_target_has_its_material(tmp_path, world, monkeypatch):
    document = mtlx(f'''
  <standard_surface name="Red" type="surfaceshader"><input name="base_color" type="color3" value="1, 0, 0" />
  </standard_surface>
  <standard_surface name="Blue" type="surfaceshader"><input name="base_color" type="color3" value="0, 0, 1" />
    <input name="metalness" type="float" value="1" /></standard_surface>
  {material("MRed", "Red")}{material("MBlue", "Blue")}''')
    path = referencing_scene(tmp_path, document, {"A": "MRed", "B": "MBlue", "C": "MRed"})
    calls = []
    real = mtlx_module.read_document
    monkeypatch.setattr(mtlx_module, "read_document", lambda file: calls.append(file) or real(file))

    load_scene(path, world)

    assert calls == [(tmp_path / "look.mtlx").resolve()]
    assert world.materials["/Asset/Materials/MRed"].diffuse_color == pytest.approx((1.0, 0.0, 0.0))  # base 1
    blue = world.materials["/Asset/Materials/MBlue"]
    assert blue.diffuse_color == pytest.approx((0.0, 0.0, 1.0)) and blue.metallic == 1.0
    keys = {world.component(world.entity(f"/Asset/{q}"), MeshRenderer).material for q in "ABC"}
    assert keys == {"/Asset/Materials/MRed", "/Asset/Materials/MBlue"}


def test_a_graph_that_is_more_than_an_image_is_baked_and_its_texels_are_the_graph(tmp_path, world):
    (tmp_path / "tex").mkdir()
    rng = np.random.default_rng(7)
    a = rng.integers(0, 256, (4, 8, 1), dtype=np.uint8)
    b = rng.integers(0, 256, (2, 4, 3), dtype=np.uint8)
    write_image(tmp_path / "tex/a.png", a)
    write_image(tmp_path / "tex/b.png", b)
    document = mtlx(f'''
  <nodegraph name="G">
    <image name="a" type="float"><input name="file" type="filename" value="tex/a.png" /></image>
    <image name="b" type="color3"><input name="file" type="filename" value="tex/b.png" />
      <input name="filtertype" type="string" value="closest" /></image>
    <ramplr name="ramp" type="float"><input name="valuel" type="float" value="0" />
      <input name="valuer" type="float" value="1" /></ramplr>
    <multiply name="ab" type="color3"><input name="in1" type="color3" nodename="b" />
      <input name="in2" type="float" nodename="a" /></multiply>
    <add name="sum" type="color3"><input name="in1" type="color3" nodename="ab" />
      <input name="in2" type="float" nodename="ramp" /></add>
    <output name="out" type="color3" nodename="sum" />
  </nodegraph>
  <nodegraph name="P">
    <checkerboard name="check" type="color3"><input name="color1" type="color3" value="1, 1, 1" />
      <input name="color2" type="color3" value="0, 0, 0" /><input name="uvtiling" type="vector2" value="4, 4" />
    </checkerboard>
    <extract name="r" type="float"><input name="in" type="color3" nodename="check" />
      <input name="index" type="integer" value="0" /></extract>
    <output name="out" type="float" nodename="r" />
  </nodegraph>
  <standard_surface name="S" type="surfaceshader">
    <input name="base" type="float" value="1" />
    <input name="base_color" type="color3" nodegraph="G" output="out" />
    <input name="specular_roughness" type="float" nodegraph="P" output="out" />
  </standard_surface>
  {material("M", "S")}''')
    path = referencing_scene(tmp_path, document, {"Q": "M"})

    loaded = load_scene(path, world)

    assert loaded.problems == []
    m = world.materials["/Asset/Materials/M"]
    file = (tmp_path / "look.mtlx").resolve()
    ref = m.textures["diffuseColor"]
    assert ref.texture == f"{file}#M#diffuseColor" and ref.color_space == "raw" and ref.channel == "rgb"
    baked = world.textures[ref.texture].pixels
    assert baked.shape == (4, 8, 3) and baked.dtype == np.float32  # the largest image's resolution
    # By hand: texel (y, x) is at the centre of a's texel, u = (x + 0.5) / 8; b (closest) has half the size.
    y, x = np.mgrid[0:4, 0:8]
    expected = b[y // 2, x // 2] / 255.0 * (a[y, x] / 255.0) + ((x + 0.5) / 8)[..., None]
    np.testing.assert_allclose(baked, expected, atol=1e-6)
    assert m.diffuse_color == pytest.approx(expected.reshape(-1, 3).mean(axis=0), abs=1e-6)
    assert (ref.wrap_s, ref.wrap_t) == ("clamp", "repeat")  # the ramp's ends differ; the images repeat
    rough = m.textures["roughness"]
    checker = world.textures[rough.texture].pixels  # procedural: 256 x 256
    assert rough.texture == f"{file}#M#roughness" and checker.shape == (256, 256, 1) and rough.channel == "r"
    yy, xx = np.mgrid[0:256, 0:256]
    u, v = (xx + 0.5) / 256, 1 - (yy + 0.5) / 256
    np.testing.assert_array_equal(checker[..., 0], (np.floor(4 * u) + np.floor(4 * v)) % 2)
    assert m.roughness == pytest.approx(0.5) and (rough.wrap_s, rough.wrap_t) == ("repeat", "repeat")


def test_bad_documents_and_nodes_warn_once_and_fall_back(tmp_path, world, caplog):
    (tmp_path / "broken.mtlx").write_text("<materialx version='1.39'><standard_surface name='S'")
    document = mtlx(f'''
  <nodegraph name="G">
    <mystery name="odd" type="color3"><input name="in" type="float" value="1" /></mystery>
    <noise2d name="noisy" type="float" />
    <image name="gone" type="float"><input name="file" type="filename" value="missing.png" />
      <input name="default" type="float" value="0.25" /></image>
    <output name="odd_out" type="color3" nodename="odd" />
    <output name="noise_out" type="float" nodename="noisy" />
    <output name="gone_out" type="float" nodename="gone" />
  </nodegraph>
  <standard_surface name="S" type="surfaceshader">
    <input name="base_color" type="color3" nodegraph="G" output="odd_out" />
    <input name="coat" type="float" nodegraph="G" output="noise_out" />
    <input name="specular_roughness" type="float" nodegraph="G" output="gone_out" />
  </standard_surface>
  {material("M", "S")}''')
    path = referencing_scene(tmp_path, document, {"Q": "M"})
    text = path.read_text().replace('@./look.mtlx@</MaterialX/Materials>',
                                    '[@./look.mtlx@</MaterialX/Materials>, @./broken.mtlx@</MaterialX/Materials>]')
    text = text.replace('def Xform "Asset"\n{', 'def Xform "Asset"\n{\n    def Scope "Other" (\n'
                        '        prepend references = @./broken.mtlx@</MaterialX/Materials>\n    )\n    {\n    }\n'
                        '    def Mesh "Lost" (prepend apiSchemas = ["MaterialBindingAPI"])\n    {\n'
                        '        uniform token subdivisionScheme = "none"\n'
                        '        color3f[] primvars:displayColor = [(0.1, 0.2, 0.3)]\n'
                        '        int[] faceVertexCounts = [3]\n        int[] faceVertexIndices = [0, 1, 2]\n'
                        '        point3f[] points = [(0, 0, 0), (1, 0, 0), (1, 1, 0)]\n'
                        '        rel material:binding = </Asset/Other/M>\n    }\n')
    path.write_text(text)

    loaded = load_scene(path, world)

    m = world.materials["/Asset/Materials/M"]
    mystery = warnings_about(caplog, "'G/odd'")
    assert len(mystery) == 1 and "mystery" in mystery[0] and "look.mtlx" in mystery[0] and "no definition" in mystery[0]
    assert m.diffuse_color == pytest.approx((0.8, 0.8, 0.8))  # base_color's default, times base 1
    noise = warnings_about(caplog, "noise2d")
    assert len(noise) == 1 and "'G/noisy'" in noise[0] and m.clearcoat == 0.0
    missing = warnings_about(caplog, "missing.png")
    assert len(missing) == 1 and "not found" in missing[0] and "G/gone" in missing[0]
    assert m.roughness == pytest.approx(0.25) and m.textures["roughness"].fallback[0] == pytest.approx(0.25)
    broken = warnings_about(caplog, "broken.mtlx")
    assert len(broken) == 1 and "does not read" in broken[0]
    lost = world.component(world.entity("/Asset/Lost"), MeshRenderer).material
    assert lost == "/Asset/Lost.primvars:displayColor" and world.materials[lost].diffuse_color == pytest.approx(
        (0.1, 0.2, 0.3))
    assert loaded.failed_textures == [(tmp_path / "missing.png").resolve()]
    assert all("Cannot determine file format" not in p.message for p in loaded.problems)


def test_a_value_that_does_not_parse_and_a_cycle_warn_and_keep_the_defaults(tmp_path, world, caplog):
    (tmp_path / "tex").mkdir()
    write_image(tmp_path / "tex/t.png", np.full((2, 2, 1), 100, np.uint8))
    document = mtlx(f'''
  <nodegraph name="G">
    <image name="t" type="float"><input name="file" type="filename" value="tex/t.png" /></image>
    <add name="a" type="float"><input name="in1" type="float" nodename="b" />
      <input name="in2" type="float" nodename="t" /></add>
    <multiply name="b" type="float"><input name="in1" type="float" nodename="a" />
      <input name="in2" type="float" nodename="t" /></multiply>
    <output name="out" type="float" nodename="a" />
  </nodegraph>
  <standard_surface name="S" type="surfaceshader">
    <input name="base" type="float" value="lots" />
    <input name="coat" type="float" nodegraph="G" output="out" />
  </standard_surface>
  {material("M", "S")}''')
    path = referencing_scene(tmp_path, document, {"Q": "M"})

    load_scene(path, world)

    m = world.materials["/Asset/Materials/M"]
    assert m.diffuse_color == pytest.approx((0.8, 0.8, 0.8)) and m.clearcoat == 0.0
    assert len(warnings_about(caplog, "'lots' is not a float")) == 1
    cycle = warnings_about(caplog, "cycle")
    assert len(cycle) == 1 and "look.mtlx" in cycle[0] and "clearcoat" not in m.textures


# -- USD-native networks ------------------------------------------------------------------------


def shader(stage, path: str, shader_id: str, **inputs) -> UsdShade.Shader:
    s = UsdShade.Shader.Define(stage, path)
    s.CreateIdAttr(shader_id)
    for name, (kind, value) in inputs.items():
        s.CreateInput(name, kind).Set(value)
    return s


def mtlx_material(stage, path: str, surface: UsdShade.Shader) -> UsdShade.Material:
    m = UsdShade.Material.Define(stage, path)
    m.CreateSurfaceOutput("mtlx").ConnectToSource(surface.ConnectableAPI(), "out")
    return m


def test_usd_native_networks_of_every_surface_kind(tmp_path, world):
    write_image(tmp_path / "wood.png", np.full((2, 2, 3), (200, 100, 50), np.uint8))
    stage, path = new_stage(tmp_path)
    T = Sdf.ValueTypeNames
    # standard_surface <- NodeGraph output <- image (texcoord from texcoord) x 0.5 tint
    surface = shader(stage, "/Looks/Std/Surface", "ND_standard_surface_surfaceshader",
                     metalness=(T.Float, 0.75), coat=(T.Float, 0.5))
    graph = UsdShade.NodeGraph.Define(stage, "/Looks/Std/Graph")
    texcoord = shader(stage, "/Looks/Std/Graph/UV", "ND_texcoord_vector2")
    image = shader(stage, "/Looks/Std/Graph/Image", "ND_image_color3")
    image.CreateInput("file", T.Asset).Set("./wood.png")
    image.GetInput("file").GetAttr().SetColorSpace("srgb_texture")
    image.CreateInput("texcoord", T.Float2).ConnectToSource(texcoord.ConnectableAPI(), "out")
    tint = shader(stage, "/Looks/Std/Graph/Tint", "ND_multiply_color3FA", in2=(T.Float, 0.5))
    tint.CreateInput("in1", T.Color3f).ConnectToSource(image.ConnectableAPI(), "out")
    graph.CreateOutput("color", T.Color3f).ConnectToSource(tint.ConnectableAPI(), "out")
    surface.CreateInput("base_color", T.Color3f).ConnectToSource(graph.ConnectableAPI(), "color")
    bind(quad_mesh(stage, "/Std").GetPrim(), mtlx_material(stage, "/Looks/Std", surface))
    # open_pbr_surface constants
    bind(quad_mesh(stage, "/Open").GetPrim(), mtlx_material(stage, "/Looks/Open", shader(
        stage, "/Looks/Open/Surface", "ND_open_pbr_surface_surfaceshader", base_weight=(T.Float, 0.5),
        base_color=(T.Color3f, Gf.Vec3f(1, 0.5, 0)), base_metalness=(T.Float, 0.25),
        specular_roughness=(T.Float, 0.4), emission_luminance=(T.Float, 10.0),
        emission_color=(T.Color3f, Gf.Vec3f(1, 1, 0)), geometry_opacity=(T.Float, 0.6), coat_weight=(T.Float, 0.7),
        coat_roughness=(T.Float, 0.3), specular_ior=(T.Float, 1.6), transmission_weight=(T.Float, 0.9))))
    # gltf_pbr MASK
    bind(quad_mesh(stage, "/Gltf").GetPrim(), mtlx_material(stage, "/Looks/Gltf", shader(
        stage, "/Looks/Gltf/Surface", "ND_gltf_pbr_surfaceshader", base_color=(T.Color3f, Gf.Vec3f(0.2, 0.3, 0.4)),
        metallic=(T.Float, 0.1), roughness=(T.Float, 0.9), alpha=(T.Float, 0.4), alpha_mode=(T.Int, 1),
        alpha_cutoff=(T.Float, 0.3), occlusion=(T.Float, 0.7), clearcoat=(T.Float, 0.2))))
    # ND_UsdPreviewSurface, specular workflow
    bind(quad_mesh(stage, "/Preview").GetPrim(), mtlx_material(stage, "/Looks/Preview", shader(
        stage, "/Looks/Preview/Surface", "ND_UsdPreviewSurface_surfaceshader",
        diffuseColor=(T.Color3f, Gf.Vec3f(0.1, 0.2, 0.3)), useSpecularWorkflow=(T.Int, 1),
        specularColor=(T.Color3f, Gf.Vec3f(0.9, 0.8, 0.7)), opacityThreshold=(T.Float, 0.5),
        clearcoatRoughness=(T.Float, 0.05))))
    stage.GetRootLayer().Save()

    loaded = load_scene(path, world)

    assert loaded.problems == []
    std = world.materials["/Looks/Std"]
    ref = std.textures["diffuseColor"]
    assert ref.texture == str((tmp_path / "wood.png").resolve()) and ref.color_space == "sRGB"
    assert ref.scale == pytest.approx((0.5, 0.5, 0.5, 1.0)) and ref.uv_set == "st"
    assert std.diffuse_color == pytest.approx(0.5 * srgb_to_linear(np.array([200, 100, 50]) / 255), abs=1e-6)
    assert (std.metallic, std.clearcoat, std.roughness) == pytest.approx((0.75, 0.5, 0.2))
    op = world.materials["/Looks/Open"]
    assert op.diffuse_color == pytest.approx((0.5, 0.25, 0.0)) and op.emissive_color == pytest.approx((10, 10, 0))
    assert (op.metallic, op.roughness, op.opacity, op.clearcoat, op.clearcoat_roughness, op.ior, op.transmission) == \
        pytest.approx((0.25, 0.4, 0.6, 0.7, 0.3, 1.6, 0.9))
    gl = world.materials["/Looks/Gltf"]
    assert gl.diffuse_color == pytest.approx((0.2, 0.3, 0.4)) and (gl.metallic, gl.roughness) == pytest.approx(
        (0.1, 0.9))
    assert (gl.opacity, gl.opacity_threshold, gl.occlusion, gl.clearcoat) == pytest.approx((0.4, 0.3, 0.7, 0.2))
    pv = world.materials["/Looks/Preview"]
    assert pv.specular_color == pytest.approx((0.9, 0.8, 0.7)) and pv.diffuse_color == pytest.approx((0.1, 0.2, 0.3))
    assert (pv.opacity_threshold, pv.clearcoat_roughness) == pytest.approx((0.5, 0.05))


# -- the OpenChessSet ------------------------------------------------------------------------------


@pytest.mark.skipif(not CHESS.is_file(), reason=f"{USD_WG} is absent: the USD Working Group assets live beside "
                    "the repository, in ../shared/usd-wg")
def test_the_chess_set_loads_its_materialx_looks(world):
    loaded = load_scene(CHESS, world)

    assert [p for p in loaded.problems if "MaterialX" in (p.feature or "") or "mtlx" in p.message] == []
    assert len(loaded.documents) == 7 and sum(len(u.materials) for u in loaded.documents.values()) == 21
    key = "/ChessSet/Black/King/Materials/M_King_B"
    assert world.component(world.entity("/ChessSet/Black/King/Geom/Render"), MeshRenderer).material == key
    king = world.materials[key]
    tex = CHESS.parent / "assets" / "King" / "tex"
    channels = {slot: (Path(ref.texture).name, ref.channel, ref.color_space) for slot, ref in king.textures.items()}
    assert channels == {
        "diffuseColor": ("king_black_base_color.jpg", "rgb", "sRGB"),
        "metallic": ("king_shared_metallic.jpg", "r", "raw"),
        "roughness": ("king_black_roughness.jpg", "r", "raw"),
        "normal": ("king_black_normal.jpg", "rgb", "raw"),
    }
    assert king.textures["normal"].scale == pytest.approx((2, 2, 2, 1))
    assert Path(king.textures["diffuseColor"].texture) == (tex / "king_black_base_color.jpg").resolve()
    assert all(ref.texture in world.textures for ref in king.textures.values())


# -- hot reload -------------------------------------------------------------------------------------


def test_a_saved_mtlx_reloads_the_materials_read_from_it(tmp_path):
    from engine.app import App
    from engine.hotreload import FileWatcher, HotReload, watch_scene
    from engine.scene.reconcile import SceneReloader

    def document(red: float) -> str:
        return mtlx(f'<standard_surface name="S" type="surfaceshader"><input name="base" type="float" value="1" />'
                    f'<input name="base_color" type="color3" value="{red}, 0, 0" /></standard_surface>'
                    f'{material("M", "S")}')

    path = referencing_scene(tmp_path, document(0.25), {"Q": "M"})
    world = World("mtlx-reload")
    loaded = load_scene(path, world)
    reload = HotReload(FileWatcher(debounce=0.05))
    app = App(world, reload=reload)
    reloader = SceneReloader(world, loaded)
    watch_scene(reload, reloader)
    file = (tmp_path / "look.mtlx").resolve()
    assert file in reload.watcher.watched_files()
    reload.start()
    try:
        time.sleep(0.1)
        before = world.materials["/Asset/Materials/M"]
        assert before.diffuse_color == pytest.approx((0.25, 0, 0))
        (tmp_path / "look.mtlx").write_text("<materialx version='1.39'><broken")  # refused: the last good stays
        deadline = time.monotonic() + 0.3
        while time.monotonic() < deadline:
            app.step(1 / 60)
            time.sleep(0.01)
        assert world.materials["/Asset/Materials/M"].diffuse_color == pytest.approx((0.25, 0, 0))
        (tmp_path / "look.mtlx").write_text(document(0.75))
        deadline = time.monotonic() + 3.0
        while time.monotonic() < deadline:
            app.step(1 / 60)
            if world.materials["/Asset/Materials/M"].diffuse_color == pytest.approx((0.75, 0, 0)):
                break
            time.sleep(0.01)
        after = world.materials["/Asset/Materials/M"]
        assert after.diffuse_color == pytest.approx((0.75, 0, 0)) and after is before  # updated in place
    finally:
        reload.stop()
        app.close()
