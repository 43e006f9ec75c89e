"""The player's inspector (engine/inspector/): edits as USD overrides (CPU), and the overlay in a
real glfw window under Xvfb -- opened with Tab, an entity selected by clicking on it, a value
changed and seen in the frame, the overrides saved with the panel's button, the scene reopened
with the value."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from pxr import Gf, Sdf, Usd, UsdGeom, UsdShade
from test_cli import write_scene

from engine.components import Transform
from engine.components.effects import SSR
from engine.components.render import MeshRenderer
from engine.inspector.overrides import Overrides, OverridesError, overrides_path
from engine.scene.reconcile import SceneReloader
from engine.session import open_scene
from engine.settings import SettingError

XVFB_RUN = shutil.which("xvfb-run")


def two_cubes(path: Path) -> Path:
    """tests/test_cli.py's scene (a red cube above the camera's axis) with a blue cube below it."""
    write_scene(path)
    stage = Usd.Stage.Open(str(path))
    other = stage.DefinePrim("/World/Other", "Mesh")
    other.GetReferences().AddInternalReference("/World/Cube")
    UsdGeom.XformCommonAPI(other).SetTranslate(Gf.Vec3d(0, -0.9, 0))
    material = UsdShade.Material.Define(stage, "/World/Looks/Blue")
    shader = UsdShade.Shader.Define(stage, "/World/Looks/Blue/Surface")
    shader.CreateIdAttr("UsdPreviewSurface")
    shader.CreateInput("diffuseColor", Sdf.ValueTypeNames.Color3f).Set(Gf.Vec3f(0.1, 0.1, 0.8))
    material.CreateSurfaceOutput().ConnectToSource(shader.ConnectableAPI(), "surface")
    UsdShade.MaterialBindingAPI.Apply(other).Bind(material)
    stage.GetRootLayer().Save()
    return path


def opened(scene: Path) -> tuple[object, Overrides]:
    world, loaded = open_scene(scene)
    return world, Overrides(loaded, SceneReloader(world, loaded), loaded.catalog)


# -- CPU: edits, undo, save, reopen -------------------------------------------------------------


def test_edits_reach_the_world_and_undo_puts_them_back(tmp_path: Path) -> None:
    world, overrides = opened(two_cubes(tmp_path / "scene.usda"))
    cube = world.entity("/World/Cube")  # type: ignore[attr-defined]
    key = world.component(cube, MeshRenderer).material  # type: ignore[attr-defined]
    material = world.materials[key]  # type: ignore[attr-defined]
    overrides.set_input("/World/Looks/Red/Surface", "inputs:diffuseColor", (0.1, 0.8, 0.1))
    assert world.materials[key] is material  # type: ignore[attr-defined]  # updated in place
    assert material.diffuse_color == pytest.approx((0.1, 0.8, 0.1))
    overrides.set_transform("/World/Cube", (1.0, 2.0, 3.0), (1.0, 0.0, 0.0, 0.0), (1.0, 1.0, 2.0))
    transform = world.component(cube, Transform)  # type: ignore[attr-defined]
    assert tuple(transform.translation) == pytest.approx((1, 2, 3)) and tuple(transform.scale) == (1, 1, 2)
    # The scene's own layer is untouched: the edits are in the session layer.
    root = Sdf.Layer.FindOrOpen(str(tmp_path / "scene.usda"))
    assert root.GetAttributeAtPath("/World/Looks/Red/Surface.inputs:diffuseColor").default == Gf.Vec3f(0.8, 0.1, 0.1)
    assert overrides.undo() == "/World/Cube transform"
    assert tuple(world.component(cube, Transform).translation) == pytest.approx((0, 0.9, 0))  # type: ignore
    assert overrides.undo() is not None
    assert material.diffuse_color == pytest.approx((0.8, 0.1, 0.1))
    assert overrides.undo() is None and overrides.edits() == []


def test_a_hot_reload_of_the_scene_keeps_the_edits(tmp_path: Path) -> None:
    from player_helpers import AFTER, BEFORE

    scene = two_cubes(tmp_path / "scene.usda")
    world, overrides = opened(scene)
    overrides.set_input("/World/Looks/Red/Surface", "inputs:diffuseColor", (0.1, 0.8, 0.1))
    overrides.set_visible("/World/Other", False)
    scene.write_text(scene.read_text().replace(BEFORE, AFTER))  # the cube moved in another tool
    result = overrides.reloader.reload({scene})
    assert result.error is None and "/World/Cube" in result.updated
    cube = world.entity("/World/Cube")  # type: ignore[attr-defined]
    assert world.component(cube, Transform).translation.y == pytest.approx(0.5)  # type: ignore[attr-defined]
    assert world.materials["/World/Looks/Red"].diffuse_color == pytest.approx((0.1, 0.8, 0.1))  # type: ignore
    other = world.component(world.entity("/World/Other"), MeshRenderer)  # type: ignore[attr-defined]
    assert other.visible is False
    assert len(overrides.history) == 2  # and they can still be undone
    overrides.undo()
    assert other.visible is True


def test_a_drag_is_one_undo_step(tmp_path: Path) -> None:
    world, overrides = opened(two_cubes(tmp_path / "scene.usda"))
    for i, value in enumerate((0.5, 0.4, 0.3)):
        overrides.set_input("/World/Looks/Red/Surface", "inputs:roughness", value, coalesce=i > 0)
    assert len(overrides.history) == 1
    overrides.undo()
    assert world.materials["/World/Looks/Red"].roughness == pytest.approx(0.6)  # type: ignore[attr-defined]


def test_a_setting_out_of_its_range_is_refused_with_the_rule(tmp_path: Path) -> None:
    world, overrides = opened(two_cubes(tmp_path / "scene.usda"))
    camera = world.active_camera  # type: ignore[attr-defined]
    ssr = world.component(camera, SSR)  # type: ignore[attr-defined]
    with pytest.raises(SettingError, match=r"SSR.max_distance must be in \(0, .*\] \(m\); got -5"):
        overrides.set_setting("/World/Camera", ssr, "max_distance", -5.0)
    assert overrides.edits() == [] and overrides.history == []
    with pytest.raises(SettingError, match="one of"):
        overrides.set_setting("/World/Camera", ssr, "mode", "sideways")
    overrides.set_setting("/World/Camera", ssr, "enabled", False)
    assert world.component(camera, SSR) is ssr and ssr.enabled is False  # type: ignore[attr-defined]


def test_saved_overrides_are_a_layer_the_next_open_sublayers(tmp_path: Path) -> None:
    scene = two_cubes(tmp_path / "scene.usda")
    world, overrides = opened(scene)
    ssr = world.component(world.active_camera, SSR)  # type: ignore[attr-defined]
    overrides.set_setting("/World/Camera", ssr, "max_distance", 12.5)
    overrides.set_visible("/World/Other", False)
    saved = overrides.save()
    assert saved == overrides_path(scene) == tmp_path / "scene.overrides.usda"
    layer = Sdf.Layer.OpenAsAnonymous(str(saved))  # what any USD tool reads
    assert layer.GetAttributeAtPath("/World/Camera.engine:ssr:max_distance").default == pytest.approx(12.5)
    assert layer.GetAttributeAtPath("/World/Other.visibility").default == "invisible"
    assert layer.GetPrimAtPath("/World/Other").specifier == Sdf.SpecifierOver
    again, loaded = open_scene(scene)
    assert again.component(again.active_camera, SSR).max_distance == pytest.approx(12.5)
    assert again.component(again.entity("/World/Other"), MeshRenderer).visible is False  # type: ignore[arg-type]
    assert saved in loaded.layers  # watched by hot reload like the scene's own layers
    from engine.cli import main

    assert main(["check", str(scene)]) == 0


def test_undo_after_a_save_goes_back_past_the_saved_value(tmp_path: Path) -> None:
    scene = two_cubes(tmp_path / "scene.usda")
    _world, first = opened(scene)
    first.set_input("/World/Looks/Red/Surface", "inputs:roughness", 0.3)
    first.save()
    world, overrides = opened(scene)  # the saved file is sublayered now
    material = world.materials["/World/Looks/Red"]  # type: ignore[attr-defined]
    assert material.roughness == pytest.approx(0.3)
    overrides.set_input("/World/Looks/Red/Surface", "inputs:roughness", 0.9)
    overrides.save()  # the sublayered file now says 0.9 too
    overrides.undo()
    assert material.roughness == pytest.approx(0.3)


def test_a_save_that_cannot_be_written_names_the_file(tmp_path: Path) -> None:
    scene = two_cubes(tmp_path / "scene.usda")
    _world, overrides = opened(scene)
    overrides.set_visible("/World/Other", False)
    overrides_path(scene).mkdir()  # a folder where the file should go
    with pytest.raises(OverridesError, match="scene.overrides.usda"):
        overrides.save()


def test_a_broken_overrides_file_is_a_warning_and_the_scene_opens(tmp_path: Path) -> None:
    scene = two_cubes(tmp_path / "scene.usda")
    overrides_path(scene).write_text("#usda 1.0\nover \"World\" {\n  float x = \n")
    world, loaded = open_scene(scene)
    assert world.entity("/World/Cube") is not None
    assert any("scene.overrides.usda" in w and "without its saved overrides" in w for w in loaded.warnings)


# -- the overlay headless: every panel and widget ------------------------------------------------


def test_every_panel_builds_and_a_setting_widget_refuses_with_the_rule(tmp_path: Path) -> None:
    from engine.input import Input
    from engine.player import HeadlessWindow, Player, PlayOptions

    scene = two_cubes(tmp_path / "scene.usda")
    stage = Usd.Stage.Open(str(scene))
    stage.GetPrimAtPath("/World/Cube").CreateAttribute("engine:scripts", Sdf.ValueTypeNames.StringArray).Set(
        ["Rotator"])
    stage.GetRootLayer().Save()
    options = PlayOptions(scene=scene, size=(640, 400), continuous=True, watch=False, inspector=True)
    player = Player(options, window=HeadlessWindow(options.size, Input()))
    try:
        inspector = player.inspector
        overlay = inspector.overlay
        overlay.open = dict.fromkeys(overlay.open, True)
        overlay.expand = True
        player.turn()
        assert inspector.click(320, 90) == "/World/Cube"
        for _ in range(2):
            player.turn()  # the Entity panel with the cube's transform, material and script; every effect
        assert "search" in overlay.rects and "visible:/World/Cube" in overlay.rects
        camera = player.app.world.active_camera
        ssr = player.app.world.component(camera, SSR)
        assert inspector.set_setting("/World/Camera", ssr, "max_distance", -1.0) is False
        assert overlay.status_error and "SSR.max_distance must be in (0" in overlay.status
        assert inspector.set_setting("/World/Camera", ssr, "max_distance", 7.0) is True
        assert ssr.max_distance == pytest.approx(7.0) and inspector.overrides.unsaved == 1
        player.turn()
        assert inspector.undo() == "ssr.max_distance = 7.0"
    finally:
        player.close()


# -- the overlay in a real window -----------------------------------------------------------------

# Runs a Player on the scene under Xvfb, driving it with real X input (tests/xtest.py), and prints
# what it saw as JSON.
DRIVER = r"""
import json, sys, time
from pathlib import Path
sys.path.insert(0, sys.argv[2])
import numpy as np
from pxr import Sdf
from engine.player import Player, PlayOptions
from xtest import XTest, window_origin

scene = Path(sys.argv[1])
out = {}

def turn_until(player, condition, timeout=10.0):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        player.turn()
        if condition():
            return True
    return False

def pixel_of(player, point):
    frame = player.app.render.last_frame
    clip = frame.view_projection @ np.array([*point, 1.0])
    w, h = player.renderer.size
    return (clip[0] / clip[3] + 1) / 2 * w, (1 - clip[1] / clip[3]) / 2 * h

x = XTest()
player = Player(PlayOptions(scene=scene, size=(320, 240), vsync=False, continuous=True))
try:
    for _ in range(2):
        player.turn()
    ox, oy = window_origin(player.window.handle)
    cube, other = pixel_of(player, (0, 0.9, 0)), pixel_of(player, (0, -0.9, 0))
    x.move(ox + 160, oy + 120)
    x.key("tab")
    out["opened"] = turn_until(player, lambda: player.inspector is not None and player.inspector.visible)
    inspector = player.inspector
    picks = []
    for target in (cube, other, (cube[0], 0.5 * (cube[1] + other[1])), cube):
        x.click(ox + target[0], oy + target[1])
        before = inspector.selected
        turn_until(player, lambda: inspector.selected != before, timeout=3.0)
        picks.append(inspector.selected)
    out["picks"] = picks
    for _ in range(2):
        player.turn()
    composite, ldr = inspector.read_composite(), player.renderer.read_ldr()
    mask = inspector.picker.mask_pixels()
    out["mask_pixels"] = int(mask.sum())
    edge = np.zeros_like(mask)
    edge[1:-1, 1:-1] = ~mask[1:-1, 1:-1] & (mask[:-2, 1:-1] | mask[2:, 1:-1] | mask[1:-1, :-2] | mask[1:-1, 2:])
    r, g, b = (composite[..., i].astype(int) for i in range(3))
    orange = (r > 200) & (g > 100) & (g < 180) & (b < 80)
    edge[:24] = False  # the menu bar, and the panels at the sides (engine/inspector/overlay.py's layout)
    edge[:, :100] = edge[:, 215:] = False
    out["edge_orange"] = float(orange[edge].mean())
    out["orange_elsewhere_in_ldr"] = int(((ldr[..., 0] > 200) & (ldr[..., 2] < 80) & (ldr[..., 1] > 100)).sum())
    out["menu_bar_in_ldr"] = bool(np.abs(ldr[:10].astype(int) - composite[:10].astype(int)).max() > 30)
    cx, cy = int(cube[0]), int(cube[1])
    out["cube_before"] = ldr[cy, cx].tolist()
    inspector.edit(lambda: inspector.overrides.set_input("/World/Looks/Red/Surface", "inputs:diffuseColor",
                                                         (0.1, 0.8, 0.1)), "diffuseColor")
    turn_until(player, lambda: False, timeout=0.0)
    for _ in range(2):
        player.turn()
    out["cube_after"] = player.renderer.read_ldr()[cy, cx].tolist()
    ox2, oy2 = int(other[0]), int(other[1])
    out["other_before"] = player.renderer.read_ldr()[oy2, ox2].tolist()
    # Find the blue cube in the Scene panel's search and hide it with its box.
    rect = inspector.overlay.rects["search"]
    x.click(ox + 0.5 * (rect[0] + rect[2]), oy + 0.5 * (rect[1] + rect[3]))
    x.type("other")
    turn_until(player, lambda: inspector.overlay.search == "other", timeout=3.0)
    out["searched"] = inspector.overlay.search
    x.key("tab")  # typing in the search field: Tab stays ImGui's, the overlay stays
    for _ in range(2):
        player.turn()
    out["kept_tab"] = inspector.visible
    rect = inspector.overlay.rects.get("visible:/World/Other")
    out["visible_box"] = rect is not None
    if rect is not None:
        x.click(ox + 0.5 * (rect[0] + rect[2]), oy + 0.5 * (rect[1] + rect[3]))
        turn_until(player, lambda: not inspector.is_visible("/World/Other"), timeout=3.0)
    out["other_hidden"] = not inspector.is_visible("/World/Other")
    for _ in range(2):
        player.turn()
    out["other_pixel"] = player.renderer.read_ldr()[oy2, ox2].tolist()
    rect = inspector.overlay.rects["save"]
    x.click(ox + 0.5 * (rect[0] + rect[2]), oy + 0.5 * (rect[1] + rect[3]))
    saved = scene.with_name(scene.stem + ".overrides.usda")
    out["saved"] = turn_until(player, lambda: saved.exists(), timeout=5.0)
    # Ctrl+Z takes back the last edit (the hidden cube shows again), but not what was saved.
    x.move(ox + 160, oy + 120)
    x.key("z", hold="control")
    turn_until(player, lambda: inspector.is_visible("/World/Other"), timeout=3.0)
    out["undone"] = inspector.is_visible("/World/Other")
finally:
    player.close()

player = Player(PlayOptions(scene=scene, size=(320, 240), vsync=False, continuous=True))
try:
    for _ in range(3):
        player.turn()
    out["reopened_cube"] = player.renderer.read_ldr()[cy, cx].tolist()
    out["reopened_other_hidden"] = not player.app.world.component(
        player.app.world.entity("/World/Other"), __import__("engine.components.render", fromlist=["x"]).MeshRenderer
    ).visible
finally:
    player.close()
x.close()
print(json.dumps(out))
"""


@pytest.mark.skipif(XVFB_RUN is None, reason="xvfb-run is not installed (tools/setup.sh installs xvfb)")
def test_overlay_select_by_click_edit_save_reopen(tmp_path: Path) -> None:
    import xtest

    if not xtest.available():
        pytest.skip("libXtst is not installed (X input for the test)")
    scene = two_cubes(tmp_path / "scene.usda")
    assert XVFB_RUN is not None
    result = subprocess.run(
        [XVFB_RUN, "-a", "-s", "-screen 0 640x480x24", sys.executable, "-c", DRIVER, str(scene),
         str(Path(__file__).parent)], capture_output=True, text=True, timeout=240)
    assert result.returncode == 0, result.stderr
    out = json.loads(result.stdout.strip().splitlines()[-1])
    print(out)
    assert out["opened"], out
    # The click selects what is under the cursor, and not the other cube; the background, nothing.
    assert out["picks"] == ["/World/Cube", "/World/Other", None, "/World/Cube"], out
    # The selection is outlined on screen: its silhouette's border is orange in the presented frame...
    assert out["mask_pixels"] > 100 and out["edge_orange"] > 0.9, out
    # ...and neither the outline nor the panels are in the renderer's output (what screenshots take).
    assert out["orange_elsewhere_in_ldr"] == 0 and out["menu_bar_in_ldr"], out
    before, after = out["cube_before"], out["cube_after"]
    assert before[0] > before[1] + 40 and after[1] > after[0] + 40, out  # red, then green
    assert out["searched"] == "other" and out["kept_tab"], out
    assert out["visible_box"] and out["other_hidden"], out
    blue, gone = out["other_before"], out["other_pixel"]
    assert blue[2] > blue[0] + 40 and max(abs(a - b) for a, b in zip(blue, gone, strict=True)) > 40, out  # hidden
    assert out["saved"] and out["undone"], out
    saved = Sdf.Layer.OpenAsAnonymous(str(tmp_path / "scene.overrides.usda"))
    assert saved.GetAttributeAtPath("/World/Looks/Red/Surface.inputs:diffuseColor").default == \
        pytest.approx(Gf.Vec3f(0.1, 0.8, 0.1), abs=1e-6)
    reopened = out["reopened_cube"]
    assert reopened[1] > reopened[0] + 40, out  # green: the saved value, sublayered on open
    assert out["reopened_other_hidden"], out  # saved before the undo
