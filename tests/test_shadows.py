"""Cascaded shadow maps on real GL (llvmpipe), on tiny frames, against ray casting in numpy.

A pixel of the floor is in shadow when the ray from it toward the sun hits the box: an exact slab
test per pixel, from the world position the depth buffer gives. Pixels within a filter radius of
the analytic shadow's edge are left out (PCF blurs them by design); every other pixel must agree.
"""

from __future__ import annotations

import math
import shutil
from collections.abc import Iterator
from pathlib import Path

import moderngl
import numpy as np
import pytest
from render_helpers import add_sun, camera_world, light_toward, render_world, rotation_with_z

from engine import geometry
from engine.components import Camera, Lighting, Material, MeshRenderer, TextureData, TextureRef
from engine.components.effects import Shadows
from engine.components.render import LocalLight
from engine.render import shadows
from engine.render.local_shadows import LocalShadowPass
from engine.render.renderer import Renderer
from engine.render.shaders import ShaderLibrary
from engine.render.shadows import ShadowPass
from engine.resources import shaders_dir
from engine.systems.render import RenderSystem
from engine.world import World

SIZE = (96, 96)
SUN = np.array([1.0, 0.8, 0.3])  # toward the sun: elevation about 37 degrees
BOX_MIN = np.array([-0.5, 0.0, -0.5])
BOX_MAX = np.array([0.5, 1.2, 0.5])


@pytest.fixture
def renderer(gl_ctx: moderngl.Context, shaders: ShaderLibrary) -> Iterator[Renderer]:
    r = Renderer(gl_ctx, SIZE, shaders)
    yield r
    r.release()


def box_scene(view: str = "shadow", settings: Shadows | None = None, sun: np.ndarray = SUN,
              eye: tuple[float, float, float] = (0.0, 4.5, 3.0),
              target: tuple[float, float, float] = (-1.0, 0.0, -0.3)) -> World:
    """A 1 x 1.2 x 1 m box standing on a 30 m floor, seen from above and to the side (or from
    `eye` toward `target`), one sun."""
    extra = [settings if settings is not None else Shadows(resolution=256)]
    w = camera_world(eye, target, Lighting(view=view), *extra, camera=Camera(vertical_fov=0.75))
    w.meshes["floor"] = geometry.plane(30.0)
    w.meshes["box"] = geometry.box(BOX_MAX - BOX_MIN)
    w.materials["grey"] = Material(diffuse_color=(0.6, 0.6, 0.6), roughness=0.8)
    w.spawn("/floor", MeshRenderer("floor", "grey"))
    w.spawn("/box", MeshRenderer("box", "grey"), translation=tuple((BOX_MIN + BOX_MAX) / 2))
    add_sun(w, tuple(sun), illuminance=3.0)
    return w


def world_positions(r: Renderer, system: RenderSystem) -> np.ndarray:
    """(H, W, 3) world positions of the pixel centres from the depth buffer (row 0 at the top)."""
    frame = system.last_frame
    assert frame is not None
    depth = r.read_gbuffer()["depth"].astype(np.float64)
    h, w = depth.shape
    x = (np.arange(w) + 0.5) / w * 2 - 1
    y = 1 - (np.arange(h) + 0.5) / h * 2
    xx, yy = np.meshgrid(x, y)
    ndc = np.stack([xx, yy, depth * 2 - 1, np.ones_like(xx)], axis=-1)
    p = ndc @ np.linalg.inv(frame.view_projection).T
    return p[..., :3] / p[..., 3:]


def ray_hits_box(origins: np.ndarray, direction: np.ndarray) -> np.ndarray:
    """(N,) whether rays from `origins` (N, 3) along unit `direction` hit the box (slab test)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        t1 = (BOX_MIN - origins) / direction
        t2 = (BOX_MAX - origins) / direction
    near = np.nanmax(np.minimum(t1, t2), axis=1)
    far = np.nanmin(np.maximum(t1, t2), axis=1)
    return (far >= np.maximum(near, 1e-4)) & (far > 0)


def expected_shadow(points: np.ndarray, sun: np.ndarray) -> np.ndarray:
    return ray_hits_box(points, sun / np.linalg.norm(sun))


def erode(mask: np.ndarray, radius: int) -> np.ndarray:
    """Pixels of `mask` whose whole (2 radius + 1)^2 neighbourhood is in `mask`."""
    out = mask.copy()
    h, w = mask.shape
    padded = np.pad(mask, radius, constant_values=False)
    for dy in range(-radius, radius + 1):
        for dx in range(-radius, radius + 1):
            out &= padded[radius + dy : radius + dy + h, radius + dx : radius + dx + w]
    return out


def test_box_on_a_plane_casts_the_expected_shadow(renderer: Renderer) -> None:
    system = render_world(renderer, box_scene())
    visibility = renderer.read_hdr()[..., 0]
    points = world_positions(renderer, system)
    normal = renderer.read_gbuffer()["rt1"][..., :3]
    floor = (np.abs(points[..., 1]) < 1e-3) & (normal[..., 1] > 0.99)
    assert floor.mean() > 0.8
    shadowed = np.zeros(floor.shape, dtype=bool)
    shadowed[floor] = expected_shadow(points[floor], SUN)
    assert shadowed.sum() > 300, "the scene is framed so that the shadow is large"
    # Away from the edges (3 pixels: PCF and the texel grid), shadow and light are exact.
    inside = erode(shadowed, 3)
    outside = erode(floor & ~shadowed, 3)
    assert inside.sum() > 150 and outside.sum() > 3000
    assert visibility[inside].max() < 0.05, "pixels behind the box are dark"
    assert visibility[outside].min() > 0.95, "pixels outside the shadow are lit (no acne, no leaks)"
    # The shadow has the expected size: the dark area matches the ray-cast one within 8 %.
    dark = floor & (visibility < 0.5)
    assert abs(int(dark.sum()) - int(shadowed.sum())) < 0.08 * shadowed.sum()
    # It starts at the box's foot (no "peter-panning" gap): the floor pixels next to the box's
    # shadowed side are dark.
    foot = floor & shadowed & (np.abs(points[..., 0] - BOX_MIN[0]) < 0.15) & (np.abs(points[..., 2]) < 0.3)
    assert foot.sum() > 3 and visibility[foot].max() < 0.3
    # The sunlit top of the box is lit.
    top = (np.abs(points[..., 1] - BOX_MAX[1]) < 1e-3) & (normal[..., 1] > 0.99)
    assert top.sum() > 20 and visibility[erode(top, 1)].min() > 0.95


def test_shadowed_floor_gets_no_direct_light(renderer: Renderer) -> None:
    """In the lit image, the shadowed floor keeps only ambient light: without ambient, it is black."""
    w = box_scene(view="all")
    w.component(w.entity("/camera"), Lighting).ambient = 0.0
    system = render_world(renderer, w)
    hdr = renderer.read_hdr().mean(axis=-1)
    points = world_positions(renderer, system)
    floor = np.abs(points[..., 1]) < 1e-3
    shadowed = np.zeros(floor.shape, dtype=bool)
    shadowed[floor] = expected_shadow(points[floor], SUN)
    assert hdr[erode(shadowed, 3)].max() < 1e-3
    assert hdr[erode(floor & ~shadowed, 3)].min() > 0.3


def test_grazing_sun_has_no_acne(renderer: Renderer) -> None:
    """A sun 12 degrees above the horizon: the lit floor stays lit (the biases scale with the texels)."""
    sun = np.array([1.0, math.tan(math.radians(12.0)), 0.0])
    system = render_world(renderer, box_scene(sun=sun))
    visibility = renderer.read_hdr()[..., 0]
    points = world_positions(renderer, system)
    floor = np.abs(points[..., 1]) < 1e-3
    shadowed = np.zeros(floor.shape, dtype=bool)
    shadowed[floor] = expected_shadow(points[floor], sun)
    lit = erode(floor & ~shadowed, 3)
    assert lit.sum() > 2000
    assert (visibility[lit] > 0.95).mean() > 0.999


def test_cascades_cover_near_and_far(renderer: Renderer) -> None:
    """The cascades view: the nearest floor is cascade 0 (red), the farthest the last one (yellow)."""
    w = camera_world((0.0, 0.8, 6.0), (0.0, 0.5, -20.0), Lighting(view="cascades"), Shadows(resolution=128))
    w.meshes["floor"] = geometry.plane(80.0)
    w.spawn("/floor", MeshRenderer("floor"))
    add_sun(w, (0.3, 1.0, 0.2))
    render_world(renderer, w)
    image = renderer.read_ldr().astype(int)
    bottom = image[-3, SIZE[0] // 2]
    assert bottom[0] > 200 and bottom[1] < 120, bottom  # red
    rows = [image[row, SIZE[0] // 2] for row in range(SIZE[1] - 1, SIZE[1] // 2, -1)]
    kinds = {tuple(int(c > 150) for c in px) for px in rows if max(px) > 80}
    assert len(kinds) == 4, kinds  # red, green, blue and yellow all appear


def test_a_floor_seen_straight_down_is_shadowed(renderer: Renderer) -> None:
    """Seen straight down, the whole floor lies at the scene box's farthest view depth, where the
    last cascade ends; its depths read back from the depth buffer fell beyond it (unshadowed) until
    the shadow distance was padded by the depth buffer's precision."""
    system = render_world(renderer, box_scene(eye=(-1.0, 7.0, -0.3), target=(-1.0, 0.0, -0.3)))
    visibility = renderer.read_hdr()[..., 0]
    points = world_positions(renderer, system)
    floor = np.abs(points[..., 1]) < 1e-3
    shadowed = np.zeros(floor.shape, dtype=bool)
    shadowed[floor] = expected_shadow(points[floor], SUN)
    assert floor.mean() > 0.8 and shadowed.sum() > 200
    dark = floor & (visibility < 0.5)
    assert abs(int(dark.sum()) - int(shadowed.sum())) < 0.08 * shadowed.sum()
    assert visibility[erode(shadowed, 3)].max() < 0.05


def test_shadows_off_leaves_everything_lit(renderer: Renderer) -> None:
    w = box_scene()
    w.remove_component(w.entity("/camera"), Shadows)
    render_world(renderer, w)
    assert (renderer.read_hdr()[..., 0] == 1.0).all()
    assert renderer.find(ShadowPass).maps is None


def test_split_distances_and_slice_spheres() -> None:
    splits = shadows.split_distances(0.1, 100.0, 4, 1.0)
    np.testing.assert_allclose(splits, [0.1, 0.1 * 1000**0.25, 0.1 * 1000**0.5, 0.1 * 1000**0.75, 100.0])
    np.testing.assert_allclose(shadows.split_distances(1.0, 9.0, 2, 0.0), [1.0, 5.0, 9.0])
    tan_x, tan_y = 0.6, 0.4
    z, r = shadows.slice_sphere(2.0, 6.0, tan_x, tan_y)
    corners = np.array([[sx * d * tan_x, sy * d * tan_y, d] for d in (2.0, 6.0) for sx in (-1, 1) for sy in (-1, 1)])
    distances = np.linalg.norm(corners - [0, 0, z], axis=1)
    assert distances.max() == pytest.approx(r)  # holds every corner, touching the farthest
    assert 2.0 <= z <= 6.0


def test_the_atlas_is_kept_while_nothing_moves(renderer: Renderer) -> None:
    """A second identical frame reuses the atlas; moving the box, the sun or the camera redraws it,
    and the shadow follows the box."""
    from engine.components import Transform

    w = box_scene()
    system = render_world(renderer, w)
    first = renderer.read_hdr()[..., 0].copy()
    assert not renderer.find(ShadowPass).reused
    system.process(w, 0.0)
    assert renderer.find(ShadowPass).reused
    np.testing.assert_array_equal(renderer.read_hdr()[..., 0], first)
    w.component(w.entity("/box"), Transform).translation = (1.5, 0.6, 0.0)
    system = render_world(renderer, w)
    assert not renderer.find(ShadowPass).reused
    moved = renderer.read_hdr()[..., 0]
    assert (moved != first).mean() > 0.02, "the shadow moved with the box"
    system.process(w, 0.0)
    assert renderer.find(ShadowPass).reused
    w.component(w.entity("/sun"), Transform).rotation = light_toward((0.2, 1.0, 0.1))
    render_world(renderer, w)
    assert not renderer.find(ShadowPass).reused


def read_atlas(renderer: Renderer) -> np.ndarray:
    maps = renderer.find(ShadowPass).maps
    assert maps is not None
    w, h = maps.atlas.size
    return np.frombuffer(maps.atlas.read(), dtype=np.float32).reshape(h, w).copy()


def test_moving_one_caster_redraws_only_its_part_of_the_atlas(renderer: Renderer) -> None:
    """A second box moves: only the rectangles its old and new places cover are redrawn, and the
    atlas comes out exactly as a full redraw makes it."""
    from engine.components import Transform

    w = box_scene(settings=Shadows(resolution=256, cascades=2))
    w.materials["red"] = Material(diffuse_color=(0.6, 0.1, 0.1), roughness=0.8)  # its own draw (not batched)
    w.spawn("/box2", MeshRenderer("box", "red"), translation=(-1.5, 0.6, -1.0))
    render_world(renderer, w)
    full = renderer.find(ShadowPass).updated
    assert full == [(0, 0, 512, 512)]  # the first frame draws everything (2 cascades: a 2 x 2 atlas)
    w.component(w.entity("/box2"), Transform).translation = (-1.3, 0.6, -1.0)
    render_world(renderer, w)
    partial = renderer.find(ShadowPass).updated
    assert partial and not renderer.find(ShadowPass).reused
    assert sum(rw * rh for _, _, rw, rh in partial) < 0.25 * 512 * 512  # a small part of the atlas
    updated = read_atlas(renderer)
    renderer.find(ShadowPass).cache = False
    render_world(renderer, w)
    assert renderer.find(ShadowPass).updated == [(0, 0, 512, 512)]
    np.testing.assert_array_equal(updated, read_atlas(renderer))
    moved_back = read_atlas(renderer)
    renderer.find(ShadowPass).cache = True
    w.destroy(w.entity("/box2"))  # a caster removed: its place is cleared
    render_world(renderer, w)
    updated = renderer.find(ShadowPass).updated
    assert updated and sum(rw * rh for _, _, rw, rh in updated) < 0.25 * 512 * 512
    without = read_atlas(renderer)
    assert (without != moved_back).any()
    renderer.find(ShadowPass).cache = False
    render_world(renderer, w)
    np.testing.assert_array_equal(without, read_atlas(renderer))


def test_a_saved_shadow_shader_redraws_the_kept_atlas(gl_ctx: moderngl.Context, tmp_path: Path) -> None:
    """The atlas kept while nothing moves is drawn again when a shadow shader is saved (hot reload):
    a vertex shader that pushes every caster to the far plane leaves the floor unshadowed."""
    root = tmp_path / "shaders"
    shutil.copytree(shaders_dir(), root, ignore=shutil.ignore_patterns("__pycache__", "*.py"))
    library = ShaderLibrary(gl_ctx, root)
    r = Renderer(gl_ctx, SIZE, library)
    try:
        w = box_scene()
        system = render_world(r, w)
        shadowed = r.read_hdr()[..., 0].copy()
        assert (shadowed < 0.5).mean() > 0.02  # the box's shadow
        system.process(w, 0.0)
        assert r.find(ShadowPass).reused
        vertex = root / "shadows" / "shadow.vert"
        marker = "gl_Position = u_light_projection * world;"
        vertex.write_text(vertex.read_text().replace(marker, marker + "\n    gl_Position.z = gl_Position.w;"))
        assert library.invalidate([vertex]) == 1
        system.process(w, 0.0)
        shadow_pass = r.find(ShadowPass)
        assert shadow_pass.maps is not None
        assert not shadow_pass.reused and shadow_pass.updated == [(0, 0, *shadow_pass.maps.atlas.size)]
        np.testing.assert_array_equal(read_atlas(r), 1.0)
        lit = r.read_hdr()[..., 0]
        assert (lit < 0.5).mean() < 0.005, "no shadow is left"
        system.process(w, 0.0)
        assert r.find(ShadowPass).reused  # and kept again from then on
    finally:
        r.release()
        library.release()


# -- cut-out casters leave the lighting pass's textures alone -------------------------------------


def cut_out_scene(light: str, cast: bool) -> World:
    """A glossy green floor seen from 6 m above, lit by `light` (``sun``: from 45 degrees
    on the left, cascaded shadows; ``sphere``: a small sphere light 3 m up, its own shadow map),
    shadowed (`cast`) or not; a 1 m plate 1 m over the floor's right side, half of it cut out by
    an opacity texture, so that it and its shadow are on the right half of the frame only."""
    settings: list[object] = [Shadows(resolution=256, cascades=2)] if light == "sun" and cast else []
    w = camera_world((0.0, 6.0, 0.5), (0.0, 0.0, 0.0), Lighting(ambient=0.0, default_light=False), *settings,
                     camera=Camera(vertical_fov=0.9))
    w.textures["cut"] = TextureData(np.array([[[0], [255]]], dtype=np.uint8), srgb=False)
    opacity = TextureRef(texture="cut", channel="r", wrap_s="clamp", wrap_t="clamp")
    w.meshes["floor"] = geometry.plane(20.0)
    w.meshes["plate"] = geometry.plane(1.0)
    w.materials["floor"] = Material(diffuse_color=(0.2, 0.5, 0.1), roughness=0.4)
    w.materials["cut"] = Material(diffuse_color=(1.0, 1.0, 1.0), opacity_threshold=0.5, textures={"opacity": opacity})
    w.spawn("/floor", MeshRenderer("floor", "floor"))
    w.spawn("/plate", MeshRenderer("plate", "cut", double_sided=True), translation=(1.0, 1.0, 0.0),
            rotation=rotation_with_z((0.0, 0.0, 1.0)))
    if light == "sun":
        add_sun(w, (-1.0, 1.0, 0.0), illuminance=3.0)
    else:
        w.spawn("/bulb", LocalLight("sphere", intensity=2000.0, radius=0.02, shadows=cast), translation=(0.0, 3.0, 0.0))
    return w


@pytest.mark.parametrize("light", ["sun", "sphere"])
def test_a_cut_out_caster_changes_nothing_where_its_shadow_is_not(renderer: Renderer, light: str) -> None:
    """Shadows only take light away: where the cut-out plate's shadow does not fall (the floor's
    left half) the radiance is the same with and without shadows. The shadow pass alpha-tests the
    plate through its opacity map, bound with the materials' sampler object (mipmapped); left
    bound on that texture unit, it made the lighting pass's DFG table (no mipmaps) read 0, and
    the multi-scatter compensation, 1 + f0 (1 / (scale + bias) - 1), made the direct specular lobe
    of every dielectric about 400 times too bright (McUsd's sunlit grass: about 60 times)."""
    hdr = {}
    for cast in (False, True):
        render_world(renderer, cut_out_scene(light, cast))
        hdr[cast] = renderer.read_hdr()
    assert (renderer.find(ShadowPass) if light == "sun" else renderer.find(LocalShadowPass)).maps is not None
    left = hdr[False][:, : SIZE[0] // 2 - 4]
    assert left[..., 1].min() > 1e-3  # lit
    np.testing.assert_allclose(hdr[True][:, : SIZE[0] // 2 - 4], left, rtol=1e-2)
    right = slice(SIZE[0] // 2 + 8, None)
    assert (hdr[True][:, right, 1] <= hdr[False][:, right, 1] * 1.01 + 1e-6).all()  # never brighter
    assert (hdr[True][:, right, 1] < 0.5 * hdr[False][:, right, 1]).any()  # the plate's shadow is there
