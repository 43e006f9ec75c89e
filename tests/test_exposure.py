"""Automatic exposure (engine/render/exposure.py): a scene in physical units (a 50,000 lux sun, as
McUsd's unauthored sun) is exposed mid-range with few pixels clipped, a 1000x dimmer one the same;
the adaptation is bounded by its speeds over frames and jumps at a camera cut; an authored USD
camera exposure is honoured (mode camera); the histogram view draws."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Iterator
from pathlib import Path

import moderngl
import numpy as np
import pytest
from pxr import Usd, UsdGeom
from render_helpers import add_sun, camera_world, render_world, update_transforms

from engine import geometry
from engine.components import Camera, DirectionalLight, Environment, Lighting, Material, MeshRenderer, Tonemap
from engine.components.effects import IBL, TAA, AutoExposure, Shadows, Sky
from engine.render.exposure import HISTOGRAM_BINS, ExposurePass
from engine.render.renderer import Renderer
from engine.render.shaders import ShaderLibrary
from engine.render.taa import TAAPass
from engine.render.tonemap import exposure_scale
from engine.scene import load_scene
from engine.systems.render import RenderSystem
from engine.world import World

SIZE = (96, 64)
SUN = 50000.0  # lux: UsdLux's DistantLight fallback, what McUsd's sun gets


@pytest.fixture(scope="module")
def renderer(gl_ctx: moderngl.Context, shaders: ShaderLibrary) -> Iterator[Renderer]:
    r = Renderer(gl_ctx, SIZE, shaders)
    yield r
    r.release()


def sunny_scene(illuminance: float, *settings: object) -> World:
    """Boxes and a ball on a floor in a sun of `illuminance` lux, a sky of a fiftieth of its
    light (about the sky's share of daylight), default exposure settings unless given."""
    w = camera_world((0.0, 2.0, 5.0), (0.0, 0.5, 0.0), Shadows(resolution=256), IBL(specular_size=32), Sky(),
                     *settings, camera=Camera(vertical_fov=0.8))
    w.spawn("/sky", Environment(color=(0.6, 0.7, 0.9), intensity=illuminance / 50.0 / math.pi))
    w.meshes["floor"] = geometry.plane(12.0)
    w.meshes["ball"] = geometry.uv_sphere(0.6, segments=24, rings=12)
    w.meshes["box"] = geometry.box(1.0)
    w.materials["floor"] = Material(diffuse_color=(0.35, 0.3, 0.25), roughness=0.9)
    w.materials["ball"] = Material(diffuse_color=(0.8, 0.25, 0.1), roughness=0.4)
    w.materials["box"] = Material(diffuse_color=(0.2, 0.4, 0.7), roughness=0.6)
    w.spawn("/floor", MeshRenderer("floor", "floor"))
    w.spawn("/ball", MeshRenderer("ball", "ball"), translation=(0.0, 0.6, 0.0))
    w.spawn("/box", MeshRenderer("box", "box"), translation=(-1.6, 0.5, -0.5))
    add_sun(w, (0.5, 0.8, 0.4), illuminance=illuminance)
    return w


def ldr_stats(renderer: Renderer) -> tuple[float, float]:
    """(mean brightness of the output in [0, 1], fraction of pixels with a channel clipped at 255)."""
    ldr = renderer.read_ldr()
    return float(ldr.mean() / 255.0), float((ldr.max(axis=-1) >= 255).mean())


def state(renderer: Renderer) -> tuple[float, float]:
    """(EV100 the frame is exposed for, this frame's target) read back from the GPU."""
    s = renderer.find(ExposurePass).read_state()
    return s.ev100, s.target


def test_a_sunlit_scene_in_lux_is_exposed_mid_range(renderer: Renderer) -> None:
    render_world(renderer, sunny_scene(SUN))
    mean, clipped = ldr_stats(renderer)
    assert 0.25 <= mean <= 0.65, mean
    assert clipped < 0.05, clipped
    ev100, target = state(renderer)
    assert ev100 == target  # the first frame takes the target at once
    assert 12.0 < ev100 < 17.0, ev100  # "sunny 16": a sunlit scene is metered about EV 15


def test_camera_exposure_of_the_same_scene_is_blown_out(renderer: Renderer) -> None:
    """What the issue saw: USD's default camera exposure (scale 1) and a 50,000 lux sun."""
    render_world(renderer, sunny_scene(SUN, Tonemap(exposure_mode="camera")))
    mean, clipped = ldr_stats(renderer)
    assert clipped > 0.9 and mean > 0.95


def test_a_scene_1000_times_dimmer_looks_the_same(renderer: Renderer) -> None:
    render_world(renderer, sunny_scene(SUN))
    bright, _ = ldr_stats(renderer)
    bright_ev, _ = state(renderer)
    render_world(renderer, sunny_scene(SUN / 1000.0))
    dim, clipped = ldr_stats(renderer)
    dim_ev, _ = state(renderer)
    assert abs(bright - dim) < 0.02, (bright, dim)
    assert clipped < 0.05
    assert bright_ev - dim_ev == pytest.approx(math.log2(1000.0), abs=0.15)


def test_compensation_and_limits_are_in_ev(renderer: Renderer) -> None:
    render_world(renderer, sunny_scene(SUN))
    ev100, _ = state(renderer)
    render_world(renderer, sunny_scene(SUN, Tonemap(exposure=1.0)))
    s = renderer.find(ExposurePass).read_state()
    assert s.ev100 == pytest.approx(ev100, abs=1e-3)
    assert s.scale == pytest.approx(2.0 ** (1.0 - ev100), rel=1e-3)
    render_world(renderer, sunny_scene(SUN, AutoExposure(max_ev=10.0)))
    s = renderer.find(ExposurePass).read_state()
    # Brighter pixels count in the top bin (the histogram spans the limits): its centre, at most.
    assert s.ev100 == pytest.approx(10.0, abs=(10.0 - AutoExposure().min_ev) / HISTOGRAM_BINS)
    mean, _ = ldr_stats(renderer)
    assert mean > 0.8  # held at EV 10, the sunlit scene is overexposed


def test_the_histogram_counts_every_lit_pixel_by_its_ev100(renderer: Renderer) -> None:
    world = sunny_scene(SUN)
    render_world(renderer, world)
    s = renderer.find(ExposurePass).read_state()
    hdr = renderer.read_hdr()
    luminance = hdr @ np.array([0.2126, 0.7152, 0.0722])
    settings = AutoExposure()
    ev = np.log2(luminance[luminance > 0]) + 3.0
    width = (settings.max_ev - settings.min_ev) / HISTOGRAM_BINS
    bins = np.clip(np.floor((ev - settings.min_ev) / width), 0, HISTOGRAM_BINS - 1).astype(int)
    expected = np.bincount(bins, minlength=HISTOGRAM_BINS)
    assert s.histogram.sum() == int((luminance > 0).sum())
    # float16 readback vs the shader's float log2: a few pixels may sit one bin over.
    assert np.abs(s.histogram.astype(int) - expected).sum() <= 0.01 * luminance.size


def test_adaptation_moves_at_most_speed_times_dt_and_cuts_jump(renderer: Renderer) -> None:
    world = sunny_scene(SUN)
    update_transforms(world)
    system = RenderSystem(renderer)
    dt = 0.1
    system.process(world, dt)
    start, _ = state(renderer)
    sun = world.entity("/sun")
    sky = world.entity("/sky")
    assert sun is not None and sky is not None
    brightness = world.component(sky, Environment).intensity

    def light(scale: float) -> None:
        world.component(sun, DirectionalLight).illuminance = SUN * scale
        world.component(sky, Environment).intensity = brightness * scale

    light(1.0 / 64.0)  # 6 EV darker
    settings = AutoExposure()
    previous = start
    for _ in range(5):
        system.process(world, dt)
        ev, target = state(renderer)
        assert target == pytest.approx(start - 6.0, abs=0.2)
        assert previous - ev == pytest.approx(settings.speed_down * dt, abs=1e-4)  # far from it: full speed
        previous = ev
    # A camera cut takes the target at once.
    system.cut()
    system.process(world, dt)
    ev, target = state(renderer)
    assert ev == target == pytest.approx(start - 6.0, abs=0.2)
    previous = ev
    # Brighter again: up at speed_up (3 EV/s), slowing down within `transition` EV of the target.
    light(1.0)
    steps = []
    for _ in range(30):
        system.process(world, dt)
        ev, target = state(renderer)
        steps.append(ev - previous)
        assert 0.0 <= ev - previous <= settings.speed_up * dt + 1e-4
        assert ev <= target + 1e-4
        previous = ev
    assert steps[0] == pytest.approx(settings.speed_up * dt, abs=1e-4)
    assert steps[-1] < steps[0] / 10  # eased in near the target
    assert ev == pytest.approx(start, abs=0.1)


def test_the_cut_flag_resets_the_adaptation_as_it_drops_the_taa_history(renderer: Renderer) -> None:
    """FrameData.cut alone decides (a frame with a previous view-projection that is cut resets), as
    for TAA (FrameData.history)."""
    world = sunny_scene(SUN, TAA())
    update_transforms(world)
    system = RenderSystem(renderer)
    system.process(world, 0.1)
    start, _ = state(renderer)
    world.component(world.entity("/sun"), DirectionalLight).illuminance = SUN / 64.0
    system.process(world, 0.1)
    frame = system.last_frame
    assert frame is not None and not frame.cut and frame.history
    ev, target = state(renderer)
    assert ev > target + 1.0, "adapting: far from the target after one frame"
    assert renderer.find(TAAPass).frames == 2
    renderer.render(dataclasses.replace(frame, cut=True))
    assert frame.previous_view_projection is not None
    ev, target = state(renderer)
    assert ev == target < start - 1.0
    assert renderer.find(TAAPass).frames == 1, "TAA started again on the same frame"


def camera_stage(tmp_path: Path, authored: dict[str, float], mode: str | None = None) -> Path:
    stage = Usd.Stage.CreateNew(str(tmp_path / "camera.usda"))
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y)
    camera = UsdGeom.Camera.Define(stage, "/cam")
    for name, value in authored.items():
        attr = camera.GetPrim().GetAttribute(name)
        if not attr:
            from pxr import Sdf

            attr = camera.GetPrim().CreateAttribute(name, Sdf.ValueTypeNames.Float)
        attr.Set(value)
    if mode is not None:
        from pxr import Sdf

        camera.GetPrim().CreateAttribute("engine:tonemap:exposure_mode", Sdf.ValueTypeNames.String).Set(mode)
    stage.Save()
    return tmp_path / "camera.usda"


@pytest.mark.parametrize(
    ("authored", "mode", "expected"),
    [
        ({}, None, "auto"),
        ({"exposure:time": 1.0 / 125.0, "exposure:fStop": 16.0}, None, "camera"),
        ({"exposure": -2.0}, None, "camera"),
        ({"exposure:iso": 200.0}, "auto", "auto"),
        ({}, "manual", "manual"),
    ],
)
def test_an_authored_usd_camera_exposure_is_honoured(
    tmp_path: Path, authored: dict[str, float], mode: str | None, expected: str
) -> None:
    world = World("camera")
    load_scene(camera_stage(tmp_path, authored, mode), world)
    entity = world.entity("/cam")
    assert entity is not None
    assert world.component(entity, Camera).exposure_authored == bool(authored)
    assert world.component(entity, Tonemap).exposure_mode == expected


def test_camera_mode_exposes_by_the_camera(renderer: Renderer) -> None:
    """Sunny 16: f/16, 1/125 s, ISO 100 is EV100 15 (log2(256 * 125) = 14.97)."""
    camera = Camera(vertical_fov=0.8, exposure_time=1.0 / 125.0, exposure_f_stop=16.0, exposure_authored=True)
    world = sunny_scene(SUN, Tonemap(exposure_mode="camera"))
    entity = world.entity("/camera")
    assert entity is not None
    world.component(entity, Camera).exposure_time = camera.exposure_time
    world.component(entity, Camera).exposure_f_stop = camera.exposure_f_stop
    render_world(renderer, world)
    s = renderer.find(ExposurePass).read_state()
    assert s.scale == pytest.approx(exposure_scale(Tonemap(exposure_mode="camera"), camera), rel=1e-6)
    assert s.ev100 == pytest.approx(math.log2(256 * 125), abs=1e-4)
    mean, clipped = ldr_stats(renderer)
    assert 0.2 < mean < 0.7 and clipped < 0.1
    # Manual: 2^-ev100.
    render_world(renderer, sunny_scene(SUN, Tonemap(exposure_mode="manual", ev100=15.0)))
    assert renderer.find(ExposurePass).read_state().scale == pytest.approx(2.0**-15.0, rel=1e-6)


def test_the_histogram_view_draws_a_panel_over_the_lit_frame(renderer: Renderer) -> None:
    render_world(renderer, sunny_scene(SUN))
    lit = renderer.read_ldr().astype(int)
    render_world(renderer, sunny_scene(SUN, Lighting(view="histogram")))
    shown = renderer.read_ldr().astype(int)
    changed = np.abs(shown - lit).max(axis=-1) > 2
    height, width = changed.shape
    assert changed[: height // 2].sum() == 0  # the top half is the lit frame
    assert changed[height - height // 4:].mean() > 0.5  # the panel along the bottom
    # The exposure's marker is green (over the target's orange: on a first frame they are one).
    panel = shown[height - height // 4:]
    assert ((panel[..., 1] > 200) & (panel[..., 0] < 60)).any()
