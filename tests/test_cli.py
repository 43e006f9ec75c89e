"""`speculum render` and `speculum check` end to end, on USD files written here with usd-core."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from PIL import Image
from pxr import Gf, Sdf, Usd, UsdGeom, UsdLux, UsdShade

from engine.cli import main


def write_scene(path: Path, *, color: tuple[float, float, float] = (0.8, 0.1, 0.1)) -> Path:
    """A unit cube in front of a camera (the cube in the upper half of the frame), a distant light."""
    stage = Usd.Stage.CreateNew(str(path))
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y)
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)
    UsdGeom.Xform.Define(stage, "/World")
    cube = UsdGeom.Mesh.Define(stage, "/World/Cube")
    cube.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)  # a polygonal cube (USD's default is catmullClark)
    pts = [(x, y, z) for x in (-0.5, 0.5) for y in (-0.5, 0.5) for z in (-0.5, 0.5)]
    cube.CreatePointsAttr(pts)
    faces = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    cube.CreateFaceVertexCountsAttr([4] * 6)
    cube.CreateFaceVertexIndicesAttr([i for f in faces for i in f])
    normals = [(-1, 0, 0), (1, 0, 0), (0, -1, 0), (0, 1, 0), (0, 0, -1), (0, 0, 1)]  # one per face
    UsdGeom.PrimvarsAPI(cube).CreatePrimvar("normals", Sdf.ValueTypeNames.Normal3fArray,
                                            UsdGeom.Tokens.uniform).Set(normals)
    UsdGeom.XformCommonAPI(cube).SetTranslate(Gf.Vec3d(0, 0.9, 0))
    material = UsdShade.Material.Define(stage, "/World/Looks/Red")
    shader = UsdShade.Shader.Define(stage, "/World/Looks/Red/Surface")
    shader.CreateIdAttr("UsdPreviewSurface")
    shader.CreateInput("diffuseColor", Sdf.ValueTypeNames.Color3f).Set(Gf.Vec3f(*color))
    shader.CreateInput("roughness", Sdf.ValueTypeNames.Float).Set(0.6)
    material.CreateSurfaceOutput().ConnectToSource(shader.ConnectableAPI(), "surface")
    UsdShade.MaterialBindingAPI.Apply(cube.GetPrim()).Bind(material)
    camera = UsdGeom.Camera.Define(stage, "/World/Camera")
    camera.CreateFocalLengthAttr(35.0)
    UsdGeom.XformCommonAPI(camera).SetTranslate(Gf.Vec3d(0, 0, 5))
    light = UsdLux.DistantLight.Define(stage, "/World/Sun")
    light.CreateIntensityAttr(3.0)
    UsdGeom.XformCommonAPI(light).SetRotate(Gf.Vec3f(-45, 30, 0))
    stage.GetRootLayer().Save()
    return path


def test_png_shows_the_lit_mesh_where_the_camera_sees_it(tmp_path: Path) -> None:
    scene = write_scene(tmp_path / "cube.usda")
    out = tmp_path / "out.png"
    assert main(["render", str(scene), "-o", str(out), "--size", "96x64"]) == 0
    image = np.asarray(Image.open(out).convert("RGB")).astype(int)
    assert image.shape == (64, 96, 3)
    top_center = image[16, 48]  # the cube sits above the camera's axis
    bottom_center = image[56, 48]  # sky below it
    assert top_center[0] > top_center[1] + 40 and top_center[0] > top_center[2] + 40  # red, lit
    assert abs(int(bottom_center[0]) - int(top_center[0])) > 20 or bottom_center[2] > bottom_center[0]


def test_npy_and_exr_hold_the_same_linear_frame_row_0_at_top(tmp_path: Path) -> None:
    scene = write_scene(tmp_path / "cube.usda")
    assert main(["render", str(scene), "-o", str(tmp_path / "a.npy"), "--size", "64x48"]) == 0
    assert main(["render", str(scene), "-o", str(tmp_path / "a.exr"), "--size", "64x48"]) == 0
    hdr = np.load(tmp_path / "a.npy")
    assert hdr.shape == (48, 64, 3) and hdr.dtype == np.float32
    assert np.isfinite(hdr).all()
    # The cube (red) is in the top half; the bottom half is sky.
    assert hdr[12, 32, 0] > 2 * hdr[12, 32, 2]
    assert hdr[44, 32, 2] > hdr[44, 32, 0]
    from engine.imageio import read_exr

    np.testing.assert_allclose(read_exr(tmp_path / "a.exr"), hdr, rtol=0, atol=0)


def test_exposure_changes_png_but_not_linear_output(tmp_path: Path) -> None:
    scene = write_scene(tmp_path / "cube.usda")
    for ev, name in ((0, "a"), (2, "b")):
        # Bloom off: its firefly weights follow the exposure (tests/test_render_cli.py).
        assert main(["render", str(scene), "-o", str(tmp_path / f"{name}.npy"), "--size", "32x24",
                     "--set", f"tonemap.exposure={ev}", "--set", "bloom.enabled=false"]) == 0
        assert main(["render", str(scene), "-o", str(tmp_path / f"{name}.png"), "--size", "32x24",
                     "--set", f"tonemap.exposure={ev}"]) == 0
    np.testing.assert_array_equal(np.load(tmp_path / "a.npy"), np.load(tmp_path / "b.npy"))
    a = np.asarray(Image.open(tmp_path / "a.png")).astype(int)
    b = np.asarray(Image.open(tmp_path / "b.png")).astype(int)
    assert b.mean() > a.mean() + 10


def test_set_ambient_zero_leaves_unlit_sky_black(tmp_path: Path) -> None:
    scene = write_scene(tmp_path / "cube.usda")
    out = tmp_path / "dark.npy"
    assert main(["render", str(scene), "-o", str(out), "--size", "32x24", "--set", "lighting.ambient=0"]) == 0
    hdr = np.load(out)
    assert hdr[22, 16].max() == 0.0  # sky with no ambient
    assert hdr[6, 16].max() > 0.0  # the sun still lights the cube


def test_view_albedo_returns_the_material_colour(tmp_path: Path) -> None:
    scene = write_scene(tmp_path / "cube.usda", color=(0.25, 0.5, 0.75))
    out = tmp_path / "albedo.npy"
    assert main(["render", str(scene), "-o", str(out), "--size", "32x24", "--view", "albedo"]) == 0
    np.testing.assert_allclose(np.load(out)[6, 16], (0.25, 0.5, 0.75), atol=1 / 255)


def test_unknown_setting_lists_the_valid_ones(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    scene = write_scene(tmp_path / "cube.usda")
    assert main(["render", str(scene), "-o", str(tmp_path / "x.png"), "--set", "lighting.ambiant=0"]) == 2
    err = capsys.readouterr().err
    assert "lighting.ambiant" in err and "lighting.ambient" in err and "tonemap.exposure" in err
    assert not (tmp_path / "x.png").exists()


def test_bad_inputs_are_one_clear_message(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    missing = tmp_path / "nope.usda"
    assert main(["render", str(missing), "-o", str(tmp_path / "x.png")]) == 2
    assert str(missing) in capsys.readouterr().err
    broken = tmp_path / "broken.usda"
    broken.write_text('#usda 1.0\n\ndef Xform "A"\n{\n    double3 xformOp:translate = (1, 2\n}\n')
    assert main(["render", str(broken), "-o", str(tmp_path / "x.png")]) == 2
    err = capsys.readouterr().err
    assert str(broken) in err and "line" in err.lower()
    scene = write_scene(tmp_path / "cube.usda")
    assert main(["render", str(scene), "-o", str(tmp_path / "x.png"), "--view", "sparkles"]) == 2
    assert "albedo" in capsys.readouterr().err
    assert main(["render", str(scene), "-o", str(tmp_path / "x.tiff")]) == 2
    assert main(["render", str(scene), "-o", str(tmp_path / "x.png"), "--camera", "/World/Nope"]) == 2
    assert "/World/Nope" in capsys.readouterr().err


def edited_shaders(folder: Path) -> Path:
    """A copy of the shipped shaders whose lighting pass writes radiance 7 everywhere."""
    from engine.resources import shaders_dir

    shutil.copytree(shaders_dir(), folder, ignore=shutil.ignore_patterns("__pycache__", "*.py"))
    lighting = folder / "lighting" / "lighting.comp"
    marker = "imageStore(u_hdr, pixel"
    text = lighting.read_text()
    assert marker in text
    lighting.write_text(text.replace(marker, "color = vec3(7.0);\n    " + marker, 1))
    return folder


def test_shaders_option_compiles_another_folder(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    scene = write_scene(tmp_path / "cube.usda")
    shaders = edited_shaders(tmp_path / "my-shaders")
    out = tmp_path / "out.npy"
    # Bloom off: the lighting pass's output as it wrote it.
    assert main(["render", str(scene), "-o", str(out), "--size", "48x32", "--shaders", str(shaders),
                 "--set", "bloom.enabled=false"]) == 0
    hdr = np.load(out)
    lit = hdr[8, 24]  # the cube: the lighting pass's pixels (the sky pass draws over the rest)
    assert np.allclose(lit, 7.0), lit
    assert main(["render", str(scene), "-o", str(out), "--size", "48x32"]) == 0
    assert not np.allclose(np.load(out)[8, 24], 7.0)  # the shipped shaders are untouched
    missing = tmp_path / "no-such-folder"
    assert main(["render", str(scene), "-o", str(out), "--shaders", str(missing)]) == 2
    assert str(missing) in capsys.readouterr().err


def test_check_reports_the_scene(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    scene = write_scene(tmp_path / "cube.usda")
    assert main(["check", str(scene)]) == 0
    out = capsys.readouterr().out
    assert "meshes: 1" in out and "/World/Camera" in out and "lights: 1 (1 distant)" in out


def test_console_script_renders_the_demo_scene(tmp_path: Path) -> None:
    exe = shutil.which("speculum", path=str(Path(sys.executable).parent))
    assert exe is not None, "the speculum console script is not installed next to this Python"
    out = tmp_path / "demo.png"
    subprocess.run([exe, "render", "-o", str(out), "--size", "80x45"], check=True, capture_output=True, timeout=300)
    image = np.asarray(Image.open(out).convert("RGB"))
    assert image.shape == (45, 80, 3)
    assert image.std() > 10  # not a flat clear colour: something was drawn and lit
