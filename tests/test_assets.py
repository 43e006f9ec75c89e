"""Assets through USD's resolver (Ar): textures and skies inside .usdz packages, UDIM tile sets packed
into one atlas, and a stage with several DomeLights. Real files written with usd-core and
OpenImageIO; the UDIM atlas is also drawn on llvmpipe."""

from __future__ import annotations

import math
import tempfile
from collections.abc import Iterator
from pathlib import Path

import moderngl
import numpy as np
import OpenImageIO as oiio
import pytest
from pxr import Gf, Sdf, UsdGeom, UsdLux, UsdShade
from render_helpers import camera_world, render_world
from usd_helpers import bind, new_stage, preview_material, quad_mesh

from engine import geometry
from engine.components import Camera, Environment, Lighting, MeshRenderer
from engine.render.gbuffer import uv_transform_rows
from engine.render.renderer import Renderer
from engine.render.shaders import ShaderLibrary
from engine.scene import load_scene
from engine.scene import textures as textures_module
from engine.scene.lights import UNUSED_DOME
from engine.scene.reconcile import SceneReloader
from engine.scene.report import build_report
from engine.scene.textures import UdimGrid, checker
from engine.world import World

RED, GREEN, BLUE, WHITE = (255, 0, 0), (0, 255, 0), (0, 0, 255), (255, 255, 255)


@pytest.fixture
def world() -> Iterator[World]:
    w = World("asset-test")
    yield w
    w.close()


def write_image(path: Path, pixels: np.ndarray, fmt: str = "uint8") -> Path:
    """Write (H, W, C) `pixels` with OpenImageIO as `fmt` (uint8, half, float)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    spec = oiio.ImageSpec(pixels.shape[1], pixels.shape[0], pixels.shape[2], fmt)
    out = oiio.ImageOutput.create(str(path))
    assert out is not None and out.open(str(path), spec) and out.write_image(np.ascontiguousarray(pixels))
    out.close()
    return path


def solid(color: tuple[int, ...], size: tuple[int, int] = (4, 4)) -> np.ndarray:
    return np.full((*size, len(color)), color, np.uint8)


def textured(stage, path: str, file: str, **inputs) -> UsdShade.Material:
    """A material whose diffuseColor reads `file` through a UsdUVTexture fed by primvars:st (through
    a UsdTransform2d when `inputs` has scale / rotation / translation); other `inputs` (fallback)
    set on the texture."""
    material = preview_material(stage, path)
    surface = UsdShade.Shader(stage.GetPrimAtPath(f"{path}/Surface"))
    texture = UsdShade.Shader.Define(stage, f"{path}/Texture")
    texture.CreateIdAttr("UsdUVTexture")
    texture.CreateInput("file", Sdf.ValueTypeNames.Asset).Set(file)
    if "fallback" in inputs:
        texture.CreateInput("fallback", Sdf.ValueTypeNames.Float4).Set(inputs.pop("fallback"))
    float2 = Sdf.ValueTypeNames.Float2
    reader = UsdShade.Shader.Define(stage, f"{path}/Reader")
    reader.CreateIdAttr("UsdPrimvarReader_float2")
    reader.CreateInput("varname", Sdf.ValueTypeNames.Token).Set("st")
    st = reader.CreateOutput("result", float2)
    if inputs:
        transform = UsdShade.Shader.Define(stage, f"{path}/Transform")
        transform.CreateIdAttr("UsdTransform2d")
        transform.CreateInput("in", float2).ConnectToSource(st)
        for name, value in inputs.items():
            kind = Sdf.ValueTypeNames.Float if name == "rotation" else float2
            transform.CreateInput(name, kind).Set(value)
        st = transform.CreateOutput("result", float2)
    texture.CreateInput("st", float2).ConnectToSource(st)
    surface.GetInput("diffuseColor").ConnectToSource(texture.CreateOutput("rgb", Sdf.ValueTypeNames.Float3))
    return material


def package(usdz: Path, entries: dict[str, Path | bytes]) -> Path:
    """A .usdz at `usdz` holding `entries` (name in the archive -> file or bytes), the first the root layer."""
    writer = Sdf.ZipFileWriter.CreateNew(str(usdz))
    scratch = usdz.parent / "scratch"
    scratch.mkdir(exist_ok=True)
    for name, source in entries.items():
        if isinstance(source, bytes):
            file = scratch / name.replace("/", "_")
            file.write_bytes(source)
            source = file
        assert writer.AddFile(str(source), name)
    writer.Save()
    return usdz


def problems_about(loaded, text: str) -> list[str]:
    return [p.message for p in loaded.problems if text in p.message]


# -- textures inside a .usdz package ----------------------------------------------------------------


def test_texture_and_sky_inside_a_usdz_are_read_through_the_resolver(tmp_path, world):
    pixels = np.zeros((4, 8, 3), np.uint8)
    pixels[0] = RED  # the top row red: row 0 is the top of the image
    pixels[:, -1] = GREEN
    src = tmp_path / "src"
    write_image(src / "textures" / "color.png", pixels)
    sky = np.ones((4, 8, 3), np.float32)
    sky[:2] = (0.25, 0.5, 3.0)
    write_image(tmp_path / "src" / "sky.exr", sky, "float")
    stage, path = new_stage(tmp_path / "src")
    bind(quad_mesh(stage, "/Quad").GetPrim(), textured(stage, "/Looks/M", "./textures/color.png"))
    UsdLux.DomeLight.Define(stage, "/Sky").CreateTextureFileAttr("./sky.exr")
    stage.GetRootLayer().Save()
    usdz = package(tmp_path / "model.usdz", {"scene.usda": path, "textures/color.png": src / "textures/color.png",
                                              "sky.exr": src / "sky.exr"})
    for leftover in (tmp_path / "src").rglob("*.*"):
        leftover.unlink()  # nothing left beside the package: what is read comes out of it

    loaded = load_scene(usdz, world)

    key = f"{usdz.resolve()}[textures/color.png]"
    ref = world.materials["/Looks/M"].textures["diffuseColor"]
    assert ref.texture == key and not loaded.problems
    data = world.textures[key]
    assert data.pixels.dtype == np.uint8 and data.srgb
    np.testing.assert_array_equal(data.pixels, pixels)
    environment = world.component(world.entity("/Sky"), Environment)
    assert environment.texture == f"{usdz.resolve()}[sky.exr]"
    np.testing.assert_array_equal(world.textures[environment.texture].pixels, sky)
    assert loaded.assets == [Path(key), Path(environment.texture)]


def test_missing_corrupt_and_oversized_package_entries_fall_back_with_one_message_each(
    tmp_path, world, monkeypatch
):
    noise = np.random.default_rng(1).integers(0, 256, (64, 64, 3), dtype=np.uint8)
    good = write_image(tmp_path / "good.png", noise)  # noise: ~12 kB that do not compress
    stage, path = new_stage(tmp_path / "src")
    for name, file in (("Gone", "./textures/gone.png"), ("Bad", "./textures/bad.png"),
                       ("Big", "./textures/big.png")):
        bind(quad_mesh(stage, f"/{name}").GetPrim(),
             textured(stage, f"/Looks/{name}", file, fallback=Gf.Vec4f(0.5, 0.25, 0.125, 1)))
    stage.GetRootLayer().Save()
    usdz = package(tmp_path / "broken.usdz", {"scene.usda": path, "textures/bad.png": good.read_bytes()[:100],
                                               "textures/big.png": good.read_bytes()})
    monkeypatch.setattr(textures_module, "MAX_ASSET_BYTES", 5000)
    spool = tmp_path / "spool"
    spool.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(spool))

    loaded = load_scene(usdz, world)

    root = usdz.resolve()
    gone, bad, big = (f"{root}[textures/{name}.png]" for name in ("gone", "bad", "big"))
    assert [m for m in loaded.warnings if "gone.png" in m] == [
        f"/Looks/Gone/Texture.inputs:file: texture file {gone} not found; drawing a checker instead"
    ]
    bad_messages, big_messages = problems_about(loaded, "bad.png"), problems_about(loaded, "big.png")
    assert len(bad_messages) == 1 and bad_messages[0] in loaded.errors and "cannot decode" in bad_messages[0]
    assert "speculum-texture" not in bad_messages[0]  # named as the package entry, not the spooled copy
    assert len(big_messages) == 1 and "bytes, more than the 5,000 bytes read from a package" in big_messages[0]
    for key, name in ((gone, "Gone"), (bad, "Bad"), (big, "Big")):
        np.testing.assert_array_equal(world.textures[key].pixels, checker().pixels)
        assert world.materials[f"/Looks/{name}"].diffuse_color == pytest.approx((0.5, 0.25, 0.125))
    assert loaded.failed_textures == [Path(gone), Path(bad), Path(big)]
    assert list(spool.iterdir()) == []  # every spooled copy removed


def test_package_entries_keep_the_size_and_value_checks(tmp_path, world):
    wide = write_image(tmp_path / "wide.png", solid(WHITE, (4, textures_module.MAX_EDGE + 8)))
    nan = np.ones((2, 2, 3), np.float32)
    nan[0, 0] = (np.nan, np.inf, 1.0)
    hdr = write_image(tmp_path / "nan.exr", nan, "float")
    stage, path = new_stage(tmp_path / "src")
    UsdLux.DomeLight.Define(stage, "/Sky").CreateTextureFileAttr("./nan.exr")
    bind(quad_mesh(stage, "/Quad").GetPrim(), textured(stage, "/Looks/M", "./wide.png"))
    stage.GetRootLayer().Save()
    usdz = package(tmp_path / "checks.usdz", {"scene.usda": path, "wide.png": wide, "nan.exr": hdr})

    loaded = load_scene(usdz, world)

    shrunk = world.textures[f"{usdz.resolve()}[wide.png]"].pixels
    assert shrunk.shape == (2, (textures_module.MAX_EDGE + 8) // 2, 3)
    assert len(problems_about(loaded, "shrunk 2 times")) == 1
    sky = world.textures[f"{usdz.resolve()}[nan.exr]"].pixels
    assert sky[0, 0].tolist() == [0.0, 0.0, 1.0] and len(problems_about(loaded, "2 texel values that are NaN")) == 1


# -- UDIM ---------------------------------------------------------------------------------------


def udim_plane(stage, path: str = "/Plane"):
    """A 2 x 2 quad in the XY plane whose st spans [0, 2] x [0, 2]: the tiles 1001, 1002, 1011, 1012."""
    mesh = quad_mesh(stage, path)
    mesh.CreatePointsAttr([(0, 0, 0), (2, 0, 0), (2, 2, 0), (0, 2, 0)])
    UsdGeom.PrimvarsAPI(mesh).CreatePrimvar("st", Sdf.ValueTypeNames.TexCoord2fArray, "vertex").Set(
        [(0, 0), (2, 0), (2, 2), (0, 2)]
    )
    return mesh


@pytest.mark.parametrize("packaged", [False, True])
def test_udim_tiles_are_packed_into_one_atlas_and_the_uv_transform_looks_them_up(tmp_path, world, packaged):
    colors = {1001: RED, 1002: GREEN, 1011: BLUE, 1012: WHITE}
    src = tmp_path / "src"
    for tile, color in colors.items():
        write_image(src / "tex" / f"paint.{tile}.png", solid(color, (8, 8) if tile == 1012 else (4, 4)))
    stage, path = new_stage(src)
    bind(udim_plane(stage).GetPrim(), textured(stage, "/Looks/M", "./tex/paint.<UDIM>.png"))
    stage.GetRootLayer().Save()
    scene = path
    if packaged:
        scene = package(tmp_path / "udim.usdz", {"scene.usda": path, **{
            f"tex/paint.{t}.png": src / "tex" / f"paint.{t}.png" for t in colors}})

    loaded = load_scene(scene, world)

    base = f"{scene.resolve()}[tex/paint.<UDIM>.png]" if packaged else str(src.resolve() / "tex" / "paint.<UDIM>.png")
    ref = world.materials["/Looks/M"].textures["diffuseColor"]
    assert ref.texture == base and ref.uv_transform == pytest.approx((0.5, 0.5, 0.0, 0.0, 0.0))
    assert (ref.wrap_s, ref.wrap_t) == ("clamp", "clamp")
    atlas = world.textures[base].pixels
    assert atlas.shape == (16, 16, 3)  # every tile resized to the largest, 8 x 8
    assert [tuple(atlas[r, c]) for r, c in ((12, 4), (12, 12), (4, 4), (4, 12))] == [RED, GREEN, BLUE, WHITE]
    assert [p.message for p in loaded.problems] == [
        f"/Looks/M/Texture.inputs:file: the tiles of UDIM texture {base} differ in size; each is resized to 8 x 8"
    ]
    assert len(loaded.assets) == 4 and loaded.failed_textures == []


def test_udim_missing_tiles_read_the_fallback_and_the_transform_composes(tmp_path, world):
    write_image(tmp_path / "tex" / "t.1001.png", solid(RED))
    write_image(tmp_path / "tex" / "t.1013.png", solid(GREEN))  # u 2, v 1: a 3 x 2 grid, four tiles missing
    stage, path = new_stage(tmp_path)
    bind(udim_plane(stage).GetPrim(), textured(stage, "/Looks/M", "./tex/t.<UDIM>.png",
                                               fallback=Gf.Vec4f(0.5, 0.25, 0.0, 1.0),
                                               scale=Gf.Vec2f(2, 1), translation=Gf.Vec2f(0.5, 0.25)))
    stage.GetRootLayer().Save()

    load_scene(path, world)

    ref = world.materials["/Looks/M"].textures["diffuseColor"]
    assert ref.uv_transform == pytest.approx((2 / 3, 0.5, 0.0, 0.5 / 3, 0.125))
    atlas = world.textures[ref.texture].pixels
    assert atlas.shape == (8, 12, 3)
    assert tuple(atlas[6, 2]) == RED and tuple(atlas[2, 10]) == GREEN
    # The fallback, sRGB-encoded (the file is 8-bit sRGB read as a colour): 0.5 -> 188, 0.25 -> 137.
    assert tuple(atlas[2, 2]) == (188, 137, 0) and tuple(atlas[6, 10]) == (188, 137, 0)


def test_udim_grid_transform_matches_the_composed_matrix():
    """uv_atlas = (R S uv + t - (u0, v0)) / (columns, rows), as one UsdTransform2d: for a quarter turn
    on any grid, and for any rotation on a square grid."""
    uv = np.array([[0.3, 1.7], [2.5, 0.2], [1.0, 1.0]]).T
    for grid, transform in (
        (UdimGrid(1, 0, 3, 2), (2.0, 0.5, 0.0, 0.25, -0.5)),
        (UdimGrid(0, 2, 2, 5), (1.5, 3.0, 90.0, 1.0, 0.0)),
        (UdimGrid(0, 0, 4, 1), (1.0, 2.0, -270.0, 0.0, 0.5)),
        (UdimGrid(2, 1, 3, 3), (0.7, 1.3, 30.0, 0.1, 0.2)),
    ):
        rows = uv_transform_rows(transform)
        expected = (rows[:, :2] @ uv + rows[:, 2:] - [[grid.u0], [grid.v0]]) / [[grid.columns], [grid.rows]]
        combined = uv_transform_rows(grid.uv_transform(transform))
        np.testing.assert_allclose(combined[:, :2] @ uv + combined[:, 2:], expected, atol=1e-12)


def test_a_rotated_udim_set_gets_a_square_atlas(tmp_path, world):
    write_image(tmp_path / "t.1001.png", solid(RED))
    write_image(tmp_path / "t.1002.png", solid(GREEN))
    stage, path = new_stage(tmp_path)
    bind(udim_plane(stage).GetPrim(), textured(stage, "/Looks/M", "./t.<UDIM>.png", rotation=30.0))
    stage.GetRootLayer().Save()

    load_scene(path, world)

    ref = world.materials["/Looks/M"].textures["diffuseColor"]
    assert ref.texture == str(tmp_path.resolve() / "t.<UDIM>.png") + "#square"
    assert world.textures[ref.texture].pixels.shape == (8, 8, 3)
    assert ref.uv_transform == pytest.approx((0.5, 0.5, 30.0, 0.0, 0.0))


def test_a_udim_set_with_no_tile_is_one_warning_and_the_fallback(tmp_path, world):
    stage, path = new_stage(tmp_path)
    bind(udim_plane(stage).GetPrim(), textured(stage, "/Looks/M", "./none.<UDIM>.png",
                                               fallback=Gf.Vec4f(0.1, 0.2, 0.3, 1.0)))
    stage.GetRootLayer().Save()

    loaded = load_scene(path, world)

    pattern = str(tmp_path.resolve() / "none.<UDIM>.png")
    assert [p.message for p in loaded.problems] == [
        f"/Looks/M/Texture.inputs:file: no tile of UDIM texture {pattern} found (tiles 1001 to 1100 looked for); "
        "drawing a checker instead"
    ]
    np.testing.assert_array_equal(world.textures[pattern].pixels, checker().pixels)
    assert world.materials["/Looks/M"].diffuse_color == pytest.approx((0.1, 0.2, 0.3))
    assert loaded.failed_textures == [Path(pattern)]


def test_a_corrupt_udim_tile_is_one_error_and_filled(tmp_path, world):
    write_image(tmp_path / "t.1001.png", solid(RED))
    (tmp_path / "t.1002.png").write_bytes(b"not a png")
    stage, path = new_stage(tmp_path)
    bind(udim_plane(stage).GetPrim(), textured(stage, "/Looks/M", "./t.<UDIM>.png"))
    stage.GetRootLayer().Save()

    loaded = load_scene(path, world)

    assert len(loaded.errors) == 1 and "t.1002.png" in loaded.errors[0] and len(loaded.problems) == 1
    atlas = world.textures[str(tmp_path.resolve() / "t.<UDIM>.png")].pixels
    assert tuple(atlas[2, 2]) == RED and tuple(atlas[2, 6]) == (0, 0, 0)  # the default fallback, black
    assert loaded.failed_textures == [tmp_path.resolve() / "t.1002.png"]


SIZE = (32, 32)


@pytest.fixture
def renderer(gl_ctx: moderngl.Context, shaders: ShaderLibrary) -> Iterator[Renderer]:
    r = Renderer(gl_ctx, SIZE, shaders)
    yield r
    r.release()


def test_udim_atlas_draws_each_tile_on_its_quadrant(tmp_path, world, renderer):
    """The material as loaded, on a plane seen from above (+X right, -Z up the screen) whose uv span
    [0, 2] x [0, 2]: tile 1001 bottom left, 1002 bottom right, 1011 top left, 1012 top right."""
    for tile, color in {1001: RED, 1002: GREEN, 1011: BLUE, 1012: WHITE}.items():
        write_image(tmp_path / f"p.{tile}.png", solid(color))
    stage, path = new_stage(tmp_path)
    bind(udim_plane(stage).GetPrim(), textured(stage, "/Looks/M", "./p.<UDIM>.png"))
    stage.GetRootLayer().Save()
    load_scene(path, world)
    material = world.materials["/Looks/M"]

    height = 4.0
    view = camera_world((0.0, height, 0.0), (0.0, 0.0, 0.0), Lighting(view="albedo"))
    camera = view.entity("/camera")
    view.component(camera, Camera).vertical_fov = 2 * math.atan(1.0 / height)  # frames the 2 m plane
    plane = geometry.plane(2.0)
    plane.uvs = plane.uvs * 2.0
    view.meshes["plane"] = plane
    key = material.textures["diffuseColor"].texture
    view.textures[key] = world.textures[key]
    view.materials["m"] = material
    view.spawn("/plane", MeshRenderer("plane", "m"))
    try:
        render_world(renderer, view)
        albedo = renderer.read_gbuffer()["rt0"][..., :3].astype(int)
    finally:
        view.close()
    h, w = SIZE
    quadrants = {"top left": (h // 4, w // 4), "top right": (h // 4, 3 * w // 4),
                 "bottom left": (3 * h // 4, w // 4), "bottom right": (3 * h // 4, 3 * w // 4)}
    expected = {"top left": BLUE, "top right": WHITE, "bottom left": RED, "bottom right": GREEN}
    assert {name: tuple(albedo[p]) for name, p in quadrants.items()} == expected


# -- several DomeLights ---------------------------------------------------------------------------


def dome_scene(tmp_path: Path, domes: list[tuple[str, str | None]]):
    """A stage with DomeLights (path, texture file or None) defined in that order; sky.exr exists."""
    write_image(tmp_path / "sky.exr", np.full((4, 8, 3), 2.0, np.float32), "float")
    stage, path = new_stage(tmp_path)
    for prim_path, file in domes:
        dome = UsdLux.DomeLight.Define(stage, prim_path)
        if file is not None:
            dome.CreateTextureFileAttr(file)
    stage.GetRootLayer().Save()
    return stage, path


def environments(world: World) -> list[str]:
    return [world.path_of(e) for e, _ in world.get_component(Environment)]


def test_of_several_dome_lights_the_first_in_composition_order_is_the_environment(tmp_path, world):
    """/Z is defined before /A: namespace order, not the alphabet, decides; /A's sky is not decoded."""
    (tmp_path / "other.exr").write_bytes(b"never read")
    _, path = dome_scene(tmp_path, [("/Z", "./sky.exr"), ("/A", "./other.exr"), ("/B", None)])

    loaded = load_scene(path, world)

    assert environments(world) == ["/Z"]
    assert world.component(world.entity("/Z"), Environment).texture == str(tmp_path.resolve() / "sky.exr")
    assert str(tmp_path.resolve() / "other.exr") not in world.textures
    assert [p.message for p in loaded.problems] == [
        "/Z: the stage has 3 DomeLights and one environment is drawn: this one, the first in composition order; "
        "not used: /A, /B"
    ]
    assert [(p, why) for p, why in loaded.skipped if why == UNUSED_DOME] == [("/A", UNUSED_DOME), ("/B", UNUSED_DOME)]
    report = build_report(world, loaded)
    assert report.environments == [
        "/Z (textured, intensity 1)", "/A (not used: one DomeLight is drawn)", "/B (not used: one DomeLight is drawn)"
    ]
    assert "several DomeLights" in report.unsupported


def test_a_dome_whose_texture_does_not_decode_gives_way_to_the_next(tmp_path, world):
    (tmp_path / "junk.exr").write_bytes(b"not an exr")
    _, path = dome_scene(tmp_path, [("/Broken", "./junk.exr"), ("/Gone", "./gone.hdr"), ("/Good", "./sky.exr"),
                                    ("/Later", None)])

    loaded = load_scene(path, world)

    assert environments(world) == ["/Good"]
    assert len([m for m in loaded.errors if "junk.exr" in m]) == 1
    assert len([m for m in loaded.warnings if "gone.hdr" in m]) == 1
    several = problems_about(loaded, "DomeLights")
    assert several == ["/Good: the stage has 4 DomeLights and one environment is drawn: this one, the first in "
                       "composition order that decodes (/Broken, /Gone did not); not used: /Broken, /Gone, /Later"]


def test_when_no_dome_decodes_the_first_is_used(tmp_path, world):
    _, path = dome_scene(tmp_path, [("/First", "./a.exr"), ("/Second", "./b.exr")])

    loaded = load_scene(path, world)

    assert environments(world) == ["/First"]
    assert problems_about(loaded, "DomeLights") == [
        "/First: the stage has 2 DomeLights and one environment is drawn: this one, the first in composition "
        "order (none of them decodes); not used: /Second"
    ]


def test_a_reload_of_any_dome_keeps_the_same_environment(tmp_path, world):
    """A reload converts only the prims that changed, with a fresh Converter; the choice is made from
    the whole stage (and a checker left by the load still counts as not decoded), so it holds."""
    stage, path = dome_scene(tmp_path, [("/Gone", "./gone.exr"), ("/Sky", "./sky.exr"), ("/Other", None)])
    for dome, intensity in (("/Gone", 0.5), ("/Sky", 1.5), ("/Other", 2.5)):
        stage.GetPrimAtPath(dome).GetAttribute("inputs:intensity").Set(intensity)
    stage.GetRootLayer().Save()
    del stage
    loaded = load_scene(path, world)
    reloader = SceneReloader(world, loaded)

    for old, new in (("0.5", "0.75"), ("2.5", "5"), ("1.5", "3")):
        path.write_text(path.read_text().replace(old, new))
        result = reloader.reload({path.resolve()})
        assert result.error is None and environments(world) == ["/Sky"], (old, environments(world))

    assert result.updated == ["/Sky"]
    environment = world.component(world.entity("/Sky"), Environment)
    assert environment.intensity == 3.0 and environment.texture == str(tmp_path.resolve() / "sky.exr")
