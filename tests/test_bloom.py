"""Bloom (engine/render/bloom.py): light spreads from a small bright sphere on black to its
neighbourhood while the frame's total radiance is kept (the mix moves light, it adds none); off, the
frame is bit for bit what a pipeline without the pass draws; the ``bloom`` view shows the chain."""

from __future__ import annotations

from collections.abc import Iterator

import moderngl
import numpy as np
import pytest
from render_helpers import camera_world, render_world

from engine import geometry
from engine.components import Camera, Lighting, Material, MeshRenderer, Tonemap
from engine.components.effects import Bloom
from engine.render.bloom import BloomPass, chain_levels
from engine.render.renderer import PASSES, Renderer
from engine.render.shaders import ShaderLibrary
from engine.world import World

SIZE = (96, 64)


@pytest.fixture(scope="module")
def renderer(gl_ctx: moderngl.Context, shaders: ShaderLibrary) -> Iterator[Renderer]:
    r = Renderer(gl_ctx, SIZE, shaders)
    yield r
    r.release()


def glowing_ball(*settings: object, radiance: float = 50.0) -> World:
    """An emissive ball of `radiance` (linear, white) a few pixels across, on black: no light, no
    environment, no sky."""
    w = camera_world(
        (0.0, 0.0, 6.0), (0.0, 0.0, 0.0), Lighting(ambient=0.0, default_light=False), *settings,
        camera=Camera(vertical_fov=0.8),
    )
    w.meshes["ball"] = geometry.uv_sphere(0.25, segments=24, rings=12)
    w.materials["glow"] = Material(diffuse_color=(0.0, 0.0, 0.0), emissive_color=(radiance,) * 3)
    w.spawn("/ball", MeshRenderer("ball", "glow"))
    return w


def test_light_spreads_and_the_total_is_kept(renderer: Renderer) -> None:
    render_world(renderer, glowing_ball(Bloom(enabled=False)))
    before = renderer.read_hdr()
    lit = before.max(axis=-1) > 0
    assert 0 < lit.sum() < 0.05 * lit.size  # a small ball
    ys, xs = np.nonzero(lit)
    far = np.hypot(*np.meshgrid(np.arange(SIZE[1]) - ys.mean(), np.arange(SIZE[0]) - xs.mean(), indexing="ij"))
    ring = (far > 12) & (far < 20)
    assert before[ring].max() == 0.0
    for intensity in (Bloom().intensity, 0.5, 1.0):
        render_world(renderer, glowing_ball(Bloom(intensity=intensity)))
        after = renderer.read_hdr()
        assert after[ring].min() > 0.0  # light reached pixels 12-20 px away
        assert after.sum() == pytest.approx(before.sum(), rel=0.02 if intensity == 1.0 else 0.01)
        # What left the ball is what reached the rest of the frame.
        assert before[lit].sum() - after[lit].sum() == pytest.approx(after[~lit].sum(), rel=0.1)
    # The default is small: the ball keeps almost all of its light.
    render_world(renderer, glowing_ball(Bloom()))
    assert renderer.read_hdr()[lit].sum() > 0.95 * before[lit].sum()


def test_a_threshold_adds_only_the_light_above_it(renderer: Renderer) -> None:
    render_world(renderer, glowing_ball(Bloom(enabled=False), Tonemap(exposure_mode="manual")))
    before = renderer.read_hdr()
    render_world(renderer, glowing_ball(Bloom(threshold=100.0), Tonemap(exposure_mode="manual")))
    assert np.array_equal(renderer.read_hdr(), before)  # 50 exposed at 1 is below 100: nothing blooms
    render_world(renderer, glowing_ball(Bloom(threshold=10.0), Tonemap(exposure_mode="manual")))
    assert renderer.read_hdr().sum() > before.sum()  # added, not moved


@pytest.mark.parametrize("settings", [Bloom(enabled=False), None])
def test_off_is_the_frame_without_the_pass(
    gl_ctx: moderngl.Context, shaders: ShaderLibrary, renderer: Renderer, settings: Bloom | None
) -> None:
    without = Renderer(gl_ctx, SIZE, shaders, passes=tuple(p for p in PASSES if p is not BloomPass))
    try:
        extra = () if settings is None else (settings,)
        render_world(without, glowing_ball(*extra))
        render_world(renderer, glowing_ball(*extra))
        assert np.array_equal(renderer.read_hdr(), without.read_hdr())
        assert np.array_equal(renderer.read_ldr(), without.read_ldr())
    finally:
        without.release()


def test_the_bloom_view_shows_the_chain(renderer: Renderer) -> None:
    render_world(renderer, glowing_ball(Bloom(), Lighting(view="bloom", ambient=0.0, default_light=False)))
    shown = renderer.read_hdr()
    render_world(renderer, glowing_ball(Bloom(enabled=False)))
    sharp = renderer.read_hdr()
    assert shown.sum() == pytest.approx(sharp.sum(), rel=0.03)  # the blurred frame: the same light
    assert (shown.max(axis=-1) > 0).sum() > 4 * (sharp.max(axis=-1) > 0).sum()  # spread wide
    assert shown.max() < 0.5 * sharp.max()


def test_the_chain_is_as_deep_as_the_frame_allows() -> None:
    assert chain_levels(Bloom(levels=6), (1280, 720)) == 6  # 640 x 360 ... 20 x 11
    assert chain_levels(Bloom(levels=4), (1280, 720)) == 4
    assert chain_levels(Bloom(levels=6), (96, 64)) == 3  # 48 x 32, 24 x 16, 12 x 8
    assert chain_levels(Bloom(levels=6), (1, 1)) == 1
