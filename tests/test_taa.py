"""Temporal anti-aliasing (engine/render/taa.py) and the G-buffer's motion vectors, on llvmpipe.

The edge test draws a white emissive quad over black with nothing else lit, so the HDR values are
exactly 0 and 1, and compares the resolve after a whole jitter cycle with the exact coverage of
each pixel by the quad (the unit square clipped by the projected edge, computed here in pixel space)
and with the exact average of the 16 jittered samples (what the running mean must converge to).
Motion vectors are compared with the screen delta of the same points projected by both frames'
matrices.
"""

from __future__ import annotations

import math
from collections.abc import Iterator

import moderngl
import numpy as np
import pytest
from pyglm import glm
from render_helpers import camera_world, update_transforms

from engine import geometry
from engine.components import Camera, Lighting, Material, MeshRenderer, Transform
from engine.components.effects import TAA
from engine.render import taa
from engine.render.frame import FrameData
from engine.render.renderer import Renderer
from engine.render.shaders import ShaderLibrary
from engine.systems.render import RenderSystem
from engine.world import World

SIZE = 64
#: The quad's edge turns by this much about the view axis (radians): a slanted edge.
ANGLE = 0.3


@pytest.fixture
def renderer(gl_ctx: moderngl.Context, shaders: ShaderLibrary) -> Iterator[Renderer]:
    r = Renderer(gl_ctx, (SIZE, SIZE), shaders)
    yield r
    r.release()


def edge_world(*settings: object, angle: float = ANGLE) -> World:
    """A camera 4 m above a white emissive quad (20 m wide, so only one edge is in view) whose edge
    crosses the view slanted by `angle`; nothing else is lit."""
    w = camera_world((0, 4, 0), (0, 0, 0), Lighting(ambient=0.0, default_light=False), *settings,
                     camera=Camera(vertical_fov=0.5))
    w.meshes["plane"] = geometry.plane(20.0)
    w.materials["white"] = Material(diffuse_color=(0, 0, 0), emissive_color=(1, 1, 1))
    c, s = math.cos(angle), math.sin(angle)
    w.spawn("/quad", MeshRenderer("plane", "white"), translation=(10.0 * c + 0.1, 0, -10.0 * s),
            rotation=glm.angleAxis(angle, glm.vec3(0, 1, 0)))
    return w


def run(system: RenderSystem, world: World, frames: int) -> None:
    for _ in range(frames):
        update_transforms(world)
        system.process(world, 1 / 60)


def to_pixels(frame: FrameData, points: np.ndarray) -> np.ndarray:
    """(N, 2) pixel coordinates (x right, y DOWN from the top-left corner) of world `points` (N, 3)."""
    clip = np.c_[points, np.ones(len(points))] @ frame.view_projection.T
    ndc = clip[:, :2] / clip[:, 3:]
    return np.c_[(ndc[:, 0] * 0.5 + 0.5) * SIZE, (0.5 - ndc[:, 1] * 0.5) * SIZE]


def edge_line(frame: FrameData, world: World) -> np.ndarray:
    """(a, b, c): the quad is where a x + b y + c > 0, in pixel coordinates (to_pixels)."""
    quad = world.transforms.world_matrix(world.component(world.entity("/quad"), Transform).row)
    local = np.array([[-10.0, 0, -10.0, 1], [-10.0, 0, 10.0, 1], [0.0, 0, 0, 1]])
    p0, p1, inside = to_pixels(frame, (local @ quad.T)[:, :3])
    a, b = p1[1] - p0[1], p0[0] - p1[0]
    c = -(a * p0[0] + b * p0[1])
    sign = 1.0 if a * inside[0] + b * inside[1] + c > 0 else -1.0
    return sign * np.array([a, b, c])


def coverage(line: np.ndarray) -> np.ndarray:
    """(SIZE, SIZE) exact area of each pixel square inside the half-plane `line` (row 0 at the top)."""
    a, b, c = line
    out = np.zeros((SIZE, SIZE))
    for row in range(SIZE):
        for col in range(SIZE):
            polygon = [(col, row), (col + 1, row), (col + 1, row + 1), (col, row + 1)]
            clipped = []
            for (x0, y0), (x1, y1) in zip(polygon, polygon[1:] + polygon[:1], strict=True):
                d0, d1 = a * x0 + b * y0 + c, a * x1 + b * y1 + c
                if d0 >= 0:
                    clipped.append((x0, y0))
                if (d0 >= 0) != (d1 >= 0):
                    t = d0 / (d0 - d1)
                    clipped.append((x0 + t * (x1 - x0), y0 + t * (y1 - y0)))
            if len(clipped) >= 3:
                xs, ys = np.array(clipped).T
                out[row, col] = 0.5 * abs(np.dot(xs, np.roll(ys, -1)) - np.dot(ys, np.roll(xs, -1)))
    return out


def sample_mean(line: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(SIZE, SIZE) mean over the jitter cycle of each pixel's one sample inside `line` (jitter y is
    up), and where a sample is so near the edge (1e-3 px) that the rasteriser's rounding decides."""
    a, b, c = line
    rows, cols = np.mgrid[0:SIZE, 0:SIZE] + 0.5
    total = np.zeros((SIZE, SIZE))
    near = np.zeros((SIZE, SIZE), dtype=bool)
    for i in range(taa.JITTER_SAMPLES):
        jx, jy = taa.jitter_offset(i)
        d = (a * (cols + jx) + b * (rows - jy) + c) / math.hypot(a, b)
        total += d > 0
        near |= np.abs(d) < 1e-3
    return total / taa.JITTER_SAMPLES, near


# -- the jitter sequence -----------------------------------------------------------------------


def test_jitter_starts_at_the_centre_and_spreads_over_the_pixel() -> None:
    points = np.array([taa.jitter_offset(i) for i in range(taa.JITTER_SAMPLES)])
    assert tuple(points[0]) == (0.0, 0.0)
    assert taa.jitter_offset(taa.JITTER_SAMPLES) == (0.0, 0.0)  # the cycle repeats
    assert ((points >= -0.5) & (points < 0.5)).all()
    np.testing.assert_array_equal(np.sort(points[:, 0]), np.arange(16) / 16 - 0.5)  # x: every 1/16
    assert len({tuple(p) for p in points}) == taa.JITTER_SAMPLES
    assert taa.halton(1, 3) == pytest.approx(1 / 3) and taa.halton(5, 2) == pytest.approx(5 / 8)


def test_blend_weight_is_a_running_mean_then_the_feedback() -> None:
    assert [taa.blend_weight(0.9375, n) for n in (0, 1, 3)] == [1.0, 0.5, 0.25]
    assert taa.blend_weight(0.9375, 15) == pytest.approx(1 / 16)
    assert taa.blend_weight(0.9375, 100) == pytest.approx(1 / 16)
    assert taa.blend_weight(0.5, 5) == 0.5


# -- the resolve -------------------------------------------------------------------------------


def test_one_frame_is_the_frame_without_taa(renderer: Renderer, gl_ctx: moderngl.Context,
                                              shaders: ShaderLibrary) -> None:
    run(RenderSystem(renderer), edge_world(TAA()), 1)
    with_taa = renderer.read_hdr(), renderer.read_ldr()
    run(RenderSystem(renderer), edge_world(), 1)
    np.testing.assert_array_equal(with_taa[0], renderer.read_hdr())
    np.testing.assert_array_equal(with_taa[1], renderer.read_ldr())


def test_a_still_edge_converges_to_its_coverage(renderer: Renderer) -> None:
    world = edge_world(TAA())
    system = RenderSystem(renderer)
    run(system, world, taa.JITTER_SAMPLES)
    assert system.last_frame is not None
    line = edge_line(system.last_frame, world)
    exact = coverage(line)
    edge = (exact > 0) & (exact < 1)
    assert edge.sum() > SIZE, "the edge crosses the frame"
    resolved = renderer.read_hdr()[..., 0]
    # The running mean of the 16 jittered samples, to half-float precision (16 blends of RGBA16F
    # values in [0, 1]: a few 1e-3)...
    mean, near = sample_mean(line)
    assert near.sum() < 8
    np.testing.assert_allclose(resolved[~near], mean[~near], atol=4e-3)
    # ... which is as close to the exact coverage as 16 samples of a pixel can be: the points' own
    # error for this edge's direction (0.101 at its worst pixel; from about 0.06 to 0.19 depending
    # on the direction, engine/render/taa.py), 0.03 on average along the edge.
    error = np.abs(resolved - exact)[edge]
    points_error = np.abs(mean - exact)[edge & ~near]
    assert points_error.max() == pytest.approx(0.101, abs=0.002)
    assert error.max() <= points_error.max() + 4e-3, error.max()
    assert error.mean() <= 0.04, error.mean()
    # One frame alone is aliased: every edge pixel is 0 or 1.
    run(RenderSystem(renderer), edge_world(TAA()), 1)
    assert np.abs(renderer.read_hdr()[..., 0] - exact)[edge].max() > 0.4


def test_every_pixel_of_an_odd_size_is_resolved(gl_ctx: moderngl.Context, shaders: ShaderLibrary) -> None:
    """The resolve works in 2x2 blocks (taa.BLOCK): at an odd size the last row and column are
    resolved too. A white quad over the whole view, then half as bright: the history is clipped to
    the new frame everywhere."""
    size = (37, 23)
    r = Renderer(gl_ctx, size, shaders)
    try:
        world = camera_world((0, 4, 0), (0, 0, 0), Lighting(ambient=0.0, default_light=False), TAA(),
                             camera=Camera(vertical_fov=0.5))
        world.meshes["plane"] = geometry.plane(20.0)
        world.materials["white"] = Material(diffuse_color=(0, 0, 0), emissive_color=(1, 1, 1))
        world.spawn("/quad", MeshRenderer("plane", "white"))
        system = RenderSystem(r)
        run(system, world, 3)
        np.testing.assert_allclose(r.read_hdr(), 1.0, atol=1e-3)
        world.materials["white"] = Material(diffuse_color=(0, 0, 0), emissive_color=(0.5, 0.5, 0.5))
        run(system, world, 1)
        assert r.find(taa.TAAPass).frames == 4
        np.testing.assert_allclose(r.read_hdr(), 0.5, atol=1e-3)
    finally:
        r.release()


def test_without_jitter_the_edge_stays_aliased(renderer: Renderer) -> None:
    system = RenderSystem(renderer)
    world = edge_world(TAA(jitter=False))
    run(system, world, 4)
    assert system.last_frame is not None and system.last_frame.jitter == (0.0, 0.0)
    assert set(np.unique(renderer.read_hdr()[..., 0])) <= {0.0, 1.0}


def test_a_cut_drops_the_history(renderer: Renderer) -> None:
    world = edge_world(TAA())
    system = RenderSystem(renderer)
    run(system, world, 5)
    camera = world.entity("/camera")
    world.component(camera, Transform).translation = (0.3, 4.0, 0.2)  # a teleport...
    world.component(camera, Camera).cut = True  # ... marked as a cut
    run(system, world, 1)
    assert system.last_frame is not None and system.last_frame.cut and system.last_frame.jitter == (0.0, 0.0)
    assert system.last_frame.previous_view_projection is None  # SSR and SSAO start again too
    assert not world.component(camera, Camera).cut, "the flag is cleared once drawn"
    after_cut = renderer.read_hdr()
    fresh = edge_world(TAA())
    fresh.component(fresh.entity("/camera"), Transform).translation = (0.3, 4.0, 0.2)
    run(RenderSystem(renderer), fresh, 1)
    np.testing.assert_array_equal(after_cut, renderer.read_hdr())
    # Without the flag the teleport reprojects the old frames: not the fresh frame.
    run(system, world, 3)
    world.component(camera, Transform).translation = (-0.3, 4.0, 0.0)
    run(system, world, 1)
    assert system.last_frame is not None and not system.last_frame.cut


def test_taa_off_is_not_jittered_and_its_history_restarts(renderer: Renderer) -> None:
    world = edge_world(TAA())
    system = RenderSystem(renderer)
    run(system, world, 3)
    world.component(world.entity("/camera"), TAA).enabled = False
    run(system, world, 2)
    assert system.last_frame is not None and system.last_frame.jitter == (0.0, 0.0)
    world.component(world.entity("/camera"), TAA).enabled = True
    run(system, world, 1)
    assert system.last_frame.jitter == (0.0, 0.0), "index 0 again"


# -- motion vectors ----------------------------------------------------------------------------


def uv_delta(previous: FrameData, current: FrameData, previous_point: np.ndarray, point: np.ndarray) -> np.ndarray:
    """GL uv (y up) of `previous_point` in `previous` minus that of `point` in `current`."""
    def uv(frame: FrameData, p: np.ndarray) -> np.ndarray:
        clip = frame.view_projection @ np.r_[p, 1.0]
        return clip[:2] / clip[3] * 0.5 + 0.5
    return uv(previous, previous_point) - uv(current, point)


def box_world(*settings: object, count: int = 1) -> World:
    w = camera_world((0, 0, 5), (0, 0, 0), Lighting(ambient=0.0, default_light=False), *settings,
                     camera=Camera(vertical_fov=0.8))
    w.meshes["box"] = geometry.box(0.8)
    w.materials["white"] = Material(diffuse_color=(0, 0, 0), emissive_color=(1, 1, 1))
    for i in range(count):
        w.spawn(f"/box{i}", MeshRenderer("box", "white"), translation=(-0.5 + 1.0 * i, 0.0, 0.0))
    return w


@pytest.mark.parametrize("count", [1, 2], ids=["single", "instanced"])
def test_motion_vectors_of_a_moving_object(renderer: Renderer, count: int) -> None:
    world = box_world(count=count)
    system = RenderSystem(renderer)
    run(system, world, 1)
    previous = system.last_frame
    assert previous is not None
    np.testing.assert_array_equal(renderer.read_gbuffer()["motion"], 0.0)  # a first frame: no motion
    for i in range(count):
        world.component(world.entity(f"/box{i}"), Transform).translation = (-0.5 + 1.0 * i + 0.2, 0.1, 0.0)
    run(system, world, 1)
    frame = system.last_frame
    assert frame is not None and not frame.cut
    if count == 2:
        assert any(d.instances is not None for d in frame.draws), "drawn as one instanced draw"
    g = renderer.read_gbuffer()
    # The box's front face (z = 0.4) is parallel to the image: every point of it moves alike.
    front = np.array([-0.5, 0.0, 0.4])
    expected = uv_delta(previous, frame, front, front + [0.2, 0.1, 0.0])
    centre = np.round(to_pixels(frame, (front + [0.2, 0.1, 0.0])[None])[0]).astype(int)
    np.testing.assert_allclose(g["motion"][centre[1], centre[0]], expected, atol=2e-4)
    assert expected[0] < 0 and expected[1] < 0, "it came from the left and from below"
    np.testing.assert_array_equal(g["motion"][g["depth"] >= 1.0], 0.0)  # the still camera: the sky holds


def test_motion_vectors_of_a_moving_camera(renderer: Renderer) -> None:
    world = box_world()
    system = RenderSystem(renderer)
    run(system, world, 1)
    previous = system.last_frame
    camera = world.component(world.entity("/camera"), Transform)
    camera.translation = (0.15, -0.05, 5.0)
    camera.rotation = glm.angleAxis(0.05, glm.vec3(0, 1, 0))  # turned a little to the left
    run(system, world, 1)
    frame = system.last_frame
    assert previous is not None and frame is not None
    g = renderer.read_gbuffer()
    point = np.array([-0.5, 0.0, 0.4])  # a still point of the box's front face
    pixel = np.round(to_pixels(frame, point[None])[0] - 0.5).astype(int)
    np.testing.assert_allclose(g["motion"][pixel[1], pixel[0]], uv_delta(previous, frame, point, point), atol=5e-4)
    # The sky: directions move with the rotation alone.
    sky = g["depth"] >= 1.0
    rows, cols = np.nonzero(sky)
    row, col = rows[0], cols[0]
    ndc = np.array([(col + 0.5) / SIZE * 2 - 1, 1 - (row + 0.5) / SIZE * 2])
    far = np.linalg.inv(frame.view_projection) @ np.r_[ndc, 1.0, 1.0]
    direction = far[:3] / far[3] - frame.camera_position
    clip = previous.view_projection @ np.r_[direction, 0.0]
    np.testing.assert_allclose(g["motion"][row, col], (clip[:2] / clip[3] - ndc) * 0.5, atol=5e-4)


def test_motion_view_shows_grey_where_nothing_moves(renderer: Renderer) -> None:
    world = box_world()
    world.component(world.entity("/camera"), Lighting).view = "motion"
    run(RenderSystem(renderer), world, 2)
    np.testing.assert_array_equal(renderer.read_ldr(), 128)  # 0.5 stored, raw
