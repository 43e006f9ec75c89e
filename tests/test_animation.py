"""USD time: the timeline, the AnimationSystem sampling only what is time-varying, `render --time`,
`--frames` with `--fps`, the player's play head keys, scripts and the play head, hot reload."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pytest
from pxr import Gf, Sdf, Usd, UsdGeom, UsdLux, UsdShade

from engine.app import App
from engine.cli import main
from engine.components.render import Camera, DirectionalLight, MeshRenderer, PointInstances
from engine.components.transform import Transform
from engine.input import Input
from engine.scene.animation import Animator, stage_range
from engine.scene.load import load_scene
from engine.scene.reconcile import SceneReloader
from engine.scripts import Script, attach
from engine.session import start_animation
from engine.timeline import Timeline
from engine.world import World


def write_animated(path: Path, *, range_: bool = True) -> Path:
    """A cube sliding from x=-2 (time 0) to x=2 (time 48), a camera zooming, a sun brightening, a
    material turning from red to blue, a floor whose points shrink, a ball hidden from 24 to 36, a
    point instancer whose two instances move."""
    stage = Usd.Stage.CreateNew(str(path))
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y)
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)
    if range_:
        stage.SetStartTimeCode(0)
        stage.SetEndTimeCode(48)
    stage.SetTimeCodesPerSecond(24)
    UsdGeom.Xform.Define(stage, "/World")
    camera = UsdGeom.Camera.Define(stage, "/World/Camera")
    UsdGeom.XformCommonAPI(camera).SetTranslate(Gf.Vec3d(0, 1, 6))
    focal = camera.CreateFocalLengthAttr()
    focal.Set(25.0, 0)
    focal.Set(35.0, 48)
    sun = UsdLux.DistantLight.Define(stage, "/World/Sun")
    UsdGeom.XformCommonAPI(sun).SetRotate(Gf.Vec3f(-45, 30, 0))
    intensity = sun.CreateIntensityAttr()
    intensity.Set(1.0, 0)
    intensity.Set(3.0, 48)
    cube = UsdGeom.Cube.Define(stage, "/World/Box")
    cube.CreateSizeAttr(1.0)
    translate = cube.AddTranslateOp()
    translate.Set(Gf.Vec3d(-2, 0.5, 0), 0)
    translate.Set(Gf.Vec3d(2, 0.5, 0), 48)
    material = UsdShade.Material.Define(stage, "/World/Looks/Paint")
    shader = UsdShade.Shader.Define(stage, "/World/Looks/Paint/Surface")
    shader.CreateIdAttr("UsdPreviewSurface")
    color = shader.CreateInput("diffuseColor", Sdf.ValueTypeNames.Color3f)
    color.Set(Gf.Vec3f(1, 0, 0), 0)
    color.Set(Gf.Vec3f(0, 0, 1), 48)
    material.CreateSurfaceOutput().ConnectToSource(shader.ConnectableAPI(), "surface")
    UsdShade.MaterialBindingAPI.Apply(cube.GetPrim()).Bind(material)
    ball = UsdGeom.Sphere.Define(stage, "/World/Ball")
    ball.CreateRadiusAttr(0.4)
    ball.AddTranslateOp().Set(Gf.Vec3d(0, 1.8, 0))
    visibility = ball.CreateVisibilityAttr()
    visibility.Set(UsdGeom.Tokens.inherited, 0)
    visibility.Set(UsdGeom.Tokens.invisible, 24)
    visibility.Set(UsdGeom.Tokens.inherited, 36)
    floor = UsdGeom.Mesh.Define(stage, "/World/Floor")
    floor.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
    floor.CreateFaceVertexCountsAttr([4])
    floor.CreateFaceVertexIndicesAttr([0, 1, 2, 3])
    points = floor.CreatePointsAttr()
    points.Set([(-4, 0, -4), (-4, 0, 4), (4, 0, 4), (4, 0, -4)], 0)
    points.Set([(-2, 0, -2), (-2, 0, 2), (2, 0, 2), (2, 0, -2)], 48)
    instancer = UsdGeom.PointInstancer.Define(stage, "/World/Pins")
    UsdGeom.Cube.Define(stage, "/World/Pins/Proto/Pin").CreateSizeAttr(0.2)
    instancer.CreatePrototypesRel().SetTargets([Sdf.Path("/World/Pins/Proto")])
    instancer.CreateProtoIndicesAttr([0, 0])
    positions = instancer.CreatePositionsAttr()
    positions.Set([(0, 0, 2), (1, 0, 2)], 0)
    positions.Set([(0, 2, 2), (1, 2, 2)], 48)
    stage.GetRootLayer().Save()
    return path


@pytest.fixture
def animated(tmp_path: Path) -> Path:
    return write_animated(tmp_path / "anim.usda")


def _opened(path: Path, at: float | None = None, loop: bool = False) -> tuple[World, App]:
    from engine.session import apply_camera_overrides

    world = World("anim")
    loaded = load_scene(path, world)
    apply_camera_overrides(world, ["ssr.enabled=false"])
    animator = start_animation(world, loaded, at, loop=loop)
    return world, App(world, animator=animator)


def _translation(world: World, path: str) -> np.ndarray:
    return np.asarray(world.component(world.entity(path), Transform).translation)


# -- the timeline -------------------------------------------------------------------------------


def test_timeline_advances_at_the_rate_loops_and_steps() -> None:
    timeline = Timeline(start=10, end=20, rate=24, time=10, loop=True)
    timeline.seek(10)
    timeline.advance(0.5)
    assert timeline.time == 10.0  # the frame after a seek shows the time sought
    timeline.advance(0.5)
    assert timeline.time == pytest.approx(22.0 - 11.0)  # 12 codes on from 10 is 22: past 20 + 1, wrapped
    timeline.seek(20.5)
    assert timeline.time == 20.5  # the last code shows for a whole code before the wrap
    timeline.step(1)
    assert timeline.time == 10.0  # 21 wraps to the start
    timeline.step(-1)
    assert timeline.time == 20.0
    timeline.advance(0.0)  # (the hold after the step)
    timeline.playing = False
    timeline.advance(1.0)
    assert timeline.time == 20.0
    still = Timeline(start=0, end=10, rate=24, time=0)
    still.advance(1.0)
    assert still.time == 24.0  # not looping: USD holds the last value past the end


def test_stage_range_without_authored_metadata_is_the_samples_span(tmp_path: Path) -> None:
    path = write_animated(tmp_path / "free.usda", range_=False)
    stage = Usd.Stage.Open(str(path))
    assert stage_range(stage) == (0.0, 48.0, 24.0)


# -- sampling -----------------------------------------------------------------------------------


def test_every_kind_of_time_varying_value_follows_the_play_head(animated: Path) -> None:
    world, app = _opened(animated, at=12)
    app.step(1 / 24)
    stage = Usd.Stage.Open(str(animated))
    assert world.timeline.time == 12.0
    np.testing.assert_allclose(_translation(world, "/World/Box"), (-1.0, 0.5, 0.0), atol=1e-6)  # linear
    camera = world.component(world.entity("/World/Camera"), Camera)
    aperture = UsdGeom.Camera(stage.GetPrimAtPath("/World/Camera")).GetVerticalApertureAttr().Get()
    assert camera.vertical_fov == pytest.approx(2 * np.arctan(aperture / 2 / 27.5), rel=1e-6)  # focal 27.5
    sun = world.component(world.entity("/World/Sun"), DirectionalLight)
    assert sun.illuminance == pytest.approx(1.5, rel=1e-6)
    paint = world.materials["/World/Looks/Paint"]
    np.testing.assert_allclose(paint.diffuse_color, (0.75, 0.0, 0.25), atol=1e-6)
    floor = world.meshes[world.component(world.entity("/World/Floor"), MeshRenderer).mesh]
    assert float(np.abs(floor.positions[:, 0]).max()) == pytest.approx(3.5)
    pins = world.component(world.entity("/World/Pins"), PointInstances)
    heights = np.concatenate([b.matrices[:, 1, 3] for b in pins.batches])
    np.testing.assert_allclose(heights, 0.5, atol=1e-6)
    from engine.components.effects import SSR

    assert not world.component(world.active_camera, SSR).enabled  # --set stays though the camera animates
    assert world.component(world.entity("/World/Ball"), MeshRenderer).visible

    for _ in range(12):  # 12 frames at 24 fps: 12 codes on, time 24: the ball is hidden
        app.step(1 / 24)
    assert world.timeline.time == pytest.approx(24.0)
    assert not world.component(world.entity("/World/Ball"), MeshRenderer).visible
    expected = stage.GetPrimAtPath("/World/Box").GetAttribute("xformOp:translate").Get(24.0)
    np.testing.assert_allclose(_translation(world, "/World/Box"), expected, atol=1e-6)
    for _ in range(12):
        app.step(1 / 24)
    assert world.component(world.entity("/World/Ball"), MeshRenderer).visible  # shown again at 36


def test_held_interpolation_and_values_past_the_last_sample(animated: Path) -> None:
    world = World("held")
    loaded = load_scene(animated, world)
    loaded.stage.SetInterpolationType(Usd.InterpolationTypeHeld)
    animator = start_animation(world, loaded, 30)
    App(world, animator=animator).step(1 / 24)
    np.testing.assert_allclose(_translation(world, "/World/Box"), (-2.0, 0.5, 0.0), atol=1e-6)  # held at 0's
    loaded.stage.SetInterpolationType(Usd.InterpolationTypeLinear)
    animator.apply(100.0)
    np.testing.assert_allclose(_translation(world, "/World/Box"), (2.0, 0.5, 0.0), atol=1e-6)


def test_only_what_is_time_varying_is_read_and_an_unchanged_time_reads_nothing(animated: Path,
                                                                               monkeypatch) -> None:
    world = World("only")
    loaded = load_scene(animated, world)
    animator = Animator(world, loaded)
    summary = animator.summary
    assert summary.attributes == {"transform": 1, "visibility": 1, "camera": 1, "light": 1, "mesh": 1,
                                  "instancer": 1, "material": 1}
    assert (summary.start, summary.end, summary.rate) == (0.0, 48.0, 24.0)
    assert [len(g.rows) for g in animator._stacks] == [1] and not animator._xformables  # the box: the TRS path
    updated: list[str] = []
    original = Animator._update

    def spy(self, prim, entity, walker):  # type: ignore[no-untyped-def]
        updated.append(str(prim.GetPath()))
        return original(self, prim, entity, walker)

    monkeypatch.setattr(Animator, "_update", spy)
    assert animator.apply(6.0) > 0
    assert sorted(updated) == ["/World/Camera", "/World/Floor", "/World/Pins", "/World/Sun"]
    updated.clear()
    assert animator.apply(6.0) == 0 and not updated  # the same time code again: nothing read


def test_a_still_scene_has_nothing_to_sample(tmp_path: Path) -> None:
    from test_cli import write_scene

    world = World("still")
    loaded = load_scene(write_scene(tmp_path / "still.usda"), world)
    animator = Animator(world, loaded)
    assert not animator.animated and animator.summary.text() == "nothing time-varying"
    before = world.transforms.translation.copy()
    assert animator.apply(10.0) == 0
    np.testing.assert_array_equal(world.transforms.translation, before)


def test_a_moving_parent_carries_its_children(tmp_path: Path) -> None:
    stage = Usd.Stage.CreateNew(str(tmp_path / "parent.usda"))
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)
    arm = UsdGeom.Xform.Define(stage, "/Arm")
    rotate = arm.AddRotateYOp()
    rotate.Set(0.0, 0)
    rotate.Set(90.0, 10)
    UsdGeom.Cube.Define(stage, "/Arm/Hand").AddTranslateOp().Set(Gf.Vec3d(1, 0, 0))
    stage.GetRootLayer().Save()
    world, app = _opened(tmp_path / "parent.usda", at=10)
    app.step(1 / 24)
    hand = world.component(world.entity("/Arm/Hand"), Transform).world_matrix
    np.testing.assert_allclose(hand[:3, 3], (0, 0, -1), atol=1e-6)  # +x turned 90 degrees about +y


@pytest.mark.parametrize("up_axis", ["Y", "Z"])
def test_both_transform_paths_agree_with_usd_for_every_kind_of_stack(tmp_path: Path, up_axis: str) -> None:
    stage = Usd.Stage.CreateNew(str(tmp_path / "stacks.usda"))
    UsdGeom.SetStageUpAxis(stage, up_axis)
    UsdGeom.SetStageMetersPerUnit(stage, 0.01)
    rng = np.random.default_rng(7)
    stacks = [("translate", "rotateXYZ", "scale"), ("rotateZYX",), ("translate", "orient"), ("rotateY", "rotateX"),
              ("translate", "rotateYXZ", "scale"), ("scale", "translate"), ("translate", "transform")]
    UsdGeom.Xform.Define(stage, "/Root")

    def value(name: str) -> object:
        if name == "translate":
            return Gf.Vec3d(*rng.normal(size=3))
        if name == "scale":
            return Gf.Vec3f(*rng.uniform(0.5, 2, size=3))
        if name == "orient":
            q = rng.normal(size=4)
            return Gf.Quatf(*(q / np.linalg.norm(q)))
        if name == "transform":
            return Gf.Matrix4d().SetRotate(Gf.Rotation(Gf.Vec3d(1, 1, 0), float(rng.uniform(0, 90))))
        if name in ("rotateX", "rotateY"):
            return float(rng.uniform(-180, 180))
        return Gf.Vec3f(*rng.uniform(-180, 180, size=3))

    for i, names in enumerate(stacks):
        for parent in ("", "/Root"):
            xform = UsdGeom.Xform.Define(stage, f"{parent}/S{i}")
            for name in names:
                precision = UsdGeom.XformOp.PrecisionDouble if name in ("translate", "transform") else \
                    UsdGeom.XformOp.PrecisionFloat
                op = xform.AddXformOp(getattr(UsdGeom.XformOp, "Type" + name[0].upper() + name[1:]), precision)
                op.Set(value(name), 0.0)
                op.Set(value(name), 10.0)
    stage.GetRootLayer().Save()
    world = World("stacks")
    loaded = load_scene(tmp_path / "stacks.usda", world)
    animator = Animator(world, loaded)
    assert animator._stacks and len(animator._xformables) == 4  # scale-then-translate, transform: matrices
    animator.apply(4.0)
    from engine.systems.transform import flush

    flush(world.transforms)
    reference = World("reference")
    loaded.stage.SetInterpolationType(Usd.InterpolationTypeLinear)
    ref_loaded = load_scene(tmp_path / "stacks.usda", reference)
    ref_animator = Animator(reference, ref_loaded)
    ref_animator._stacks, ref_animator._xformables = [], []
    ref_animator._rows, ref_animator._roots = np.zeros(0, dtype=np.int64), np.zeros(0, dtype=bool)
    for path in reference.paths():  # the reference: every prim through UsdGeom's own matrix
        prim = ref_loaded.stage.GetPrimAtPath(path)
        if prim and prim.IsA(UsdGeom.Xformable) and path != "/Root":
            row = reference.component(reference.entity(path), Transform).row
            ref_animator._rows = np.append(ref_animator._rows, row)
            ref_animator._xformables.append(UsdGeom.Xformable(prim))
            ref_animator._roots = np.append(ref_animator._roots, path.count("/") == 1)
    ref_animator._transforms(Usd.TimeCode(4.0))
    flush(reference.transforms)
    for path in world.paths():
        if path.startswith("/S") or path.startswith("/Root/"):
            ours = world.component(world.entity(path), Transform).world_matrix
            theirs = reference.component(reference.entity(path), Transform).world_matrix
            np.testing.assert_allclose(ours, theirs, atol=1e-5, err_msg=path)


# -- scripts and the play head ------------------------------------------------------------------


class _Watcher(Script):
    seen: list[float]

    def on_start(self) -> None:
        self.seen = []

    def update(self, dt: float) -> None:
        self.seen.append(self.time_code)
        if self.time_code >= 4:
            self.world.timeline.seek(40.0)  # type: ignore[union-attr]


def test_scripts_see_the_time_code_and_can_drive_the_play_head(animated: Path) -> None:
    world, app = _opened(animated)
    watcher = _Watcher()
    attach(world, world.entity("/World/Box"), watcher)
    box_x = []
    for _ in range(4):
        app.step(1 / 12)  # 2 codes a frame
        box_x.append(float(_translation(world, "/World/Box")[0]))
    assert watcher.seen == [0.0, 2.0, 4.0, 40.0]
    assert box_x[-1] == pytest.approx(-2 + 4 * 40 / 48)  # the script's seek was sampled the next frame


# -- the command line ---------------------------------------------------------------------------


def _red_column(image_path: Path) -> float:
    from PIL import Image

    rgb = np.asarray(Image.open(image_path).convert("RGB")).astype(float)
    mask = (rgb[..., 0] > 2 * rgb[..., 1] + 20) | (rgb[..., 2] > 2 * rgb[..., 1] + 20)  # the box, red to blue
    assert mask.sum() > 20
    return float(np.nonzero(mask)[1].mean())


def test_render_at_a_time_code_and_frames_at_a_frame_rate(animated: Path, tmp_path: Path, caplog) -> None:
    import logging

    outs = {}
    # no history carried between frames (TAA would average the 7 frames' jittered images, auto exposure
    # would still be adapting)
    still = ["--set", "ssr.enabled=false", "--set", "ssao.enabled=false", "--set", "taa.enabled=false",
             "--set", "tonemap.exposure_mode=camera"]
    for name, args in (("t0", ["--time", "0"]), ("t24", ["--time", "24", *still]),
                       ("frames", ["--time", "0", "--frames", "7", "--fps", "6", *still])):
        outs[name] = tmp_path / f"{name}.png"
        with caplog.at_level(logging.INFO):
            assert main(["render", str(animated), "-o", str(outs[name]), "--size", "96x64", *args]) == 0
    assert "at time code 24 " in caplog.text
    # 7 frames at 6 fps from 0: time 0 + 6 * 24 / 6 = 24, the same image as --time 24
    assert _red_column(outs["t24"]) > _red_column(outs["t0"]) + 10
    from PIL import Image

    a = np.asarray(Image.open(outs["t24"])).astype(int)
    b = np.asarray(Image.open(outs["frames"])).astype(int)
    assert np.abs(a - b).max() <= 1  # the same time code reached by frames
    for bad in (["--time", "nan"], ["--time", "soon"], ["--fps", "0"]):
        with pytest.raises(SystemExit) as exit_:
            main(["render", str(animated), "-o", str(tmp_path / "x.png"), *bad])
        assert exit_.value.code == 2


def test_check_reports_what_is_animated(animated: Path, capsys) -> None:
    assert main(["check", str(animated)]) == 0
    out = capsys.readouterr().out
    assert ("animation: 7 time-varying attribute(s) on 7 prim(s) (1 transform, 1 visibility, 1 camera, 1 light, "
            "1 mesh, 1 instancer, 1 material); time codes 0..48 at 24 per second") in out


# -- the player ---------------------------------------------------------------------------------


def test_the_player_plays_loops_pauses_and_steps(animated: Path) -> None:
    from engine.player import HeadlessWindow, Player, PlayOptions

    player = Player(PlayOptions(scene=animated, size=(32, 24), time=46.0), window=HeadlessWindow((32, 24), Input()))
    try:
        timeline = player.app.world.timeline
        assert timeline.loop and timeline.time == 46.0
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline and timeline.time >= 46.0:  # plays, never waits, wraps
            assert player.turn()
        assert timeline.time < 46.0 and player.waits == 0
        player.app.input.press("space")
        player.turn()
        player.app.input.release("space")
        assert not timeline.playing
        paused_at = timeline.time
        player.turn()
        assert timeline.time == paused_at
        player.app.input.press("right")
        player.turn()
        player.app.input.release("right")
        assert timeline.time == pytest.approx(np.floor(paused_at) + 1)
        assert f"time {timeline.time:.2f} of 0..48 (paused)" in player.window.title  # type: ignore[union-attr]
        x = float(_translation(player.app.world, "/World/Box")[0])
        assert x == pytest.approx(-2 + 4 * timeline.time / 48, abs=1e-5)
    finally:
        player.close()


# -- hot reload ---------------------------------------------------------------------------------


def test_a_reload_of_the_animated_layer_keeps_the_play_head(animated: Path) -> None:
    world = World("reload")
    loaded = load_scene(animated, world)
    animator = start_animation(world, loaded, 24)
    app = App(world, animator=animator)
    reloader = SceneReloader(world, loaded)
    app.step(1 / 24)
    np.testing.assert_allclose(_translation(world, "/World/Box"), (0, 0.5, 0), atol=1e-6)
    text = animated.read_text().replace("(2, 0.5, 0)", "(2, 1.5, 0)")
    assert text != animated.read_text()
    animated.write_text(text)
    result = reloader.reload({animated})
    assert result.error is None
    world.timeline.playing = False
    app.step(1 / 24)
    assert world.timeline.time == 24.0
    np.testing.assert_allclose(_translation(world, "/World/Box"), (0, 1.0, 0), atol=1e-6)  # the new curve, at 24


def test_an_animated_texture_file_swaps_the_image(tmp_path: Path) -> None:
    from PIL import Image

    for name, rgb in (("red", (255, 0, 0)), ("green", (0, 255, 0))):
        Image.new("RGB", (4, 4), rgb).save(tmp_path / f"{name}.png")
    stage = Usd.Stage.CreateNew(str(tmp_path / "flip.usda"))
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)
    stage.SetStartTimeCode(0)
    stage.SetEndTimeCode(24)
    cube = UsdGeom.Cube.Define(stage, "/Card")
    material = UsdShade.Material.Define(stage, "/Looks/Flip")
    surface = UsdShade.Shader.Define(stage, "/Looks/Flip/Surface")
    surface.CreateIdAttr("UsdPreviewSurface")
    texture = UsdShade.Shader.Define(stage, "/Looks/Flip/Image")
    texture.CreateIdAttr("UsdUVTexture")
    file = texture.CreateInput("file", Sdf.ValueTypeNames.Asset)
    file.Set(Sdf.AssetPath("red.png"), 0)
    file.Set(Sdf.AssetPath("green.png"), 12)
    surface.CreateInput("diffuseColor", Sdf.ValueTypeNames.Color3f).ConnectToSource(
        texture.ConnectableAPI(), "rgb")
    material.CreateSurfaceOutput().ConnectToSource(surface.ConnectableAPI(), "surface")
    UsdShade.MaterialBindingAPI.Apply(cube.GetPrim()).Bind(material)
    stage.GetRootLayer().Save()
    world, app = _opened(tmp_path / "flip.usda", at=0)
    app.step(1 / 24)
    card = world.materials["/Looks/Flip"]
    assert Path(card.textures["diffuseColor"].texture).name == "red.png"
    world.timeline.seek(12)
    app.step(1 / 24)
    assert world.materials["/Looks/Flip"] is card  # updated in place
    assert Path(card.textures["diffuseColor"].texture).name == "green.png"
    assert world.textures[card.textures["diffuseColor"].texture].pixels[0, 0, 1] > 0.9
