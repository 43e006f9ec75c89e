"""The renderer on real GL (llvmpipe through EGL), on tiny frames, with exact asserts.

BRDF references here are written independently of the GLSL, from the papers the shaders cite
(shaders/common/brdf.glsl): GGX D (Walter 2007), height-correlated Smith V (Heitz 2014, Filament's
form), Schlick F, Lambert diffuse weighted by (1 - F); the split-sum ambient term uses the DFG
quadrature of tests/test_ibl.py.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Iterator

import moderngl
import numpy as np
import pytest
from render_helpers import add_sun, camera_world, look_at, pixel_rays, ref_direct, render_world, update_transforms

from engine import geometry
from engine.components import Camera, Lighting, Material, MeshData, MeshRenderer, Tonemap, Transform
from engine.components.effects import IBL, Sky
from engine.render.frame import FrameData, LightData, perspective
from engine.render.lighting import select_lights
from engine.render.renderer import Renderer
from engine.render.shaders import ShaderLibrary
from engine.systems.render import RenderSystem
from engine.world import World

# -- fixtures ----------------------------------------------------------------------------------


@pytest.fixture
def renderer(gl_ctx: moderngl.Context, shaders: ShaderLibrary) -> Iterator[Renderer]:
    r = Renderer(gl_ctx, (64, 64), shaders)
    yield r
    r.release()


def u8(v: float) -> int:
    """What an RGBA8 UNORM target stores for `v` (GL: round(v * 255))."""
    return int(np.round(np.float32(v) * np.float32(255.0)))


def hit(r: Renderer) -> np.ndarray:
    """(H, W) bool: pixels where something was drawn."""
    return r.read_gbuffer()["depth"] < 1.0


# -- reference BRDF (numpy) --------------------------------------------------------------------


def aces(x: np.ndarray) -> np.ndarray:
    return np.clip((x * (2.51 * x + 0.03)) / (x * (2.43 * x + 0.59) + 0.14), 0, 1)


def srgb(x: np.ndarray) -> np.ndarray:
    return np.where(x <= 0.0031308, 12.92 * x, 1.055 * np.power(np.maximum(x, 0), 1 / 2.4) - 0.055)


# -- geometry (CPU) ----------------------------------------------------------------------------


@pytest.mark.parametrize(
    "mesh",
    [geometry.uv_sphere(), geometry.uv_sphere(0.5, 7, 3), geometry.plane(2.0), geometry.box((1, 2, 3))],
    ids=["sphere", "coarse-sphere", "plane", "box"],
)
def test_meshes_are_well_formed_and_counter_clockwise(mesh: MeshData) -> None:
    assert mesh.positions.dtype == np.float32 and mesh.positions.shape[1] == 3
    assert mesh.normals.dtype == np.float32 and mesh.normals.shape == mesh.positions.shape
    assert mesh.uvs is not None and mesh.uvs.dtype == np.float32 and mesh.uvs.shape == (len(mesh.positions), 2)
    assert mesh.indices.dtype == np.uint32 and mesh.indices.shape[1] == 3
    assert mesh.indices.max() < len(mesh.positions)
    np.testing.assert_allclose(np.linalg.norm(mesh.normals, axis=1), 1.0, atol=1e-6)
    p = mesh.positions[mesh.indices].astype(np.float64)
    face = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    area = np.linalg.norm(face, axis=1)
    assert (area > 1e-9).all(), "degenerate triangles"
    n = mesh.normals[mesh.indices].mean(axis=1)
    assert (np.sum(face * n, axis=1) > 0).all(), "a triangle is wound clockwise seen from its normal side"


def test_sphere_plane_box_dimensions() -> None:
    s = geometry.uv_sphere(2.0, segments=12, rings=6)
    np.testing.assert_allclose(np.linalg.norm(s.positions, axis=1), 2.0, rtol=1e-6)
    assert len(s.indices) == 2 * 12 * (6 - 1)
    p = geometry.plane(3.0)
    np.testing.assert_array_equal(p.normals, np.tile([0, 1, 0], (4, 1)))
    np.testing.assert_allclose(np.abs(p.positions).max(axis=0), [1.5, 0, 1.5])
    b = geometry.box((1, 2, 3))
    np.testing.assert_allclose(b.positions.max(axis=0), [0.5, 1, 1.5])
    assert len(b.positions) == 24 and len(b.indices) == 12
    with pytest.raises(ValueError):
        geometry.uv_sphere(segments=2)


def test_perspective_maps_near_and_far_to_the_clip_range() -> None:
    proj = perspective(0.8, 1.5, 0.5, 50.0)
    for z, ndc in ((-0.5, -1.0), (-50.0, 1.0)):
        clip = proj @ np.array([0.0, 0.0, z, 1.0])
        assert clip[2] / clip[3] == pytest.approx(ndc)
    top = proj @ np.array([0.0, math.tan(0.4) * 2.0, -2.0, 1.0])
    assert top[1] / top[3] == pytest.approx(1.0)
    with pytest.raises(ValueError):
        perspective(0.8, 1.0, 1.0, 0.5)


def test_select_lights_keeps_the_brightest() -> None:
    lights = [LightData(np.array([0, 1.0, 0]), np.array([v, v, v])) for v in (1.0, 5.0, 2.0, 4.0, 3.0)]
    assert [float(light.radiance[0]) for light in select_lights(lights, 3)] == [5.0, 4.0, 3.0]
    assert select_lights(lights, 5) == lights


# -- G-buffer ----------------------------------------------------------------------------------


def test_gbuffer_holds_the_material_exactly(renderer: Renderer) -> None:
    w = camera_world((0, 4, 0), (0, 0, 0), Lighting(ambient=0.0), camera=Camera(vertical_fov=0.5))
    w.meshes["plane"] = geometry.plane(10.0)
    w.materials["paint"] = Material(diffuse_color=(0.8, 0.4, 0.2), roughness=0.35, metallic=0.7)
    w.spawn("/floor", MeshRenderer("plane", "paint"))
    render_world(renderer, w)
    g = renderer.read_gbuffer()
    assert (g["depth"] < 1.0).all(), "the plane fills the view"
    assert (g["rt0"] == [u8(0.8), u8(0.4), u8(0.2), u8(0.35)]).all()
    np.testing.assert_allclose(g["rt1"][..., :3], np.broadcast_to([0, 1, 0], g["rt1"][..., :3].shape), atol=1e-3)
    np.testing.assert_allclose(g["rt1"][..., 3], 0.7, atol=5e-4)  # half float: 0.7 -> 0.7002
    np.testing.assert_array_equal(g["emissive"], 0.0)


def test_gbuffer_normals_use_the_inverse_transpose(renderer: Renderer) -> None:
    """A plane rotated 45 degrees about Z under a parent scaled (1, 3, 1): the world normal is
    S^-T R n, not S R n (which would lean the other way)."""
    w = camera_world((0, 6, 0), (0, 0, 0), camera=Camera(vertical_fov=0.3))
    w.meshes["plane"] = geometry.plane(20.0)
    parent = w.spawn("/stretch", scale=(1, 3, 1))
    c, s = math.cos(math.pi / 8), math.sin(math.pi / 8)
    w.spawn("/stretch/plane", MeshRenderer("plane"), parent=parent, rotation=(c, 0, 0, s))
    render_world(renderer, w)
    g = renderer.read_gbuffer()
    assert (g["depth"] < 1.0).all()
    expected = np.array([-math.sqrt(0.5), math.sqrt(0.5) / 3, 0.0])
    expected /= np.linalg.norm(expected)
    np.testing.assert_allclose(g["rt1"][..., :3].reshape(-1, 3), np.tile(expected, (64 * 64, 1)), atol=2e-3)


def test_mirrored_mesh_is_drawn_with_outward_normals(renderer: Renderer) -> None:
    w = camera_world((0, 0, 4), (0, 0, 0))
    w.meshes["sphere"] = geometry.uv_sphere()
    e = w.spawn("/ball", MeshRenderer("sphere"))
    render_world(renderer, w)
    plain = hit(renderer)
    w.component(e, Transform).scale = (-1.0, 1.0, 1.0)
    render_world(renderer, w)
    mirrored = hit(renderer)
    assert abs(int(mirrored.sum()) - int(plain.sum())) <= 4  # same disc (front faces kept, not culled)
    assert renderer.read_gbuffer()["rt1"][32, 32, 2] > 0.99  # normal at the centre faces the camera (+Z)


# -- lighting ----------------------------------------------------------------------------------


def lit_sphere(light_from: tuple[float, float, float], ambient: float) -> World:
    w = camera_world((0, 0, 4), (0, 0, 0), Lighting(ambient=ambient), IBL(), Sky())
    w.meshes["sphere"] = geometry.uv_sphere()
    w.materials["grey"] = Material(diffuse_color=(0.5, 0.5, 0.5), roughness=0.6)
    w.spawn("/ball", MeshRenderer("sphere", "grey"))
    add_sun(w, light_from, illuminance=3.0)
    return w


def test_sphere_is_brighter_on_the_side_facing_the_light(renderer: Renderer) -> None:
    render_world(renderer, lit_sphere((1.0, 0.0, 0.0), ambient=0.1))
    hdr = renderer.read_hdr().mean(axis=-1)
    mask = hit(renderer)
    left = hdr[:, :32][mask[:, :32]].mean()
    right = hdr[:, 32:][mask[:, 32:]].mean()
    assert right > 4 * left, (left, right)
    # The unlit side sees only the ambient sky: 0.1 * (0.6, 0.7, 0.9) on albedo 0.5, about 0.036.
    assert 0.01 < left < 0.08


def test_surfaces_facing_away_from_the_only_light_are_black_without_ambient(renderer: Renderer) -> None:
    w = lit_sphere((1.0, 0.0, 0.0), ambient=0.0)
    w.meshes["plane"] = geometry.plane(3.0)
    w.spawn("/under", MeshRenderer("plane", "grey"), translation=(0, -1.5, 0), rotation=(0, 0, 0, 1))  # faces -Y
    render_world(renderer, w)
    hdr = renderer.read_hdr()
    normal = renderer.read_gbuffer()["rt1"][..., :3]
    away = hit(renderer) & (normal[..., 0] < 0.0)
    assert away.sum() > 300
    assert (hdr[away] == 0.0).all()
    assert (hdr[~hit(renderer)] == 0.0).all(), "ambient 0: a black sky"
    assert (hdr[hit(renderer) & (normal[..., 0] > 0.3)] > 0.01).all()


def test_hdr_rows_start_at_the_top_of_the_image(renderer: Renderer) -> None:
    w = camera_world((0, 0, 5), (0, 0, 0), Lighting(ambient=1.0), IBL())
    w.meshes["ball"] = geometry.uv_sphere(0.3)
    w.materials["red"] = Material(diffuse_color=(1, 0, 0))
    w.materials["green"] = Material(diffuse_color=(0, 1, 0))
    w.spawn("/up", MeshRenderer("ball", "red"), translation=(0, 1.2, 0))
    w.spawn("/right", MeshRenderer("ball", "green"), translation=(1.2, 0, 0))
    render_world(renderer, w)
    hdr = renderer.read_hdr()
    ldr = renderer.read_ldr()
    rows, cols = np.indices(hdr.shape[:2])
    red = (hdr[..., 0] > 0.2) & (hdr[..., 1] < 0.1)
    green = (hdr[..., 1] > 0.2) & (hdr[..., 0] < 0.1)
    assert red.sum() > 20 and green.sum() > 20
    assert (rows[red] < 32).all() and abs(cols[red].mean() - 31.5) < 1
    assert (cols[green] > 32).all() and abs(rows[green].mean() - 31.5) < 1
    # The 8-bit output has the same orientation.
    assert (ldr[red][:, 0] > ldr[red][:, 1]).all()


def test_resize_renders_at_the_new_size(renderer: Renderer) -> None:
    w = lit_sphere((0.0, 0.0, 1.0), ambient=0.2)
    system = render_world(renderer, w)
    renderer.resize(48, 24)
    system.process(w, 0.0)
    assert renderer.size == (48, 24)
    assert renderer.read_hdr().shape == (24, 48, 3)
    assert renderer.read_ldr().shape == (24, 48, 3)
    g = renderer.read_gbuffer()
    assert g["rt0"].shape == (24, 48, 4) and g["depth"].shape == (24, 48)
    mask = g["depth"] < 1.0
    rows, cols = np.nonzero(mask)
    # Aspect follows the output (Camera.aspect None): the sphere stays round, centred.
    assert abs((cols.max() - cols.min()) - (rows.max() - rows.min())) <= 1
    assert abs(cols.mean() - 23.5) < 0.5 and abs(rows.mean() - 11.5) < 0.5
    assert not mask[:, :8].any() and not mask[:, -8:].any()


def test_no_nan_or_inf_in_hdr(renderer: Renderer) -> None:
    w = camera_world((0, 1, 4), (0, 0, 0))
    w.meshes["sphere"] = geometry.uv_sphere()
    bad = geometry.plane(4.0)
    bad.normals[:] = 0.0  # a mesh without usable normals
    w.meshes["bad"] = bad
    w.materials["mirror"] = Material(diffuse_color=(1, 1, 1), metallic=1.0, roughness=0.0)
    w.materials["black"] = Material(diffuse_color=(0, 0, 0), metallic=0.0, roughness=1.0)
    w.spawn("/mirror", MeshRenderer("sphere", "mirror"), translation=(-1, 0, 0))
    w.spawn("/black", MeshRenderer("sphere", "black"), translation=(1, 0, 0))
    w.spawn("/bad", MeshRenderer("bad", "mirror"), translation=(0, -1, 0))
    add_sun(w, (0.2, 1.0, 0.9), illuminance=1e6)
    add_sun(w, (0.0, 0.0, 1.0), illuminance=5.0, path="/fill")
    render_world(renderer, w)
    hdr = renderer.read_hdr()
    assert np.isfinite(hdr).all()
    assert hdr.max() <= 65504.0
    assert np.isfinite(renderer.read_gbuffer()["rt1"]).all()


def lambert_plane(irradiance: float, ambient: float) -> World:
    w = camera_world(
        (0, 3, 0), (0, 0, 0), Lighting(ambient=ambient, ambient_color=(1, 1, 1), default_light=False), IBL(),
        camera=Camera(vertical_fov=0.6),
    )
    w.meshes["plane"] = geometry.plane(20.0)
    w.materials["white"] = Material(diffuse_color=(1, 1, 1), metallic=0.0, roughness=1.0)
    w.spawn("/floor", MeshRenderer("plane", "white"))
    if irradiance:
        add_sun(w, (0.0, 1.0, 0.0), illuminance=irradiance)
    return w


def test_white_lambert_plane_reflects_e_over_pi(renderer: Renderer) -> None:
    """Albedo 1, metallic 0, roughness 1, lit head-on by E, ambient 0.

    At the centre (V = L = N = H): F = f0 = 0.04, so diffuse = E (1 - F) / pi = 0.96 E / pi;
    specular D V F = (1 / pi) (1 / 4) 0.04 E = 0.01 E / pi (GGX with alpha = 1 has D(1) = 1/pi, and
    the correlated Smith V(1, 1) = 0.5 / (1 + 1) = 1/4). Total 0.97 E / pi. Off-centre pixels see
    the plane at an angle; a per-pixel reference from the papers' formulas checks them all."""
    e = 2.0
    w = lambert_plane(e, ambient=0.0)
    render_world(renderer, w)
    hdr = renderer.read_hdr()
    assert (hit(renderer)).all()
    np.testing.assert_allclose(hdr[31:33, 31:33], 0.97 * e / math.pi, rtol=2e-3)
    eye, rays = pixel_rays(w, renderer)
    points = eye + rays * (-eye[1] / rays[..., 1])[..., None]
    v = eye - points
    v /= np.linalg.norm(v, axis=-1, keepdims=True)
    n = np.broadcast_to([0.0, 1.0, 0.0], v.shape)
    expected = ref_direct(n, v, n, albedo=1.0, roughness=1.0, metallic=0.0, irradiance=e)
    for channel in range(3):
        np.testing.assert_allclose(hdr[..., channel], expected, rtol=3e-3)
    assert abs(expected.mean() - e / math.pi * 0.96) < 0.05 * e / math.pi  # about E/pi (1 - F)


def test_uniform_sky_lights_a_white_plane_with_the_split_sum(renderer: Renderer) -> None:
    """A white dielectric plane (roughness 1) under a uniform sky of radiance L, seen head-on:
    diffuse L (1 - E) + specular L E c, with E = f0 scale + bias of the DFG integral at NoV = 1 and
    c = 1 + f0 (1 / (scale + bias) - 1) the energy compensation; scale and bias by quadrature
    (tests/test_ibl.py reference_dfg), at the NoV of the table's last column."""
    from test_ibl import reference_dfg

    sky = 0.5
    render_world(renderer, lambert_plane(0.0, ambient=sky))
    hdr = renderer.read_hdr()
    size = IBL().dfg_size
    scale, bias = reference_dfg((size - 0.5) / size, 1.0)
    e = 0.04 * scale + bias
    compensation = 1 + 0.04 * (1 / (scale + bias) - 1)
    expected = sky * ((1 - e) + e * compensation)
    np.testing.assert_allclose(hdr[31:33, 31:33], expected, rtol=2e-3)


def test_sky_pixels_get_the_ambient_sky(renderer: Renderer) -> None:
    w = camera_world((0, 0, 0), (0, 0, -1), Lighting(ambient=0.4, ambient_color=(0.5, 0.25, 1.0)), Sky(),
                     Tonemap(exposure_mode="camera"))  # USD's default camera: radiance scaled by 1
    render_world(renderer, w)
    hdr = renderer.read_hdr()
    np.testing.assert_allclose(hdr, np.broadcast_to([0.2, 0.1, 0.4], hdr.shape), rtol=1e-3)
    expected = np.round(srgb(aces(np.array([0.2, 0.1, 0.4]))) * 255)
    assert (np.abs(renderer.read_ldr().astype(int) - expected) <= 1).all()


def test_emissive_adds_radiance(renderer: Renderer) -> None:
    w = camera_world((0, 0, 4), (0, 0, 0), Lighting(ambient=0.0, default_light=False))
    w.meshes["sphere"] = geometry.uv_sphere()
    w.materials["glow"] = Material(diffuse_color=(0, 0, 0), emissive_color=(2.0, 1.0, 0.5))
    w.spawn("/lamp", MeshRenderer("sphere", "glow"))
    render_world(renderer, w)
    np.testing.assert_allclose(renderer.read_hdr()[32, 32], [2.0, 1.0, 0.5], rtol=1e-3)


def test_more_lights_than_the_maximum_warns_once(renderer: Renderer, caplog: pytest.LogCaptureFixture) -> None:
    w = lit_sphere((1.0, 0.0, 0.0), ambient=0.0)
    w.component(w.entity("/camera"), Lighting).max_directional_lights = 1
    add_sun(w, (-1.0, 0.0, 0.0), illuminance=30.0, path="/bright")
    with caplog.at_level(logging.WARNING, logger="engine.render.lighting"):
        system = render_world(renderer, w)
        system.process(w, 0.0)
    assert caplog.text.count("directional lights, shading the 1 brightest") == 1
    hdr = renderer.read_hdr().mean(-1)
    mask = hit(renderer)
    assert hdr[:, :32][mask[:, :32]].mean() > 10 * hdr[:, 32:][mask[:, 32:]].mean()  # the bright one won


# -- tonemap and debug views -------------------------------------------------------------------


@pytest.mark.parametrize("curve,exposure", [("aces", 0.0), ("aces", 1.5), ("linear", -0.5)])
def test_tonemap_is_exposure_curve_then_srgb(renderer: Renderer, curve: str, exposure: float) -> None:
    w = lit_sphere((1.0, 1.0, 1.0), ambient=0.3)
    w.add_component(w.entity("/camera"), Tonemap(exposure=exposure, curve=curve, exposure_mode="camera"))
    render_world(renderer, w)
    x = renderer.read_hdr().astype(np.float64) * 2.0**exposure
    x = aces(x) if curve == "aces" else np.clip(x, 0, 1)
    expected = np.round(srgb(x) * 255)
    assert np.abs(renderer.read_ldr().astype(int) - expected).max() <= 1


def test_debug_views_show_the_gbuffer_as_stored(renderer: Renderer) -> None:
    w = lit_sphere((1.0, 0.0, 0.0), ambient=0.2)
    w.materials["grey"] = Material(diffuse_color=(0.9, 0.3, 0.6), roughness=0.25, metallic=0.4)
    settings = w.component(w.entity("/camera"), Lighting)
    system = render_world(renderer, w)
    g = renderer.read_gbuffer()
    mask = g["depth"] < 1.0
    settings.view = "albedo"
    system.process(w, 0.0)
    np.testing.assert_array_equal(renderer.read_ldr()[mask], g["rt0"][mask][:, :3])
    settings.view = "roughness"
    system.process(w, 0.0)
    assert (renderer.read_ldr()[mask] == u8(0.25)).all()
    settings.view = "normal"
    system.process(w, 0.0)
    expected = np.round((g["rt1"][..., :3] * 0.5 + 0.5) * 255)
    assert np.abs(renderer.read_ldr()[mask].astype(int) - expected[mask]).max() <= 1
    settings.view = "depth"
    system.process(w, 0.0)
    expected = np.round(np.clip(g["depth"], 0, 1) * 255)
    assert np.abs(renderer.read_ldr()[..., 0].astype(int) - expected).max() <= 1


# -- RenderSystem and the mesh cache -----------------------------------------------------------


def test_without_a_camera_the_frame_is_the_default_sky(renderer: Renderer) -> None:
    w = World()
    w.meshes["sphere"] = geometry.uv_sphere()
    w.spawn("/ball", MeshRenderer("sphere"))
    system = render_world(renderer, w)
    assert system.last_frame is not None and system.last_frame.draws == []
    default = Lighting()
    sky = default.ambient * np.array(default.ambient_color)
    np.testing.assert_allclose(renderer.read_hdr().reshape(-1, 3), np.tile(sky, (64 * 64, 1)), rtol=1e-3)


def test_active_camera_wins_over_the_first_camera(renderer: Renderer) -> None:
    w = camera_world((0, 0, 4), (0, 0, 0))
    w.meshes["sphere"] = geometry.uv_sphere()
    w.spawn("/ball", MeshRenderer("sphere"))
    away = w.spawn("/away", Camera(), translation=(0, 0, 4), rotation=look_at((0, 0, 4), (0, 0, 9)))
    render_world(renderer, w)
    assert hit(renderer).any()
    w.active_camera = away
    render_world(renderer, w)
    assert not hit(renderer).any()


def test_extract_reads_lights_settings_materials_and_visibility(renderer: Renderer) -> None:
    w = camera_world((0, 0, 4), (0, 0, 0), Lighting(ambient=0.0), Tonemap(exposure=2.0))
    w.meshes["sphere"] = geometry.uv_sphere()
    w.materials["red"] = Material(diffuse_color=(1, 0, 0))
    w.spawn("/a", MeshRenderer("sphere", "red"))
    w.spawn("/b", MeshRenderer("sphere", "no-such-material"), translation=(1, 0, 0))
    w.spawn("/c", MeshRenderer("sphere", visible=False))
    add_sun(w, (0.0, 1.0, 0.0), illuminance=4.0, color=(1.0, 0.5, 0.25))
    update_transforms(w)
    frame = RenderSystem(renderer).extract(w)
    assert frame.get(Lighting).ambient == 0.0 and frame.get(Tonemap).exposure == 2.0  # type: ignore[union-attr]
    assert [d.material.diffuse_color for d in frame.draws] == [(1, 0, 0), Material().diffuse_color]
    np.testing.assert_allclose(frame.draws[1].world[:3, 3], [1, 0, 0])
    (light,) = frame.lights
    np.testing.assert_allclose(light.direction, [0, 1, 0], atol=1e-6)
    np.testing.assert_allclose(light.radiance, [4.0, 2.0, 1.0])
    np.testing.assert_allclose(frame.camera_position, [0, 0, 4])
    np.testing.assert_allclose(frame.view @ np.array([0, 0, 4, 1.0]), [0, 0, 0, 1], atol=1e-6)
    assert frame.mesh_keys == {"sphere"}


def test_missing_mesh_warns_once_and_is_skipped(renderer: Renderer, caplog: pytest.LogCaptureFixture) -> None:
    w = camera_world((0, 0, 4), (0, 0, 0))
    w.spawn("/ghost", MeshRenderer("nowhere"))
    w.spawn("/ghost2", MeshRenderer("nowhere"))
    with caplog.at_level(logging.WARNING, logger="engine.systems.render"):
        system = render_world(renderer, w)
        system.process(w, 0.0)
    assert caplog.text.count("no mesh 'nowhere'") == 1
    assert not hit(renderer).any()


def test_mesh_cache_reuploads_on_change_and_releases_removed_keys(renderer: Renderer) -> None:
    w = camera_world((0, 0, 4), (0, 0, 0))
    w.meshes["ball"] = geometry.uv_sphere(0.5)
    w.spawn("/ball", MeshRenderer("ball"))
    system = render_world(renderer, w)
    system.process(w, 0.0)
    cache = renderer.meshes
    assert cache.uploads == 1
    small = int(hit(renderer).sum())
    w.meshes["ball"].positions *= 2.0
    w.meshes["ball"].version += 1
    system.process(w, 0.0)
    assert cache.uploads == 2
    assert hit(renderer).sum() > 3 * small
    w.meshes["ball"] = geometry.uv_sphere(0.25)
    system.process(w, 0.0)
    assert cache.uploads == 3
    assert hit(renderer).sum() < small
    del w.meshes["ball"]
    system.process(w, 0.0)
    assert "ball" not in cache and len(cache) == 0


def test_two_renderers_share_a_context_independently(gl_ctx: moderngl.Context, shaders: ShaderLibrary) -> None:
    a = Renderer(gl_ctx, (16, 16), shaders)
    b = Renderer(gl_ctx, (8, 8), shaders)
    for renderer, color in ((a, (1, 0, 0)), (b, (0, 0, 1))):
        settings = {Lighting: Lighting(ambient=1.0, ambient_color=color), IBL: IBL(), Sky: Sky()}
        renderer.render(FrameData(settings=settings))  # type: ignore[arg-type]
    assert (a.read_hdr() == [1, 0, 0]).all() and (b.read_hdr() == [0, 0, 1]).all()
    a.release()
    b.release()


def test_entities_sharing_a_mesh_become_one_instanced_draw_that_looks_the_same(
    renderer: Renderer, monkeypatch: pytest.MonkeyPatch
) -> None:
    import engine.systems.render as render_system

    world = camera_world(eye=(0.0, 2.0, 9.0), target=(0.0, 0.0, 0.0))
    add_sun(world, (0.4, 1.0, 0.6))
    world.meshes["ball"] = geometry.uv_sphere(0.8, 24, 12)
    world.materials["red"] = Material(diffuse_color=(0.8, 0.2, 0.1), roughness=0.5)
    for i, x in enumerate((-3.0, -1.0, 1.0)):
        world.spawn(f"/ball{i}", MeshRenderer("ball", "red"), translation=(x, 0.0, 0.0))
    world.spawn("/mirrored", MeshRenderer("ball", "red"), translation=(3.0, 0.0, 0.0), scale=(-1.0, 1.0, 1.0))
    system = render_world(renderer, world)
    batched = renderer.read_hdr()
    assert system.last_frame is not None
    draws = system.last_frame.draws
    instanced = [d for d in draws if d.instances is not None]
    assert len(instanced) == 1 and len(instanced[0].instances) == 3  # the mirrored copy is drawn apart
    assert len(draws) == 2

    monkeypatch.setattr(render_system, "BATCH_MIN", 10**9)  # every entity its own draw
    render_world(renderer, world)
    separate = renderer.read_hdr()
    assert np.abs(batched - separate).max() < 1e-3
    assert batched[..., 0].max() > 0.1  # the balls are there
