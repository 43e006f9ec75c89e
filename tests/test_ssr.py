"""Screen-space reflections (engine/render/ssr.py, engine/render/history.py) on llvmpipe, 128x128.

The scenes are a mirror floor (white metal, roughness 0: E * compensation = 1, so the floor shows
exactly the radiance it reflects) under two emissive boxes, red and green, side by side, with no
other light: every radiance is known. The expected reflection is computed independently of the
GLSL, by numpy ray casting: through each floor pixel's centre, reflect the camera ray in the plane
y = 0 and intersect the boxes (slab test); the face it hits must face the camera and lie on screen.
"""

from __future__ import annotations

from collections.abc import Iterator

import moderngl
import numpy as np
import pytest
from render_helpers import camera_world, look_at, update_transforms

from engine import geometry
from engine.components import Camera, Lighting, Material, MeshRenderer, Transform
from engine.components.effects import IBL, SSR
from engine.render import lighting, ssr
from engine.render.history import HistoryPass
from engine.render.renderer import Renderer
from engine.render.shaders import ShaderLibrary
from engine.settings import SettingError, default_catalog, validate
from engine.settings import defines as settings_defines
from engine.systems.render import RenderSystem
from engine.world import World

SIZE = 128
RED = np.array([2.0, 0.5, 0.25])
GREEN = np.array([0.25, 1.5, 0.5])
#: (min corner, max corner, radiance) of the boxes.
BOXES = [
    (np.array([-1.0, 0.0, -0.5]), np.array([0.0, 1.0, 0.5]), RED),
    (np.array([0.0, 0.0, -0.5]), np.array([1.0, 1.0, 0.5]), GREEN),
]


@pytest.fixture(scope="module")
def shaders(gl_ctx: moderngl.Context) -> Iterator[ShaderLibrary]:
    library = ShaderLibrary(gl_ctx)
    yield library
    library.release()


@pytest.fixture
def renderer(gl_ctx: moderngl.Context, shaders: ShaderLibrary) -> Iterator[Renderer]:
    r = Renderer(gl_ctx, (SIZE, SIZE), shaders)
    yield r
    r.release()


def mirror_scene(
    eye: tuple[float, float, float],
    settings: SSR,
    ambient: float = 0.0,
    boxes: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = BOXES,
) -> World:
    w = camera_world(eye, (0, 0.4, 0), Lighting(ambient=ambient), IBL(), settings, camera=Camera(vertical_fov=0.8))
    w.meshes["plane"] = geometry.plane(40.0)
    w.materials["mirror"] = Material(diffuse_color=(1, 1, 1), metallic=1.0, roughness=0.0)
    w.spawn("/floor", MeshRenderer("plane", "mirror"))
    for i, (lo, hi, radiance) in enumerate(boxes):
        w.meshes[f"box{i}"] = geometry.box(tuple(hi - lo))
        w.materials[f"glow{i}"] = Material(diffuse_color=(0, 0, 0), emissive_color=tuple(radiance), roughness=1.0)
        w.spawn(f"/box{i}", MeshRenderer(f"box{i}", f"glow{i}"), translation=tuple((lo + hi) / 2))
    update_transforms(w)
    return w


def read_ssr(r: Renderer) -> np.ndarray:
    """(H, W, 4) float32 SSR buffer, row 0 at the top."""
    return r._read(ssr.REFLECTION, 4, np.float16).astype(np.float32)


def read_history(r: Renderer) -> np.ndarray:
    data = np.frombuffer(r.find(HistoryPass).texture.read(alignment=1), dtype=np.float16)
    return data.reshape(SIZE, SIZE, 4)[::-1].astype(np.float32)


def pixel_rays(view_projection: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(H, W, 3) origins and unit directions of the rays through the pixel centres, row 0 at the top."""
    inv = np.linalg.inv(view_projection)
    x = (np.arange(SIZE) + 0.5) / SIZE * 2 - 1
    y = 1 - (np.arange(SIZE) + 0.5) / SIZE * 2
    nx, ny = np.meshgrid(x, y)

    def unproject(z: float) -> np.ndarray:
        p = np.stack([nx, ny, np.full_like(nx, z), np.ones_like(nx)], axis=-1) @ inv.T
        return p[..., :3] / p[..., 3:]

    near, far = unproject(-1.0), unproject(1.0)
    d = far - near
    return near, d / np.linalg.norm(d, axis=-1, keepdims=True)


def expected_reflection(
    frame_vp: np.ndarray, camera: np.ndarray, boxes: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = BOXES
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """For each pixel (row 0 at the top): (H, W) index of the box the mirror image shows there (-1:
    none, or not the floor), (H, W, 3) the reflected directions and (H, W, 2) the screen uv (0..1,
    GL's bottom-left origin) of the point the reflected ray hits."""
    origin, d = pixel_rays(frame_vp)
    t_floor = -origin[..., 1] / np.where(d[..., 1] < -1e-6, d[..., 1], -1e-6)
    floor = origin + d * t_floor[..., None]
    direct_hit = np.full((SIZE, SIZE), np.inf)
    for lo, hi, _ in boxes:
        direct_hit = np.minimum(direct_hit, slab(origin, d, lo, hi)[0])
    on_floor = (d[..., 1] < -1e-6) & (t_floor < direct_hit)
    r = d * np.array([1.0, -1.0, 1.0])
    which = np.full((SIZE, SIZE), -1)
    best = np.full((SIZE, SIZE), np.inf)
    uv = np.zeros((SIZE, SIZE, 2))
    for i, (lo, hi, _) in enumerate(boxes):
        t, normal = slab(floor + r * 1e-4, r, lo, hi)
        p = floor + r * np.where(np.isfinite(t), t, 0.0)[..., None]
        clip = np.concatenate([p, np.ones_like(t)[..., None]], axis=-1) @ frame_vp.T
        with np.errstate(invalid="ignore", divide="ignore"):
            ndc = clip[..., :2] / clip[..., 3:]
        on_screen = (np.abs(ndc) < 1).all(axis=-1) & (clip[..., 3] > 0)
        facing = np.sum(normal * (camera - p), axis=-1) > 0
        ok = np.isfinite(t) & on_screen & facing & (t < best)
        which = np.where(ok, i, which)
        best = np.where(ok, t, best)
        uv = np.where(ok[..., None], ndc * 0.5 + 0.5, uv)
    return np.where(on_floor, which, -1), r, uv


def slab(o: np.ndarray, d: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Ray-box distance (inf: miss) and the normal of the face entered (Kay & Kajiya slab test)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        t0 = (lo - o) / d
        t1 = (hi - o) / d
    tmin = np.minimum(t0, t1)
    tmax = np.maximum(t0, t1)
    near = np.nanmax(tmin, axis=-1)
    far = np.nanmin(tmax, axis=-1)
    hit = (near <= far) & (near > 0)
    axis = np.argmax(tmin, axis=-1)
    normal = np.zeros(o.shape)
    sign = -np.sign(np.take_along_axis(d, axis[..., None], axis=-1))[..., 0]
    np.put_along_axis(normal, axis[..., None], sign[..., None], axis=-1)
    return np.where(hit, near, np.inf), normal


def grow(mask: np.ndarray, n: int = 1, diagonal: bool = False) -> np.ndarray:
    """`mask` dilated by `n` pixels (4-neighbourhood, or 8 with `diagonal`)."""
    out = mask.copy()
    for _ in range(n):
        m = out.copy()
        m[1:] |= out[:-1]
        m[:-1] |= out[1:]
        m[:, 1:] |= out[:, :-1]
        m[:, :-1] |= out[:, 1:]
        if diagonal:
            m[1:, 1:] |= out[:-1, :-1]
            m[1:, :-1] |= out[:-1, 1:]
            m[:-1, 1:] |= out[1:, :-1]
            m[:-1, :-1] |= out[1:, 1:]
        out = m
    return out


def shrink(mask: np.ndarray, n: int = 1) -> np.ndarray:
    return ~grow(~mask, n)


def two_frames(renderer: Renderer, world: World, move_to: tuple[float, float, float] | None = None) -> RenderSystem:
    system = RenderSystem(renderer)
    system.process(world, 0.0)
    if move_to is not None:
        camera = world.entity("/camera")
        assert camera is not None
        t = world.component(camera, Transform)
        t.translation = move_to
        t.rotation = look_at(move_to, (0, 0.4, 0))
        update_transforms(world)
    system.process(world, 0.0)
    return system


def assert_mirror_image(renderer: Renderer, system: RenderSystem) -> None:
    frame = system.last_frame
    assert frame is not None
    which, _, _ = expected_reflection(frame.view_projection, frame.camera_position)
    buffer = read_ssr(renderer)
    assert np.isfinite(buffer).all()
    got = buffer[..., 3] > 0.5
    expected = which >= 0
    assert expected.sum() > 300, "the scene shows a reflection"
    # The outline within 1 px: nothing found outside the expected image grown by a pixel (no
    # reflection where the ray leaves the screen or misses), everything found inside it shrunk by one.
    # At the boxes' feet, within 2 px of their silhouette, the image touches the object and the
    # depth buffer's half-pixel silhouette steps are mirrored at a grazing angle: 3 px are allowed
    # there (it concerns 1 to 3 corner pixels of the 1000 in these scenes).
    boxes = renderer.read_gbuffer()["rt1"][..., 3] < 0.5
    allowed = grow(expected, 1, diagonal=True) | (grow(expected, 3, diagonal=True) & grow(boxes, 2, diagonal=True))
    extra = got & ~allowed
    assert not extra.any(), f"{extra.sum()} pixels reflect what is not there: {np.argwhere(extra)[:5].tolist()}"
    missed = ~got & shrink(expected)
    assert not missed.any(), f"{missed.sum()} pixels miss the reflection: {np.argwhere(missed)[:5].tolist()}"
    assert (buffer[~allowed, 3] == 0).all()
    hdr = renderer.read_hdr()
    for i, (_lo, _hi, radiance) in enumerate(BOXES):
        inner = shrink(which == i, 2)
        assert inner.sum() > 50
        # The colour within 5 %, in the lit frame (the SSR radiance is the specular radiance).
        np.testing.assert_allclose(hdr[inner], np.broadcast_to(radiance, hdr[inner].shape), rtol=0.05)
    # Where nothing is reflected the floor shows the environment: black here.
    floor_only = ~allowed & (renderer.read_gbuffer()["rt1"][..., 3] > 0.99)
    assert floor_only.sum() > 1000
    np.testing.assert_allclose(hdr[floor_only], 0.0, atol=1e-3)


# -- tests --------------------------------------------------------------------------------------


def test_mirror_floor_reflects_the_boxes_at_stride_1(renderer: Renderer) -> None:
    world = mirror_scene((0.3, 1.5, 5.0), SSR(half_res=False, stride=1, refine_steps=0, fade_edge=0.0, max_steps=256))
    assert_mirror_image(renderer, two_frames(renderer, world))


def test_mirror_floor_reflects_the_boxes_at_stride_8_with_refinement(renderer: Renderer) -> None:
    world = mirror_scene((0.3, 1.5, 5.0), SSR(half_res=False, stride=8, refine_steps=4, jitter=1.0, fade_edge=0.0))
    assert_mirror_image(renderer, two_frames(renderer, world))


def test_reflection_is_reprojected_when_the_camera_moves(renderer: Renderer) -> None:
    world = mirror_scene((-0.6, 1.4, 5.0), SSR(half_res=False, stride=2, refine_steps=4, fade_edge=0.0))
    system = two_frames(renderer, world, move_to=(0.8, 1.7, 4.6))
    frame = system.last_frame
    assert frame is not None and frame.previous_view_projection is not None
    assert not np.allclose(frame.previous_view_projection, frame.view_projection)
    assert_mirror_image(renderer, system)


def test_without_reprojection_the_moved_reflection_would_be_wrong(renderer: Renderer) -> None:
    """The check above can fail: reading the history with this frame's matrices (no reprojection)
    puts the colour boundary between the boxes pixels away from where the mirror image has it."""
    world = mirror_scene((-0.6, 1.4, 5.0), SSR(half_res=False, stride=2, refine_steps=4, fade_edge=0.0))
    system = RenderSystem(renderer)
    system.process(world, 0.0)
    camera = world.entity("/camera")
    assert camera is not None
    t = world.component(camera, Transform)
    t.translation = (0.8, 1.7, 4.6)
    t.rotation = look_at((0.8, 1.7, 4.6), (0, 0.4, 0))
    update_transforms(world)
    frame = system.extract(world)
    frame.previous_view_projection = frame.view_projection  # the mistake: no reprojection
    renderer.render(frame)
    which, _, _ = expected_reflection(frame.view_projection, frame.camera_position)
    hdr = renderer.read_hdr()
    red = shrink(which == 0, 2)
    assert np.abs(hdr[red] - RED).max(axis=-1).max() > 0.5


def test_first_frame_and_camera_cut_fall_back_to_the_environment(renderer: Renderer) -> None:
    world = mirror_scene((0.3, 1.5, 5.0), SSR(half_res=False), ambient=0.5)
    system = RenderSystem(renderer)
    system.process(world, 0.0)
    assert system.last_frame is not None and system.last_frame.previous_view_projection is None
    assert (read_ssr(renderer) == 0).all()
    first = renderer.read_hdr()
    camera = world.entity("/camera")
    assert camera is not None
    world.remove_component(camera, SSR)
    system.process(world, 0.0)
    np.testing.assert_array_equal(first, renderer.read_hdr())  # exactly the frame without SSR
    world.add_component(camera, SSR(half_res=False))
    system.process(world, 0.0)  # history off while SSR was off: the environment again
    assert (read_ssr(renderer) == 0).all()
    system.process(world, 0.0)
    assert read_ssr(renderer)[..., 3].max() > 0.9
    # A cut to another camera: no history for it.
    other = world.spawn(
        "/other",
        Camera(vertical_fov=0.8),
        SSR(half_res=False),
        translation=(0.2, 1.5, 5.0),
        rotation=look_at((0.2, 1.5, 5.0), (0, 0.4, 0)),
    )
    world.active_camera = other
    update_transforms(world)
    system.process(world, 0.0)
    assert (read_ssr(renderer) == 0).all()
    # A resize: none either.
    renderer.resize(96, 96)
    system.process(world, 0.0)
    assert system.last_frame is not None and system.last_frame.previous_view_projection is None
    assert (renderer._read(ssr.REFLECTION, 4, np.float16) == 0).all()


def test_reflection_fades_to_zero_at_the_screen_edge(renderer: Renderer) -> None:
    wide = [(np.array([-8.0, 0.0, -0.5]), np.array([0.0, 1.0, 0.5]), RED)]
    world = mirror_scene((0.3, 1.5, 5.0), SSR(half_res=False, stride=1, fade_edge=0.1, max_steps=256), boxes=wide)
    system = two_frames(renderer, world)
    frame = system.last_frame
    assert frame is not None
    which, _, uv = expected_reflection(frame.view_projection, frame.camera_position, wide)
    confidence = read_ssr(renderer)[..., 3]
    inner = shrink(which >= 0, 2)
    near_edge = inner.copy()
    near_edge[:, 24:] = False
    assert near_edge.sum() > 50, "the reflection reaches the left edge"
    # The weight of each hit: its distance to the nearest screen edge over fade_edge (the hit's
    # pixel centre: within half a pixel, 0.04 of the weight).
    edge = np.minimum(np.minimum(uv[..., 0], 1 - uv[..., 0]), np.minimum(uv[..., 1], 1 - uv[..., 1]))
    expected = np.clip(edge / 0.1, 0.0, 1.0)
    np.testing.assert_allclose(confidence[near_edge], expected[near_edge], atol=0.045)
    assert confidence[near_edge].max() > 0.95
    at_edge = (which >= 0) & (edge < 0.5 / SIZE)  # hits within half a pixel of the edge
    assert at_edge.sum() >= 2 and (confidence[at_edge] < 0.05).all()
    # Where the mirror image is off screen, nothing: the environment.
    off = ~grow(which >= 0, 1, diagonal=True)
    assert (confidence[off] == 0).all()


def test_reflection_fades_for_rays_toward_the_camera(renderer: Renderer) -> None:
    """From high above, the floor's mirror rays lean toward the camera (cosine with the direction
    to the camera -cos(2 elevation) > 0) yet still hit the boxes' front faces: the weight is
    1 - cosine / fade_facing, clamped."""
    eye = (0.2, 4.0, 2.6)
    weights = {}
    for fade in (0.0, 1.0, 0.5):
        world = mirror_scene(eye, SSR(half_res=False, stride=1, fade_edge=0.0, fade_facing=fade, max_steps=256))
        system = two_frames(renderer, world)
        weights[fade] = read_ssr(renderer)[..., 3]
    frame = system.last_frame
    assert frame is not None
    which, r, _ = expected_reflection(frame.view_projection, frame.camera_position)
    origin, d = pixel_rays(frame.view_projection)
    cosine = np.sum(r * -d, axis=-1)  # reflected ray . direction toward the camera
    seen = shrink(which >= 0, 2) & (weights[0.0] > 0.99)
    assert seen.sum() > 100
    assert (cosine[seen] > 0.2).all()
    np.testing.assert_allclose(weights[1.0][seen], 1.0 - cosine[seen], atol=0.02)
    np.testing.assert_allclose(weights[0.5][seen], np.clip(1.0 - cosine[seen] / 0.5, 0, 1), atol=0.02)


def test_no_nan_or_inf_and_a_nan_in_the_history_does_not_spread(renderer: Renderer) -> None:
    world = mirror_scene((0.3, 1.5, 5.0), SSR(half_res=False), ambient=0.3)
    system = RenderSystem(renderer)
    system.process(world, 0.0)
    poisoned = np.zeros((SIZE, SIZE, 4), dtype=np.float16)
    poisoned[::3, ::3] = np.nan
    poisoned[1::3, 1::3] = np.inf
    history = renderer.find(HistoryPass).texture
    history.write(poisoned.tobytes())
    history.build_mipmaps()  # the NaNs reach every level
    system.process(world, 0.0)
    buffer = read_ssr(renderer)
    assert np.isfinite(buffer).all()
    assert np.isfinite(renderer.read_hdr()).all()
    assert np.isfinite(read_history(renderer)).all()
    system.process(world, 0.0)
    assert np.isfinite(read_ssr(renderer)).all()
    assert read_ssr(renderer)[..., 3].max() > 0.9


def test_stride_8_with_refinement_finds_the_stride_1_hits(renderer: Renderer) -> None:
    buffers = {}
    for stride, refine in ((1, 0), (8, 4)):
        settings = SSR(half_res=False, stride=stride, refine_steps=refine, jitter=1.0, fade_edge=0.0)
        world = mirror_scene((0.3, 1.5, 5.0), settings)
        two_frames(renderer, world)
        buffers[stride] = read_ssr(renderer)
    a = buffers[1][..., 3] > 0.5
    b = buffers[8][..., 3] > 0.5
    assert not (b & ~grow(a)).any() and not (a & ~grow(b)).any()
    both = shrink(a) & shrink(b)
    assert np.abs(buffers[1][both, :3] - buffers[8][both, :3]).mean() < 0.02


def test_debug_views_show_the_buffer_and_keep_the_lit_history(renderer: Renderer) -> None:
    world = mirror_scene((0.3, 1.5, 5.0), SSR(half_res=False, stride=2, fade_edge=0.0))
    camera = world.entity("/camera")
    assert camera is not None
    world.component(camera, Lighting).view = "ssr_confidence"
    system = two_frames(renderer, world)
    buffer = read_ssr(renderer)
    np.testing.assert_allclose(renderer.read_ldr()[..., 0] / 255.0, buffer[..., 3], atol=1 / 255 + 1e-3)
    world.component(camera, Lighting).view = "ssr"
    system.process(world, 0.0)
    buffer = read_ssr(renderer)
    np.testing.assert_allclose(renderer.read_hdr(), buffer[..., :3] * buffer[..., 3:], atol=2e-3)
    assert (renderer.read_hdr()[buffer[..., 3] > 0.99] > 0.2).all()


def test_stochastic_mode_on_a_mirror_matches_the_mirror_ray(renderer: Renderer) -> None:
    world = mirror_scene((0.3, 1.5, 5.0), SSR(half_res=False, mode="stochastic", rays=4, stride=2, fade_edge=0.0))
    system = two_frames(renderer, world)
    frame = system.last_frame
    assert frame is not None
    which, _, _ = expected_reflection(frame.view_projection, frame.camera_position)
    hdr = renderer.read_hdr()
    inner = shrink(which == 0, 2)
    error = np.abs(hdr[inner] - RED).max(axis=-1) / RED.max()
    assert error.mean() < 0.01 and np.mean(error < 0.05) > 0.99


def test_glossy_reflection_reads_a_coarser_mip_farther_from_the_contact(renderer: Renderer) -> None:
    """Roughness 0.3: the reflected red-green boundary is sharp at the boxes' feet and blurred far
    from them (the footprint of the GGX lobe grows with the distance to the hit); at roughness 0 it
    is sharp everywhere."""
    widths = {}
    for roughness in (0.0, 0.3):
        world = mirror_scene((0.3, 1.5, 5.0), SSR(half_res=False, stride=1, fade_edge=0.0, max_steps=256))
        world.materials["mirror"].roughness = roughness
        system = two_frames(renderer, world)
        frame = system.last_frame
        assert frame is not None
        which, _, _ = expected_reflection(frame.view_projection, frame.camera_position)
        buffer = read_ssr(renderer)
        assert np.isfinite(buffer).all()
        rows = np.nonzero(((which == 0).sum(axis=1) > 10) & ((which == 1).sum(axis=1) > 10))[0]
        near, far = rows[2], rows[-3]
        red_share = (buffer[..., 0] - GREEN[0]) / (RED[0] - GREEN[0])  # 1 red, 0 green
        widths[roughness] = [int(((red_share[row] > 0.1) & (red_share[row] < 0.9)).sum()) for row in (near, far)]
    assert max(widths[0.0]) <= 1, widths
    near_width, far_width = widths[0.3]
    assert near_width <= 5 and far_width >= 3 * near_width, widths


# -- settings ----------------------------------------------------------------------------------


def test_ssr_is_a_default_effect_with_checked_settings() -> None:
    catalog = default_catalog()
    assert catalog.types["ssr"] is SSR
    assert any(isinstance(c, SSR) and c.enabled for c in catalog.defaults())
    assert ssr.REFLECTION == lighting.SCREEN_REFLECTIONS
    d = settings_defines(SSR(mode="stochastic", rays=32, max_steps=64, refine_steps=3))
    assert d["MODE"] == "MODE_STOCHASTIC" and d["RAYS"] == 32 and d["MAX_STEPS"] == 64 and d["REFINE_STEPS"] == 3
    bad_settings = ({"mode": "hiz"}, {"tracer": "cone"}, {"stride": 0.5}, {"thickness": 0})
    for bad in (*bad_settings, {"max_roughness": 0.2, "fade_roughness": 0.3}):
        with pytest.raises(SettingError, match="SSR"):
            SSR(**bad)  # type: ignore[arg-type]
    components: dict[type, object] = {}
    catalog.apply(components, [catalog.parse_override("ssr.stride=8")])
    assert isinstance(components[SSR], SSR) and components[SSR].stride == 8.0
    views = {name: view for view in ssr.SSRPass.views for name in (view.name, *view.aliases)}
    for view in ("ssr", "ssr-confidence", "ssr_confidence"):
        assert view in catalog.sets["views"]
    assert views["ssr_confidence"].raw and not views["ssr"].raw


def test_usd_authors_ssr_settings(tmp_path) -> None:
    from engine.scene import load_scene

    path = tmp_path / "scene.usda"
    path.write_text(
        '#usda 1.0\n(\n    upAxis = "Y"\n)\n\ndef Camera "Camera"\n{\n'
        "    custom float engine:ssr:stride = 8\n    custom int engine:ssr:refine_steps = 2\n}\n"
    )
    world = World("ssr-usd-test")
    try:
        load_scene(path, world)
        camera = world.entity("/Camera")
        assert camera is not None
        settings = world.component(camera, SSR)
        assert settings.stride == 8.0 and settings.refine_steps == 2
    finally:
        world.close()


# -- temporal accumulation of the stochastic mode ------------------------------------------------

TEMPORAL_SIZE = 64
#: SSR.temporal_clip default.
CLIP = SSR().temporal_clip


def glossy_scene(settings: SSR, red_at: float = -0.5) -> World:
    """The mirror scene at roughness 0.25, its red box centred at x = `red_at`."""
    lo, hi, radiance = BOXES[0]
    shift = np.array([red_at + 0.5, 0.0, 0.0])
    world = mirror_scene((0.3, 1.5, 5.0), settings, boxes=[(lo + shift, hi + shift, radiance), BOXES[1]])
    world.materials["mirror"].roughness = 0.25
    return world


def premultiplied(r: Renderer) -> np.ndarray:
    b = read_ssr(r)
    return b[..., :3] * b[..., 3:]


def relative_error(got: np.ndarray, reference: np.ndarray, mask: np.ndarray) -> float:
    return float(np.abs(got[mask] - reference[mask]).mean() / np.abs(reference[mask]).mean())


def move_red_box(world: World, x: float) -> None:
    box = world.entity("/box0")
    assert box is not None
    t = world.component(box, Transform)
    t.translation = (x, t.translation[1], t.translation[2])
    update_transforms(world)


@pytest.fixture
def small_renderer(gl_ctx: moderngl.Context, shaders: ShaderLibrary) -> Iterator[Renderer]:
    r = Renderer(gl_ctx, (TEMPORAL_SIZE, TEMPORAL_SIZE), shaders)
    yield r
    r.release()


def frames(renderer: Renderer, world: World, n: int, system: RenderSystem | None = None) -> RenderSystem:
    system = system or RenderSystem(renderer)
    for _ in range(n):
        system.process(world, 0.0)
    return system


def test_temporal_accumulation_converges_toward_the_512_ray_reference(small_renderer: Renderer) -> None:
    # At full resolution: the temporal path against the brute-force trace, pixel for pixel.
    trace = {"stride": 2.0, "max_steps": 48, "fade_edge": 0.0, "mode": "stochastic", "half_res": False}
    frames(small_renderer, glossy_scene(SSR(rays=512, temporal=False, **trace)), 2)
    reference = premultiplied(small_renderer)
    mask = reference.max(axis=-1) > 0.05
    assert mask.sum() > 100, "the floor reflects the boxes"
    frames(small_renderer, glossy_scene(SSR(rays=2, temporal=False, **trace)), 2)
    single = relative_error(premultiplied(small_renderer), reference, mask)
    world = glossy_scene(SSR(rays=2, temporal=True, **trace))
    system = frames(small_renderer, world, 24)
    accumulated = relative_error(premultiplied(small_renderer), reference, mask)
    assert np.isfinite(read_ssr(small_renderer)).all()
    assert accumulated < 0.5 * single, (single, accumulated)
    # The box moves by half its width: two frames later (one for the lit history to show it), the
    # clipped accumulation is within 1.5x a single frame's error of the new reference (the stale
    # reflection does not linger); without the clip (100 sigma) it still shows the old reflection.
    move_red_box(world, -1.0)
    errors = {}
    for clip in (CLIP, 100.0):
        if clip != CLIP:
            world = glossy_scene(SSR(rays=2, temporal=True, temporal_clip=clip, **trace))
            system = frames(small_renderer, world, 24)
            move_red_box(world, -1.0)
        frames(small_renderer, world, 2, system)
        errors[clip] = premultiplied(small_renderer)
    frames(small_renderer, glossy_scene(SSR(rays=512, temporal=False, **trace), red_at=-1.0), 2)
    moved = premultiplied(small_renderer)
    changed = mask | (moved.max(axis=-1) > 0.05)
    clipped = relative_error(errors[CLIP], moved, changed)
    assert clipped < 1.5 * single, (single, clipped)
    # Where the reflection changed, the unclipped accumulation still shows most of the old one.
    stale = np.abs(moved - reference).max(axis=-1) > 0.25
    assert stale.sum() > 30
    clipped_stale = relative_error(errors[CLIP], moved, stale)
    unclipped_stale = relative_error(errors[100.0], moved, stale)
    assert unclipped_stale > 1.75 * clipped_stale, (clipped_stale, unclipped_stale)


def test_temporal_settings_are_checked_and_only_apply_to_the_stochastic_mode() -> None:
    assert ssr.temporal(SSR(mode="stochastic")) and not ssr.temporal(SSR()) and not ssr.temporal(
        SSR(mode="stochastic", temporal=False)
    )
    assert ssr.blend_weight(0.1, 0) == 1.0 and ssr.blend_weight(0.1, 3) == 0.25 and ssr.blend_weight(0.1, 50) == 0.1
    for bad in ({"temporal_alpha": 0.0}, {"temporal_alpha": 1.5}, {"temporal_clip": 0.0}):
        settings = SSR()
        for name, value in bad.items():
            setattr(settings, name, value)
        with pytest.raises(SettingError, match="SSR.temporal"):
            validate(settings)


def test_hiz_tracer_reflects_the_boxes_like_the_stride_1_dda(renderer: Renderer) -> None:
    buffers = {}
    for tracer in ("dda", "hiz"):
        settings = SSR(
            half_res=False, tracer=tracer, stride=1, refine_steps=0, jitter=0.0, fade_edge=0.0, max_steps=256
        )
        system = two_frames(renderer, mirror_scene((0.3, 1.5, 5.0), settings))
        assert_mirror_image(renderer, system)
        buffers[tracer] = read_ssr(renderer)
    dda, hiz = (buffers[k][..., 3] > 0.5 for k in ("dda", "hiz"))
    assert (dda != hiz).sum() <= 2, np.argwhere(dda != hiz).tolist()
    both = dda & hiz
    assert np.abs(buffers["dda"][both, :3] - buffers["hiz"][both, :3]).max() < 0.02
    # It skips open space: with 32 iterations it finds every hit, where the DDA's 32 one-pixel
    # steps stop short of the far half of the reflection.
    found = {}
    for tracer in ("dda", "hiz"):
        settings = SSR(
            half_res=False, tracer=tracer, stride=1, refine_steps=0, jitter=0.0, fade_edge=0.0, fade_steps=0.0,
            max_steps=32,
        )
        two_frames(renderer, mirror_scene((0.3, 1.5, 5.0), settings))
        found[tracer] = read_ssr(renderer)[..., 3] > 0.5
    assert (found["hiz"] == dda).all()
    assert found["dda"].sum() < 0.6 * dda.sum()


def test_temporal_accumulation_restarts_after_a_resize(small_renderer: Renderer) -> None:
    world = glossy_scene(SSR(half_res=False, mode="stochastic", rays=2, stride=2, max_steps=48, fade_edge=0.0))
    system = frames(small_renderer, world, 4)
    assert read_ssr(small_renderer)[..., 3].max() > 0.5
    small_renderer.resize(48, 48)
    system.process(world, 0.0)
    assert (small_renderer._read(ssr.REFLECTION, 4, np.float16) == 0).all()  # no history: nothing
    system.process(world, 0.0)  # the first frame with history is the accumulation's first
    buffer = small_renderer._read(ssr.REFLECTION, 4, np.float16).astype(np.float32)
    raw = small_renderer._read(ssr.RAW, 4, np.float16).astype(np.float32)
    assert np.isfinite(buffer).all() and buffer[..., 3].max() > 0.5
    np.testing.assert_allclose(buffer[..., 3], raw[..., 3], atol=2e-3)


def test_hiz_at_the_default_stride_finds_the_dda_hits(renderer: Renderer) -> None:
    # The Hi-Z march is the strided DDA that skips the steps the min-depth pyramid proves empty:
    # at the default stride, jitter and refinement its hits are the DDA's (the same MAX_STEPS of
    # reach here: the DDA's reach covers the reflection in this scene).
    buffers = {}
    for tracer in ("dda", "hiz"):
        settings = SSR(half_res=False, tracer=tracer, fade_edge=0.0, max_steps=128)
        two_frames(renderer, mirror_scene((0.3, 1.5, 5.0), settings))
        buffers[tracer] = read_ssr(renderer)
    dda, hiz = (buffers[k][..., 3] > 0 for k in ("dda", "hiz"))
    assert dda.sum() > 300
    assert (dda != hiz).sum() <= 2, np.argwhere(dda != hiz).tolist()
    assert np.abs(buffers["dda"][dda & hiz] - buffers["hiz"][dda & hiz]).max() < 0.02


def test_half_resolution_trace_resolves_the_mirror_image(renderer: Renderer) -> None:
    # One ray per 2 x 2 block, resolved per pixel from the four nearest rays: the reflection's
    # outline within 2 px of the exact one, its colours those of the boxes, and nothing leaks onto
    # the boxes themselves (rough, not traced) or onto floor that reflects nothing.
    settings = SSR(half_res=True, fade_edge=0.0, max_steps=128)
    system = two_frames(renderer, mirror_scene((0.3, 1.5, 5.0), settings))
    frame = system.last_frame
    assert frame is not None
    which, _, _ = expected_reflection(frame.view_projection, frame.camera_position)
    buffer = read_ssr(renderer)
    assert np.isfinite(buffer).all()
    got = buffer[..., 3] > 0.5
    expected = which >= 0
    boxes = renderer.read_gbuffer()["rt1"][..., 3] < 0.5
    allowed = grow(expected, 2, diagonal=True) | (grow(expected, 3, diagonal=True) & grow(boxes, 2, diagonal=True))
    assert not (got & ~allowed).any(), np.argwhere(got & ~allowed)[:5].tolist()
    missed = ~got & shrink(expected, 2)
    assert not missed.any(), np.argwhere(missed)[:5].tolist()
    assert (buffer[boxes, 3] == 0).all(), "the boxes are too rough to trace"
    hdr = renderer.read_hdr()
    for i, (_lo, _hi, radiance) in enumerate(BOXES):
        inner = shrink(which == i, 3)
        assert inner.sum() > 40
        np.testing.assert_allclose(hdr[inner], np.broadcast_to(radiance, hdr[inner].shape), rtol=0.05)
    floor_only = ~allowed & ~boxes
    assert floor_only.sum() > 1000
    np.testing.assert_allclose(hdr[floor_only], 0.0, atol=1e-3)
    # Against the full-resolution trace: the same reflection, but for its outline.
    two_frames(renderer, mirror_scene((0.3, 1.5, 5.0), SSR(half_res=False, fade_edge=0.0, max_steps=128)))
    full = read_ssr(renderer)[..., 3] > 0.5
    assert ((full != got) & shrink(expected, 2)).sum() == 0
    assert (full != got).sum() < 0.1 * expected.sum()


def test_a_moving_object_is_reflected_where_it_was_in_the_history(renderer: Renderer) -> None:
    # The camera stays; the red box, alone (so no part of it was hidden last frame), moves left by
    # 0.6 m between the two frames. Where the mirror now shows the box but showed nothing last
    # frame, the history has the box only where it was: the hit pixel's motion vector
    # (gbuffer.MOTION) finds it there. Reprojecting by the camera alone would read last frame's
    # image at the same place: the black background.
    settings = SSR(half_res=False, stride=1, refine_steps=0, fade_edge=0.0, max_steps=256)
    world = mirror_scene((0.3, 1.5, 5.0), settings, boxes=BOXES[:1])
    system = RenderSystem(renderer)
    system.process(world, 0.0)
    frame = system.last_frame
    assert frame is not None
    before, _, _ = expected_reflection(frame.view_projection, frame.camera_position, BOXES[:1])
    box = world.entity("/box0")
    assert box is not None
    lo, hi, radiance = BOXES[0]
    shift = np.array([-0.6, 0.0, 0.0])
    world.component(box, Transform).translation = tuple((lo + hi) / 2 + shift)
    update_transforms(world)
    system.process(world, 0.0)
    moved = [(lo + shift, hi + shift, radiance)]
    after, _, _ = expected_reflection(frame.view_projection, frame.camera_position, moved)
    newly_red = shrink(after == 0, 2) & (before != 0)
    assert newly_red.sum() > 30, "the moved box shows where it did not"
    buffer = read_ssr(renderer)
    assert (buffer[newly_red, 3] > 0.5).all()
    np.testing.assert_allclose(buffer[newly_red, :3], np.broadcast_to(RED, (int(newly_red.sum()), 3)), rtol=0.05)


def test_reuse_traces_a_quarter_and_keeps_the_half_resolution_image(renderer: Renderer) -> None:
    # With reuse each frame traces one pixel of every 2 x 2 block of the half-resolution grid and
    # takes the others from the previous frame where their surface was. On a still view, after the
    # four phases, the reflection is the one the whole grid traced each frame gives. While the
    # camera moves (here 1.4 degrees of turn a frame at the boxes, beyond what a mirror's
    # reflection may be reused over), only this frame's quarter of the rays resolves it: the
    # outline within 4 px (a traced ray per 4 x 4 pixels), the colours within 5 %, and no ghost
    # of the previous frames' reflection.
    buffers = {}
    for reuse in (False, True):
        system = RenderSystem(renderer)
        world = mirror_scene((0.3, 1.5, 5.0), SSR(half_res=True, reuse=reuse, fade_edge=0.0, max_steps=128))
        for _ in range(7):
            system.process(world, 0.0)
        buffers[reuse] = read_ssr(renderer)
    whole, reused = (buffers[k][..., 3] > 0.5 for k in (False, True))
    assert whole.sum() > 300
    assert (whole != reused).sum() <= 0.02 * whole.sum(), np.argwhere(whole != reused)[:5].tolist()
    both = whole & reused
    np.testing.assert_allclose(buffers[True][both, :3], buffers[False][both, :3], rtol=0.05, atol=0.02)
    assert renderer.find(ssr.SSRPass).reuse_frames == 5  # frames 3 to 7 reused (1: no history; 2: whole)

    world = mirror_scene((-0.3, 1.4, 5.0), SSR(half_res=True, reuse=True, fade_edge=0.0, max_steps=128))
    system = RenderSystem(renderer)
    camera = world.entity("/camera")
    assert camera is not None
    for step in range(6):
        eye = (-0.3 + 0.12 * step, 1.4 + 0.02 * step, 5.0)
        t = world.component(camera, Transform)
        t.translation = eye
        t.rotation = look_at(eye, (0, 0.4, 0))
        update_transforms(world)
        system.process(world, 0.0)
    frame = system.last_frame
    assert frame is not None
    which, _, _ = expected_reflection(frame.view_projection, frame.camera_position)
    buffer = read_ssr(renderer)
    got = buffer[..., 3] > 0.5
    expected = which >= 0
    boxes = renderer.read_gbuffer()["rt1"][..., 3] < 0.5
    allowed = grow(expected, 4, diagonal=True)
    assert not (got & ~allowed).any(), np.argwhere(got & ~allowed)[:5].tolist()
    assert not (~got & shrink(expected, 4)).any(), np.argwhere(~got & shrink(expected, 4))[:5].tolist()
    assert (buffer[~allowed & ~boxes, 3] == 0).all()
    hdr = renderer.read_hdr()
    for i, (_lo, _hi, radiance) in enumerate(BOXES):
        inner = shrink(which == i, 4)
        assert inner.sum() > 30
        np.testing.assert_allclose(hdr[inner], np.broadcast_to(radiance, hdr[inner].shape), rtol=0.05)
