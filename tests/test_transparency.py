"""Materials beyond opaque metal/roughness on real GL (llvmpipe through EGL), tiny frames: blended
transparency (sorted and weighted OIT), cut-outs in the G-buffer and in shadows, glass, the
specular workflow and ior in the G-buffer, the clear coat lobe."""

from __future__ import annotations

import math
from collections.abc import Iterator

import moderngl
import numpy as np
import pytest
from render_helpers import add_sun, camera_world, ref_direct, render_world

from engine import geometry
from engine.components import Camera, Lighting, Material, MeshRenderer, TextureData, TextureRef
from engine.components.effects import Transparency
from engine.render.renderer import Renderer
from engine.render.shaders import ShaderLibrary
from engine.render.transparent import TransparentPass
from engine.world import World

SIZE = 48


@pytest.fixture
def renderer(gl_ctx: moderngl.Context, shaders: ShaderLibrary) -> Iterator[Renderer]:
    r = Renderer(gl_ctx, (SIZE, SIZE), shaders)
    yield r
    r.release()


def dark(*settings: object) -> World:
    """A camera at z = 4 looking down -z, no light at all (no ambient, no rig)."""
    return camera_world((0, 0, 4), (0, 0, 0), Lighting(ambient=0.0, default_light=False), *settings,
                        camera=Camera(vertical_fov=0.5))


def pane(w: World, name: str, material: Material, z: float, size: float = 4.0) -> None:
    """A square facing the camera (+z) at depth z."""
    from render_helpers import rotation_with_z

    if "pane" not in w.meshes:
        w.meshes["pane"] = geometry.plane(1.0)
    w.materials[name] = material
    w.spawn(f"/{name}", MeshRenderer("pane", name), translation=(0.0, 0.0, z), scale=(size, size, size),
            rotation=rotation_with_z((0.0, -1.0, 0.0), up=(0.0, 0.0, 1.0)))


def glow(color: tuple[float, float, float], **fields: object) -> Material:
    """An unlit surface: black albedo, its colour as emission (dielectric f0 0: no reflection)."""
    return Material(diffuse_color=(0.0, 0.0, 0.0), emissive_color=color, ior=1.0, **fields)  # type: ignore[arg-type]


def centre(r: Renderer) -> np.ndarray:
    return r.read_hdr()[SIZE // 2 - 2 : SIZE // 2 + 2, SIZE // 2 - 2 : SIZE // 2 + 2].reshape(-1, 3)


@pytest.mark.parametrize("mode", ["sorted", "weighted"])
def test_a_half_opaque_red_pane_over_white_shows_half_of_each(renderer: Renderer, mode: str) -> None:
    w = dark(Transparency(mode=mode))
    pane(w, "white", glow((1.0, 1.0, 1.0)), z=-1.0)
    pane(w, "red", glow((1.0, 0.0, 0.0), opacity=0.5), z=1.0)
    render_world(renderer, w)
    np.testing.assert_allclose(centre(renderer), np.broadcast_to([1.0, 0.5, 0.5], (16, 3)), atol=2e-3)
    assert (renderer.read_gbuffer()["depth"] < 1.0).all() and len(renderer.find(TransparentPass).drawn) == 1


def test_sorted_panes_blend_back_to_front_whatever_the_order_they_come_in(renderer: Renderer) -> None:
    expected = 0.5 * np.array([1.0, 0.0, 0.0]) + 0.5 * (0.5 * np.array([0.0, 0.0, 1.0]) + 0.5 * np.ones(3))
    for order in ((("red", 1.0), ("blue", 0.0)), (("blue", 0.0), ("red", 1.0))):
        w = dark()
        pane(w, "white", glow((1.0, 1.0, 1.0)), z=-1.0)
        for name, z in order:
            pane(w, name, glow((1.0, 0.0, 0.0) if name == "red" else (0.0, 0.0, 1.0), opacity=0.5), z=z)
        render_world(renderer, w)
        np.testing.assert_allclose(centre(renderer), np.broadcast_to(expected, (16, 3)), atol=2e-3)
        assert [p.material.emissive_color[0] for p in renderer.find(TransparentPass).drawn] == [0.0, 1.0]


def test_weighted_oit_is_order_free_and_close_to_sorted(renderer: Renderer) -> None:
    results = []
    for mode in ("sorted", "weighted"):
        w = dark(Transparency(mode=mode))
        pane(w, "white", glow((1.0, 1.0, 1.0)), z=-1.0)
        pane(w, "red", glow((1.0, 0.0, 0.0), opacity=0.5), z=1.0)
        pane(w, "blue", glow((0.0, 0.0, 1.0), opacity=0.5), z=0.0)
        render_world(renderer, w)
        results.append(centre(renderer).mean(axis=0))
    # Both cover the same: the white shows through at exactly (1 - 0.5)^2 either way.
    assert results[1][1] == pytest.approx(0.25, abs=2e-3)
    np.testing.assert_allclose(results[1], results[0], atol=0.15)


def test_a_transparent_surface_is_lit_by_the_lights(renderer: Renderer) -> None:
    """A 50 % white Lambert pane lit head-on by a sun of illuminance 2 over a black background:
    half of what the opaque pane reflects (the BRDF reference of tests/render_helpers.py)."""
    lit = {}
    for opacity in (1.0, 0.5):
        w = dark()
        add_sun(w, (0.0, 0.0, 1.0), illuminance=2.0)
        pane(w, "p", Material(diffuse_color=(1.0, 1.0, 1.0), roughness=1.0, opacity=opacity), z=0.0)
        render_world(renderer, w)
        lit[opacity] = centre(renderer).mean(axis=0)
    n = np.array([0.0, 0.0, 1.0])
    expected = ref_direct(n, n, n, albedo=1.0, roughness=1.0, metallic=0.0, irradiance=2.0)
    np.testing.assert_allclose(lit[1.0], expected, rtol=5e-3)
    np.testing.assert_allclose(lit[0.5], 0.5 * expected, rtol=5e-3)


def checker_opacity(w: World) -> TextureRef:
    """A 2 x 1 texture: left texel opacity 0, right 1 (nearest enough at this size)."""
    w.textures["cut"] = TextureData(np.array([[[0], [255]]], dtype=np.uint8), srgb=False)
    return TextureRef(texture="cut", channel="r", wrap_s="clamp", wrap_t="clamp")


def test_opacity_threshold_cuts_out_the_g_buffer_and_the_shadow(renderer: Renderer) -> None:
    from render_helpers import rotation_with_z

    w = camera_world((0, 6, 0), (0, 0, 0), Lighting(ambient=0.0, default_light=False),
                     camera=Camera(vertical_fov=0.9))
    from engine.components.effects import Shadows

    camera = w.entity("/camera")
    assert camera is not None
    w.add_component(camera, Shadows(resolution=256, cascades=1))
    add_sun(w, (0.0, 1.0, 0.0), illuminance=3.0)
    w.meshes["floor"] = geometry.plane(20.0)
    w.meshes["plate"] = geometry.plane(1.0)
    w.materials["floor"] = Material(diffuse_color=(1.0, 1.0, 1.0), roughness=1.0)
    w.materials["cut"] = Material(diffuse_color=(1.0, 1.0, 1.0), opacity_threshold=0.5,
                                  textures={"opacity": checker_opacity(w)})
    w.spawn("/floor", MeshRenderer("floor", "floor"))
    w.spawn("/plate", MeshRenderer("plate", "cut", double_sided=True), translation=(0.0, 2.0, 0.0),
            scale=(2.0, 1.0, 2.0), rotation=rotation_with_z((0.0, 0.0, 1.0)))
    render_world(renderer, w)
    g = renderer.read_gbuffer()
    hdr = renderer.read_hdr()
    rows = slice(SIZE // 2 - 3, SIZE // 2 + 3)
    # The plate's opaque half is nearer than the floor; its cut half shows the floor, and the
    # floor under it is lit (the sun passes), while under the opaque half it is in shadow.
    depth_plate, depth_floor = g["depth"][rows, SIZE // 2 + 4].mean(), g["depth"][rows, SIZE // 2 - 4].mean()
    assert depth_plate < depth_floor
    assert hdr[rows, SIZE // 2 - 4, 1].min() > 0.5  # the floor seen through the cut, sunlit
    assert g["rt0"][rows, SIZE // 2 - 4, 0].min() == 255  # the floor's albedo there, not the plate's


def test_glass_shows_the_frame_behind_through_fresnel(renderer: Renderer) -> None:
    """Clear glass (albedo 1, ior 1.5, roughness 0) seen head-on over a glowing wall, nothing to
    reflect: the wall times 1 - F(0) = 0.96."""
    w = dark()
    pane(w, "wall", glow((0.2, 0.6, 1.0)), z=-1.0)
    pane(w, "glass", Material(diffuse_color=(1.0, 1.0, 1.0), roughness=0.0, transmission=1.0, ior=1.5), z=1.0,
         size=1.0)
    render_world(renderer, w)
    np.testing.assert_allclose(centre(renderer), np.broadcast_to(np.array([0.2, 0.6, 1.0]) * 0.96, (16, 3)),
                               rtol=5e-3)
    drawn = renderer.find(TransparentPass).drawn
    assert len(drawn) == 1 and drawn[0].material.transmission == 1.0


def test_glass_shows_radiance_above_1_unclamped(renderer: Renderer) -> None:
    """The copy of the frame that glass refracts keeps half floats: a wall of radiance 10 behind
    clear glass shows 10 * 0.96, not a value clamped to 1 (an 8-bit copy would)."""
    w = dark()
    pane(w, "wall", glow((10.0, 4.0, 2.0)), z=-1.0)
    pane(w, "glass", Material(diffuse_color=(1.0, 1.0, 1.0), roughness=0.0, transmission=1.0, ior=1.5), z=1.0,
         size=1.0)
    render_world(renderer, w)
    np.testing.assert_allclose(centre(renderer), np.broadcast_to(np.array([10.0, 4.0, 2.0]) * 0.96, (16, 3)),
                               rtol=5e-3)


# -- the G-buffer's new layers -------------------------------------------------------------------


def head_on(material: Material, illuminance: float = 2.0) -> World:
    """`material` on a pane lit head-on by a point-like sun (angle 0), without the multi-scatter
    compensation (so that the lobes are the single-scattering BRDF of the reference)."""
    from engine.components import DirectionalLight

    w = camera_world((0, 0, 4), (0, 0, 0), Lighting(ambient=0.0, default_light=False, multiscatter=False),
                     camera=Camera(vertical_fov=0.5))
    sun = add_sun(w, (0.0, 0.0, 1.0), illuminance=illuminance)
    w.component(sun, DirectionalLight).angle = 0.0
    pane(w, "m", material, z=0.0)
    return w


def view_directions(w: World, r: Renderer) -> np.ndarray:
    """(H, W, 3) unit directions from the pane (z = 0) toward the camera, per pixel."""
    from render_helpers import pixel_rays

    _, rays = pixel_rays(w, r)
    return -rays


def ggx(noh: np.ndarray, a: float) -> np.ndarray:
    return a * a / (math.pi * (noh * noh * (a * a - 1) + 1) ** 2)


def stored(value: float) -> float:
    """What an 8-bit G-buffer channel keeps of `value`."""
    return round(value * 255) / 255


def test_specular_workflow_and_ior_set_f0(renderer: Renderer) -> None:
    """Lit by a sun straight behind the camera: Lo = E (albedo (1 - F) / pi + D V F) per pixel, with
    the G-buffer's 8-bit roughness and f0, D GGX and V Smith as tests/render_helpers.py's."""
    roughness, albedo, e = 0.5, 0.2, 2.0
    for material, f0 in (
        (Material(diffuse_color=(albedo,) * 3, roughness=roughness, specular_color=(0.5, 0.25, 0.0), metallic=1.0),
         np.array([0.5, 0.25, 0.0])),  # the specular workflow ignores metallic
        (Material(diffuse_color=(albedo,) * 3, roughness=roughness, ior=2.0), np.full(3, 1.0 / 9.0)),
    ):
        w = head_on(material, e)
        render_world(renderer, w)
        g = renderer.read_gbuffer()
        np.testing.assert_allclose(g["rt3"][SIZE // 2, SIZE // 2, :3] / 255.0, f0, atol=1 / 255)
        assert g["rt1"][SIZE // 2, SIZE // 2, 3] == 0.0
        f0_stored = np.round(f0 * 255) / 255
        v = view_directions(w, renderer)
        n = np.broadcast_to([0.0, 0.0, 1.0], v.shape)
        h = v + n
        h /= np.linalg.norm(h, axis=-1, keepdims=True)
        voh = np.sum(v * h, -1)[..., None]
        f = f0_stored + (1 - f0_stored) * (1 - voh) ** 5
        a = stored(roughness) ** 2
        nov = v[..., 2:3]
        vis = 0.5 / (1.0 * np.sqrt(nov**2 * (1 - a * a) + a * a) + nov * 1.0)
        expected = e * (albedo * (1 - f) / math.pi + ggx(h[..., 2:3], a) * vis * f)
        np.testing.assert_allclose(renderer.read_hdr(), expected, rtol=3e-3, atol=1e-4)


def test_clear_coat_adds_a_sharp_lobe_over_a_rough_base(renderer: Renderer) -> None:
    """A rough white base (roughness 1) under a clear coat of roughness 0.1, lit by a sun straight
    behind the camera: the coat adds D_coat V_Kelemen Fc (Fc = 0.04 Schlick, the clear coat model of
    Filament) and lets 1 - Fc of the base through; per pixel against that reference."""
    e = 2.0
    base = Material(diffuse_color=(1.0, 1.0, 1.0), roughness=1.0)
    coated = Material(diffuse_color=(1.0, 1.0, 1.0), roughness=1.0, clearcoat=1.0, clearcoat_roughness=0.1)
    render_world(renderer, head_on(base, e))
    plain = renderer.read_hdr()
    w = head_on(coated, e)
    render_world(renderer, w)
    g = renderer.read_gbuffer()
    assert g["rt3"][SIZE // 2, SIZE // 2, 3] == 255 and g["coat"][SIZE // 2, SIZE // 2] == round(0.1 * 255)
    v = view_directions(w, renderer)
    n = np.array([0.0, 0.0, 1.0])
    h = v + n
    h /= np.linalg.norm(h, axis=-1, keepdims=True)
    loh = h @ n  # L is n here
    fc = (0.04 + 0.96 * (1 - loh) ** 5)[..., None]
    coat = ggx(h[..., 2:3], stored(0.1) ** 2) * (0.25 / loh[..., None] ** 2) * fc * e
    np.testing.assert_allclose(renderer.read_hdr(), plain * (1 - fc) + coat, rtol=1e-2, atol=1e-3)
    assert coat.max() > 10 * plain.max()  # a real highlight


def test_vertex_colours_replace_the_albedo_and_their_opacity_blends(renderer: Renderer) -> None:
    """A pane 4 m wide whose vertex colours go from red (left edge) to blue (right edge), lit so
    that a white albedo reflects exactly its colour (E = pi, f0 = 0 at ior 1): each pixel shows the
    colour interpolated at its x; with vertex opacity 0.5 the pane goes to the transparent pass and
    shows half over the white wall behind."""
    from render_helpers import pixel_rays, rotation_with_z

    for opacity in (1.0, 0.5):
        w = dark()
        add_sun(w, (0.0, 0.0, 1.0), illuminance=math.pi)
        pane(w, "wall", glow((1.0, 1.0, 1.0)), z=-1.0)
        mesh = geometry.plane(1.0)
        x = mesh.positions[:, 0]
        colors = np.zeros((len(x), 4), dtype=np.float32)
        colors[:, 0] = x < 0
        colors[:, 2] = x > 0
        colors[:, 3] = opacity
        mesh.colors = colors
        w.meshes["coloured"] = mesh
        w.materials["vc"] = Material(diffuse_color=(1.0, 1.0, 1.0), roughness=1.0, vertex_color=True, ior=1.0)
        w.spawn("/coloured", MeshRenderer("coloured", "vc"), translation=(0.0, 0.0, 0.0), scale=(4.0, 4.0, 4.0),
                rotation=rotation_with_z((0.0, -1.0, 0.0), up=(0.0, 0.0, 1.0)))
        render_world(renderer, w)
        hdr = renderer.read_hdr()
        eye, rays = pixel_rays(w, renderer)
        hit_x = (eye + rays * (-eye[2] / rays[..., 2])[..., None])[..., 0]
        t = np.clip((hit_x + 2.0) / 4.0, 0.0, 1.0)
        colour = np.stack([1.0 - t, np.zeros_like(t), t], axis=-1)
        expected = opacity * colour + (1.0 - opacity)
        rows = slice(SIZE // 2 - 4, SIZE // 2 + 4)
        np.testing.assert_allclose(hdr[rows], expected[rows], atol=0.02)
        assert (len(renderer.find(TransparentPass).drawn) == 1) == (opacity < 1.0)


QUAD = """#usda 1.0
(
    metersPerUnit = 1
    upAxis = "Y"
)
def Camera "Cam"
{{
    double3 xformOp:translate = (0, 0, 4)
    uniform token[] xformOpOrder = ["xformOp:translate"]
}}
def DistantLight "Sun"
{{
    float inputs:intensity = 3.14159265
    float inputs:angle = 0
}}
def Mesh "Quad" {extra}
{{
    int[] faceVertexCounts = [4]
    int[] faceVertexIndices = [0, 1, 2, 3]
    point3f[] points = [(-1, -1, 0), (1, -1, 0), (1, 1, 0), (-1, 1, 0)]
    uniform token subdivisionScheme = "none"
{body}
}}
"""


def test_per_vertex_display_color_and_a_primvar_reader_colour_the_mesh(tmp_path, renderer: Renderer) -> None:
    """Through usd-core: a quad whose displayColor is per vertex (red left, blue right) draws them
    interpolated (not their mean); a UsdPreviewSurface whose diffuseColor comes from a
    UsdPrimvarReader_float3 of a primvar 'tint' does the same from that primvar; a uniform
    displayOpacity of 0.5 sends the quad to the transparent pass."""
    from engine.app import App
    from engine.scene.load import load_scene
    from engine.systems.render import RenderSystem

    colours = ('color3f[] primvars:displayColor = [(1, 0, 0), (0, 0, 1), (0, 0, 1), (1, 0, 0)] '
               '(interpolation = "vertex")')
    material = """
    rel material:binding = </Looks/M>
    color3f[] primvars:tint = [(1, 0, 0), (0, 0, 1), (0, 0, 1), (1, 0, 0)] (interpolation = "vertex")
"""
    looks = """
def Scope "Looks"
{
    def Material "M"
    {
        token outputs:surface.connect = </Looks/M/S.outputs:surface>
        def Shader "S"
        {
            uniform token info:id = "UsdPreviewSurface"
            color3f inputs:diffuseColor.connect = </Looks/M/R.outputs:result>
            float inputs:roughness = 1
            float inputs:ior = 1
            token outputs:surface
        }
        def Shader "R"
        {
            uniform token info:id = "UsdPrimvarReader_float3"
            string inputs:varname = "tint"
            float3 outputs:result
        }
    }
}
"""
    opacity = 'float[] primvars:displayOpacity = [0.5] (interpolation = "uniform")'
    cases = {
        "display": (colours, "", ""),
        "reader": (material, '( prepend apiSchemas = ["MaterialBindingAPI"] )', looks),
        "opacity": (colours + "\n    " + opacity, "", ""),
    }
    for name, (body, extra, tail) in cases.items():
        path = tmp_path / f"{name}.usda"
        path.write_text(QUAD.format(extra=extra, body="    " + body) + tail)
        w = World(name)
        load_scene(path, w)
        App(w, render=RenderSystem(renderer)).run(1)
        hdr = renderer.read_hdr()
        left, right = hdr[SIZE // 2, 6], hdr[SIZE // 2, SIZE - 7]
        contrast = 0.2 if name == "opacity" else 0.4  # half of it over the sky at half opacity
        assert left[0] - left[2] > contrast and right[2] - right[0] > contrast, (name, left, right)  # not a mean
        assert (len(renderer.find(TransparentPass).drawn) == 1) == (name == "opacity"), name
        w.close()
