"""Materials with textures, instanced and grouped draws, double-sided surfaces, exposure and views,
on real GL (llvmpipe through EGL), on tiny frames.

The textured plane is seen straight from above with +X to the right and -Z up the screen, so its
uv (0, 0) is at the bottom left of the frame and the texture appears as the image is stored
(row 0 at the top).
"""

from __future__ import annotations

import logging
import math
from collections.abc import Iterator

import moderngl
import numpy as np
import pytest
from render_helpers import add_sun, camera_world, render_world

from engine import geometry
from engine.components import (
    Camera,
    Environment,
    InstanceBatch,
    Lighting,
    Material,
    MeshRenderer,
    PointInstances,
    TextureData,
    TextureRef,
    Tonemap,
)
from engine.components.effects import IBL, MaterialOverride, Sky
from engine.render import lighting
from engine.render.frame import FrameData
from engine.render.passes import Pass, Target
from engine.render.renderer import PASSES, Renderer
from engine.render.shaders import ShaderLibrary
from engine.render.ssao import SSAOPass
from engine.world import World

SIZE = (48, 48)


@pytest.fixture
def renderer(gl_ctx: moderngl.Context, shaders: ShaderLibrary) -> Iterator[Renderer]:
    r = Renderer(gl_ctx, SIZE, shaders)
    yield r
    r.release()


def srgb_to_linear(c: np.ndarray) -> np.ndarray:
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)


def u8(v: float) -> int:
    return int(np.round(np.float32(v) * np.float32(255.0)))


def top_view(*settings: object, size: float = 2.0, height: float = 4.0, camera: Camera | None = None) -> World:
    """A camera above the origin looking down (-Z up the screen) framing a `size` m plane exactly."""
    camera = camera if camera is not None else Camera()
    camera.vertical_fov = 2 * math.atan(size / 2 / height)
    w = camera_world((0.0, height, 0.0), (0.0, 0.0, 0.0), *settings, camera=camera)
    w.meshes["plane"] = geometry.plane(size)
    return w


def quadrants(dtype: type = np.uint8) -> np.ndarray:
    """An 8 x 8 RGB image: red top left, green top right, blue bottom left, white bottom right."""
    image = np.zeros((8, 8, 3), dtype=np.float32)
    image[:4, :4] = (1, 0, 0)
    image[:4, 4:] = (0, 1, 0)
    image[4:, :4] = (0, 0, 1)
    image[4:, 4:] = (1, 1, 1)
    return (image * 255).astype(np.uint8) if dtype == np.uint8 else image.astype(dtype)


def albedo(r: Renderer) -> np.ndarray:
    return r.read_gbuffer()["rt0"][..., :3].astype(int)


# -- textures ---------------------------------------------------------------------------------


def test_albedo_texture_is_oriented_like_the_image_and_decoded_from_srgb(renderer: Renderer) -> None:
    w = top_view(Lighting(view="albedo"))
    image = quadrants()
    image[:4, :4] = (188, 0, 0)  # sRGB 188 -> linear 0.5029
    w.textures["q.png"] = TextureData(image, srgb=True)
    w.materials["m"] = Material(textures={"diffuseColor": TextureRef("q.png")})
    w.spawn("/plane", MeshRenderer("plane", "m"))
    render_world(renderer, w)
    a = albedo(renderer)
    h, wd = SIZE
    assert (a[h // 4, wd // 4] == [u8(float(srgb_to_linear(188 / 255))), 0, 0]).all()  # top left
    assert (a[h // 4, 3 * wd // 4] == [0, 255, 0]).all()
    assert (a[3 * h // 4, wd // 4] == [0, 0, 255]).all()
    assert (a[3 * h // 4, 3 * wd // 4] == [255, 255, 255]).all()
    # "raw": the same file read without decoding.
    w.materials["m"].textures["diffuseColor"].color_space = "raw"
    render_world(renderer, w)
    assert albedo(renderer)[h // 4, wd // 4, 0] == 188


def test_scalar_inputs_read_their_channel_with_scale_and_bias(renderer: Renderer) -> None:
    w = top_view(Lighting(view="roughness"))
    image = np.zeros((4, 4, 4), np.uint8)
    image[..., 1] = 200  # green
    image[..., 3] = 60  # alpha
    w.textures["orm.png"] = TextureData(image, srgb=True)
    ref = TextureRef("orm.png", channel="g", scale=(0.5, 0.5, 0.5, 0.5), bias=(0.2, 0.2, 0.2, 0.2))
    w.materials["m"] = Material(
        roughness=0.9,
        textures={"roughness": ref, "metallic": TextureRef("orm.png", channel="a"), "occlusion": TextureRef("orm.png")},
    )
    w.spawn("/plane", MeshRenderer("plane", "m"))
    render_world(renderer, w)
    g = renderer.read_gbuffer()
    # Scalar inputs are raw under "auto" (no sRGB decode): 200/255 * 0.5 + 0.2, stored as 151/255.
    assert (g["rt0"][..., 3] == u8(200 / 255 * 0.5 + 0.2)).all()
    np.testing.assert_allclose(g["rt1"][..., 3], 60 / 255, atol=1e-3)
    # occlusion reads the rgb output of a 4-channel file as a scalar: its red channel, 0.
    np.testing.assert_allclose(g["occlusion"], 0.0)


@pytest.mark.parametrize(
    "wrap,expected",
    [
        ("repeat", ["R", "G", "R", "G"]),
        ("mirror", ["R", "G", "G", "R"]),
        ("clamp", ["R", "G", "G", "G"]),
        ("black", ["R", "G", "K", "K"]),
    ],
)
def test_uv_transform_and_wrap_modes(renderer: Renderer, wrap: str, expected: list[str]) -> None:
    """u scaled by 2 (UsdTransform2d): the left half of the plane shows the texture once, the right
    half what the wrap mode makes of u in [1, 2]."""
    w = top_view(Lighting(view="albedo"))
    w.textures["q"] = TextureData(quadrants(np.float32), srgb=False)
    ref = TextureRef("q", wrap_s=wrap, wrap_t="clamp", uv_transform=(2.0, 1.0, 0.0, 0.0, 0.0))
    w.materials["m"] = Material(textures={"diffuseColor": ref})
    w.spawn("/plane", MeshRenderer("plane", "m"))
    render_world(renderer, w)
    a = albedo(renderer)
    colours = {"R": [255, 0, 0], "G": [0, 255, 0], "K": [0, 0, 0]}
    row = SIZE[1] // 4  # the top half: red | green
    for i, name in enumerate(expected):
        column = int((i + 0.5) * SIZE[0] / 4)
        assert (a[row, column] == colours[name]).all(), (wrap, i, a[row, column])


def test_uv_rotation_turns_the_texture(renderer: Renderer) -> None:
    """UsdTransform2d rotation 90 degrees counter-clockwise, then translation (1, 0): the texture is
    read at uv' = R (u, v) + t = (1 - v, u)."""
    w = top_view(Lighting(view="albedo"))
    w.textures["q"] = TextureData(quadrants(np.float32), srgb=False)
    ref = TextureRef("q", uv_transform=(1.0, 1.0, 90.0, 1.0, 0.0))
    w.materials["m"] = Material(textures={"diffuseColor": ref})
    w.spawn("/plane", MeshRenderer("plane", "m"))
    render_world(renderer, w)
    a = albedo(renderer)
    h, wd = SIZE
    # Screen quadrant (uv of its centre) -> uv' = (1 - v, u) -> the image's quadrant there.
    assert (a[h // 4, wd // 4] == [0, 0, 255]).all()  # uv (.25, .75) -> (.25, .25): blue, bottom left
    assert (a[h // 4, 3 * wd // 4] == [255, 0, 0]).all()  # (.75, .75) -> (.25, .75): red, top left
    assert (a[3 * h // 4, wd // 4] == [255, 255, 255]).all()  # (.25, .25) -> (.75, .25): white
    assert (a[3 * h // 4, 3 * wd // 4] == [0, 255, 0]).all()  # (.75, .25) -> (.75, .75): green


@pytest.mark.parametrize("with_tangents", [False, True])
@pytest.mark.parametrize("tilt,expected", [((0.6, 0.0), (0.6, 0.8, 0.0)), ((0.0, 0.6), (0.0, 0.8, -0.6))])
def test_normal_map_tilts_the_normal_in_the_tangent_frame(
    renderer: Renderer, with_tangents: bool, tilt: tuple[float, float], expected: tuple[float, float, float]
) -> None:
    """A tangent-space normal tilted toward +u turns the world normal toward +X (the plane's u);
    toward +v, toward -Z (its v): with the mesh's tangents or with the frame derived per pixel."""
    w = top_view(Lighting(view="normal"))
    mesh = geometry.plane(2.0)
    if with_tangents:
        mesh.tangents = np.tile(np.array([1.0, 0.0, 0.0, 1.0], np.float32), (4, 1))
    w.meshes["plane"] = mesh
    encoded = (np.array([tilt[0], tilt[1], 0.8]) + 1) / 2
    w.textures["n"] = TextureData(np.tile(encoded.astype(np.float32), (4, 4, 1)), srgb=False)
    ref = TextureRef("n", scale=(2.0, 2.0, 2.0, 1.0), bias=(-1.0, -1.0, -1.0, 0.0))
    w.materials["m"] = Material(textures={"normal": ref})
    w.spawn("/plane", MeshRenderer("plane", "m"))
    render_world(renderer, w)
    n = renderer.read_gbuffer()["rt1"][..., :3]
    np.testing.assert_allclose(n[4:-4, 4:-4].reshape(-1, 3), np.tile(expected, ((SIZE[0] - 8) ** 2, 1)), atol=4e-3)


def test_emissive_and_occlusion_maps(renderer: Renderer) -> None:
    w = top_view(Lighting(view="ao"))
    w.textures["e"] = TextureData(np.full((2, 2, 3), (2.0, 1.0, 0.5), np.float32), srgb=False)
    w.textures["o"] = TextureData(np.full((2, 2, 1), 64, np.uint8), srgb=False)
    w.materials["m"] = Material(textures={"emissiveColor": TextureRef("e"), "occlusion": TextureRef("o", channel="r")})
    w.spawn("/plane", MeshRenderer("plane", "m"))
    render_world(renderer, w)
    g = renderer.read_gbuffer()
    np.testing.assert_allclose(g["emissive"], np.broadcast_to([2.0, 1.0, 0.5], g["emissive"].shape), rtol=1e-3)
    assert (renderer.read_ldr()[..., 0] == 64).all()  # the "ao" view: material occlusion 64/255


def test_missing_texture_uses_the_fallback_once_warned(renderer: Renderer, caplog: pytest.LogCaptureFixture) -> None:
    w = top_view(Lighting(view="albedo"))
    w.materials["m"] = Material(textures={"diffuseColor": TextureRef("gone.png", fallback=(0.2, 0.4, 0.6, 1.0))})
    w.spawn("/plane", MeshRenderer("plane", "m"))
    with caplog.at_level(logging.WARNING, logger="engine.render.gbuffer"):
        system = render_world(renderer, w)
        system.process(w, 0.0)
    assert caplog.text.count("gone.png") == 1
    assert (albedo(renderer) == [u8(0.2), u8(0.4), u8(0.6)]).all()


def test_textures_are_uploaded_once_shared_and_released(renderer: Renderer) -> None:
    w = top_view(Lighting(view="albedo"))
    w.textures["q"] = TextureData(quadrants(), srgb=True)
    for name in ("a", "b"):
        w.materials[name] = Material(textures={"diffuseColor": TextureRef("q")})
    w.spawn("/a", MeshRenderer("plane", "a"), translation=(-0.5, 0, 0))
    w.spawn("/b", MeshRenderer("plane", "b"), translation=(0.5, 0, 0))
    system = render_world(renderer, w)
    system.process(w, 0.0)
    cache = renderer.textures
    assert cache.uploads == 1 and "q" in cache
    w.textures["q"].version += 1
    system.process(w, 0.0)
    assert cache.uploads == 2
    del w.textures["q"]
    system.process(w, 0.0)
    assert "q" not in cache and len(cache) == 0


# -- draws ------------------------------------------------------------------------------------


def test_point_instances_draw_like_separate_entities(renderer: Renderer) -> None:
    def world(instanced: bool) -> World:
        w = camera_world((0, 0, 6), (0, 0, 0), Lighting(view="normal"))
        w.meshes["ball"] = geometry.uv_sphere(0.4)
        places = [(-1.2, 0, 0), (0, 0.8, 0), (1.2, -0.5, 0)]
        if instanced:
            m = np.tile(np.eye(4, dtype=np.float32), (3, 1, 1))
            m[:, :3, 3] = places
            m[2, 0, 0] = -1.0  # mirrored: must still show its outside
            w.spawn("/points", PointInstances([InstanceBatch("ball", m)]), translation=(0, 0.2, 0))
        else:
            for i, p in enumerate(places):
                scale = (-1.0, 1.0, 1.0) if i == 2 else (1.0, 1.0, 1.0)
                w.spawn(f"/b{i}", MeshRenderer("ball"), translation=(p[0], p[1] + 0.2, p[2]), scale=scale)
        return w

    render_world(renderer, world(False))
    separate = renderer.read_gbuffer()
    render_world(renderer, world(True))
    instanced = renderer.read_gbuffer()
    np.testing.assert_allclose(instanced["depth"], separate["depth"], atol=1e-6)
    np.testing.assert_allclose(instanced["rt1"], separate["rt1"], atol=2e-3)
    assert (instanced["depth"] < 1).sum() > 100


def test_instance_buffers_are_uploaded_once_and_on_version_bumps(renderer: Renderer) -> None:
    w = camera_world((0, 0, 6), (0, 0, 0), Lighting(view="albedo"))
    w.meshes["ball"] = geometry.uv_sphere(0.3)
    m = np.tile(np.eye(4, dtype=np.float32), (2, 1, 1))
    m[1, 0, 3] = 1.0
    batch = InstanceBatch("ball", m)
    e = w.spawn("/points", PointInstances([batch]))
    system = render_world(renderer, w)
    system.process(w, 0.0)
    assert renderer.instances.uploads == 1 and len(renderer.instances) == 1
    before = int((renderer.read_gbuffer()["depth"] < 1).sum())
    batch.matrices = np.concatenate([m, m + np.array([[0, 0, 0, -1.5]] + [[0, 0, 0, 0]] * 3, np.float32)])
    batch.version += 1
    system.process(w, 0.0)
    assert renderer.instances.uploads == 2
    assert int((renderer.read_gbuffer()["depth"] < 1).sum()) > before
    w.remove_component(e, PointInstances)
    system.process(w, 0.0)
    assert len(renderer.instances) == 0


def test_geom_subset_groups_get_their_materials(renderer: Renderer) -> None:
    w = top_view(Lighting(view="albedo"))
    mesh = geometry.plane(2.0)
    mesh.groups = [(0, 1), (1, 1)]  # triangle 0: the lower-left half of the frame; 1: the upper right
    w.meshes["plane"] = mesh
    w.materials["red"] = Material(diffuse_color=(1, 0, 0))
    w.materials["blue"] = Material(diffuse_color=(0, 0, 1))
    w.spawn("/plane", MeshRenderer("plane", "red", materials=["red", "blue"]))
    render_world(renderer, w)
    a = albedo(renderer)
    h, wd = SIZE
    assert (a[4 * h // 5, wd // 5] == [255, 0, 0]).all()
    assert (a[h // 5, 4 * wd // 5] == [0, 0, 255]).all()
    # A group without a material key (or an unknown one) takes the renderer's material.
    w.spawn("/plane2", MeshRenderer("plane", "blue", materials=["nope"]), translation=(0, 0.1, 0))
    render_world(renderer, w)
    a = albedo(renderer)
    assert (a[4 * h // 5, wd // 5] == [0, 0, 255]).all() and (a[h // 5, 4 * wd // 5] == [0, 0, 255]).all()


def test_double_sided_surfaces_show_their_back_with_the_flipped_normal(renderer: Renderer) -> None:
    w = camera_world((0, -4, 0), (0, 0, 0), Lighting(view="normal"), camera=Camera(vertical_fov=0.4))
    w.meshes["plane"] = geometry.plane(4.0)
    e = w.spawn("/sheet", MeshRenderer("plane"))
    render_world(renderer, w)
    assert (renderer.read_gbuffer()["depth"] == 1.0).all(), "one-sided: seen from below, culled"
    w.component(e, MeshRenderer).double_sided = True
    render_world(renderer, w)
    g = renderer.read_gbuffer()
    assert (g["depth"] < 1.0).all()
    np.testing.assert_allclose(g["rt1"][..., 1], -1.0, atol=1e-3)


# -- settings ---------------------------------------------------------------------------------


def test_material_override_scales_and_offsets_roughness_and_metallic(renderer: Renderer) -> None:
    override = MaterialOverride(roughness_scale=0.5, roughness_offset=0.3, metallic_scale=0.0)
    w = top_view(Lighting(view="roughness"), override)
    w.materials["m"] = Material(roughness=0.6, metallic=1.0)
    w.spawn("/plane", MeshRenderer("plane", "m"))
    render_world(renderer, w)
    g = renderer.read_gbuffer()
    assert (g["rt0"][..., 3] == u8(0.6)).all()
    assert (g["rt1"][..., 3] == 0.0).all()


@pytest.mark.parametrize("mode", ["camera", "manual"])
def test_physical_exposure(renderer: Renderer, mode: str) -> None:
    """USD's exposure: iso 400, 1/4 s, f/2, +1 stop, responsivity 1: scale 2 * 0.25 * 4 / 4 = 0.5;
    manual EV100 1: 0.5 too. The linear HDR frame does not change."""
    camera = Camera(exposure=1.0, exposure_iso=400.0, exposure_time=0.25, exposure_f_stop=2.0)
    tonemap = Tonemap(curve="linear", exposure_mode=mode, ev100=1.0)
    w = top_view(Lighting(ambient=0.6, ambient_color=(1, 1, 1)), IBL(), tonemap, camera=camera)
    w.materials["m"] = Material(diffuse_color=(1, 1, 1), roughness=1.0)
    w.spawn("/plane", MeshRenderer("plane", "m"))
    render_world(renderer, w)
    hdr = renderer.read_hdr()
    x = np.clip(hdr * 0.5, 0, 1)
    expected = np.round(np.where(x <= 0.0031308, 12.92 * x, 1.055 * x ** (1 / 2.4) - 0.055) * 255)
    assert np.abs(renderer.read_ldr().astype(int) - expected).max() <= 1


def agx_reference(x: np.ndarray) -> np.ndarray:
    """Wrensch 2023's minimal AgX, in numpy (row vectors: GLSL's column-major mat3 transposed)."""
    inset = np.array(
        [
            [0.842479062253094, 0.0423282422610123, 0.0423756549057051],
            [0.0784335999999992, 0.878468636469772, 0.0784336],
            [0.0792237451477643, 0.0791661274605434, 0.879142973793104],
        ]
    )
    outset = np.array(
        [
            [1.19687900512017, -0.0528968517574562, -0.0529716355144438],
            [-0.0980208811401368, 1.15190312990417, -0.0980434501171241],
            [-0.0990297440797205, -0.0989611768448433, 1.15107367264116],
        ]
    )
    v = x @ inset
    v = np.clip(np.log2(np.maximum(v, 1e-10)), -12.47393, 4.026069)
    v = (v + 12.47393) / (4.026069 + 12.47393)
    v2, v4 = v * v, v**4
    v = 15.5 * v4 * v2 - 40.14 * v4 * v + 31.96 * v4 - 6.868 * v2 * v + 0.4298 * v2 + 0.1191 * v - 0.00232
    return np.clip(v @ outset, 0, 1) ** 2.2


def test_agx_curve(renderer: Renderer) -> None:
    w = camera_world((0, 0, 4), (0, 0, 0), Lighting(ambient=0.3), IBL(), Sky(),
                     Tonemap(curve="agx", exposure_mode="camera"))
    w.meshes["ball"] = geometry.uv_sphere()
    w.materials["m"] = Material(diffuse_color=(0.9, 0.4, 0.1), roughness=0.3)
    w.spawn("/ball", MeshRenderer("ball", "m"))
    add_sun(w, (1, 1, 1), illuminance=8.0)
    render_world(renderer, w)
    x = agx_reference(renderer.read_hdr().astype(np.float64))
    expected = np.round(np.where(x <= 0.0031308, 12.92 * x, 1.055 * x ** (1 / 2.4) - 0.055) * 255)
    assert np.abs(renderer.read_ldr().astype(int) - expected).max() <= 1


def test_progressive_views_add_up(renderer: Renderer) -> None:
    """none | direct | direct+diffuse | all: each adds one term, which the term views show alone."""
    w = camera_world((0, 0.5, 4), (0, 0, 0), Lighting(), IBL(specular_size=16, specular_levels=5), Sky())
    w.textures["sky"] = TextureData(np.linspace(0.2, 2.0, 16 * 32 * 3, dtype=np.float32).reshape(16, 32, 3), srgb=False)
    w.spawn("/dome", Environment(texture="sky"))
    w.meshes["ball"] = geometry.uv_sphere()
    w.materials["m"] = Material(diffuse_color=(0.8, 0.5, 0.3), roughness=0.4, metallic=0.3, emissive_color=(0.1, 0, 0))
    w.spawn("/ball", MeshRenderer("ball", "m"))
    add_sun(w, (1, 1, 1), illuminance=3.0)
    settings = w.component(w.entity("/camera"), Lighting)
    system = render_world(renderer, w)
    mask = renderer.read_gbuffer()["depth"] < 1
    images = {}
    for view in ("none", "direct", "direct+diffuse", "all", "lit", "ibl-diffuse", "ibl-specular"):
        settings.view = view
        system.process(w, 0.0)
        images[view] = renderer.read_hdr().astype(np.float64)
    tol = {"rtol": 2e-3, "atol": 2e-3}
    np.testing.assert_allclose(images["direct+diffuse"][mask], (images["direct"] + images["ibl-diffuse"])[mask], **tol)
    np.testing.assert_allclose(images["all"][mask], (images["direct+diffuse"] + images["ibl-specular"])[mask], **tol)
    np.testing.assert_array_equal(images["lit"], images["all"])
    np.testing.assert_allclose(images["none"][mask], np.broadcast_to([0.9, 0.5, 0.3], (mask.sum(), 3)), atol=3e-3)
    # The sky is drawn behind, the same in every progressive view.
    for view in ("none", "direct", "direct+diffuse"):
        np.testing.assert_array_equal(images[view][~mask], images["all"][~mask])
    assert images["all"][~mask].min() > 0.1


class HalfOcclusionPass(Pass):
    """Fills the lighting pass's ambient-occlusion slot with a constant 0.5 (in place of SSAO)."""

    name = "half-occlusion"
    writes = (Target(lighting.AMBIENT_OCCLUSION, 1, "f2"),)

    def run(self, frame: FrameData) -> None:
        self.targets[lighting.AMBIENT_OCCLUSION].write(np.full(SIZE, 0.5, np.float16).tobytes())


def test_ambient_occlusion_input_darkens_only_ambient_light(gl_ctx: moderngl.Context, shaders: ShaderLibrary) -> None:
    """The slot SSAO fills: a pass writing lighting.AMBIENT_OCCLUSION (here a constant 0.5, in a
    pipeline without SSAO) halves the image-based diffuse term and leaves direct light alone."""
    passes = [HalfOcclusionPass if cls is SSAOPass else cls for cls in PASSES]
    renderer = Renderer(gl_ctx, SIZE, shaders, passes)
    w = camera_world((0, 0, 4), (0, 0, 0), Lighting(view="ibl-diffuse"), IBL())
    w.meshes["ball"] = geometry.uv_sphere()
    w.materials["m"] = Material(diffuse_color=(0.8, 0.8, 0.8), roughness=0.5)
    w.spawn("/ball", MeshRenderer("ball", "m"))
    add_sun(w, (0, 0, 1), illuminance=3.0)
    settings = w.component(w.entity("/camera"), Lighting)
    try:
        plain = Renderer(gl_ctx, SIZE, shaders)  # the default pipeline: SSAO off on this camera
        render_world(plain, w)
        mask = plain.read_gbuffer()["depth"] < 1
        before = plain.read_hdr()
        settings.view = "direct"
        render_world(plain, w)
        direct = plain.read_hdr()
        plain.release()
        system = render_world(renderer, w)
        np.testing.assert_array_equal(renderer.read_hdr(), direct)
        settings.view = "ibl-diffuse"
        system.process(w, 0.0)
        np.testing.assert_allclose(renderer.read_hdr()[mask], before[mask] * 0.5, rtol=5e-3, atol=1e-3)
    finally:
        renderer.release()
