"""SSAO (engine/render/ssao.py, shaders/ssao/): settings, shaders on tiny frames, and error against
the ray-traced reference (tests/raytrace_ao.py).

Scenes are 128 x 96 on llvmpipe. Every AO compared is the pass's own output buffer (``SSAOPass.read``);
the reference traces 256 cosine-weighted rays from each visible pixel's point within the same radius.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterator

import moderngl
import numpy as np
import pytest
from pxr import Sdf, UsdGeom
from raytrace_ao import pixel_points, reference_ao, trace_ao
from render_helpers import add_sun, camera_world, render_world, rotation_with_z
from usd_helpers import new_stage

from engine import geometry
from engine.components import Camera, MeshRenderer
from engine.components.effects import IBL, SSAO, Lighting, Tonemap
from engine.render import ssao
from engine.render.renderer import Renderer
from engine.render.ssao import SSAOPass
from engine.scene import load_scene
from engine.settings import SettingError, default_catalog, validate
from engine.world import World

SIZE = (128, 96)
RADIUS = 1.0
#: The two modes the issue sets the bar for at full size, and the half-size variant of each (the
#: GTAO default: tests below).
MODES = {
    "gtao": SSAO(mode="gtao", radius=RADIUS, half_res=False),
    "hemisphere-144": SSAO(mode="hemisphere", samples=144, radius=RADIUS, half_res=False),
    "gtao-half": SSAO(mode="gtao", radius=RADIUS, half_res=True),
    "hemisphere-16-half": SSAO(mode="hemisphere", samples=16, radius=RADIUS, half_res=True),
}
#: Rotations turning geometry.plane's +Y normal to +Z and to +X.
FACING_Z = rotation_with_z((0, -1, 0), (0, 0, 1))
FACING_X = rotation_with_z((0, -1, 0), (1, 0, 0))


@pytest.fixture(scope="module")
def renderer(gl_ctx: moderngl.Context) -> Iterator[Renderer]:
    r = Renderer(gl_ctx, SIZE)
    yield r
    r.release()


def ssao_pass(renderer: Renderer) -> SSAOPass:
    return renderer.find(SSAOPass)


def copy(settings: SSAO, **changes: object) -> SSAO:
    out = dataclasses.replace(settings)
    for key, value in changes.items():
        setattr(out, key, value)
    return out


def sphere_on_plane(settings: SSAO | None, view: str = "ao") -> World:
    extra = [settings] if settings is not None else []
    w = camera_world((0.0, 1.6, 4.2), (0.0, 0.6, 0.0), Lighting(view=view), Tonemap(), *extra,
                     camera=Camera(vertical_fov=0.7))
    w.meshes["sphere"] = geometry.uv_sphere(0.75, segments=48, rings=24)
    w.meshes["floor"] = geometry.plane(8.0)
    w.spawn("/ball", MeshRenderer("sphere"), translation=(0.0, 0.75, 0.0))
    w.spawn("/floor", MeshRenderer("floor"))
    return w


def box_in_corner(settings: SSAO | None) -> World:
    extra = [settings] if settings is not None else []
    w = camera_world((2.2, 2.4, 3.2), (-0.6, 0.4, -0.6), Lighting(view="ao"), Tonemap(), *extra,
                     camera=Camera(vertical_fov=0.9))
    w.meshes["floor"] = geometry.plane(6.0)
    w.meshes["box"] = geometry.box(1.0)
    w.spawn("/floor", MeshRenderer("floor"))
    # Walls: the plane's +Y normal turned to +Z (back wall) and to +X (left wall).
    w.spawn("/back", MeshRenderer("floor"), translation=(0.0, 3.0, -1.5), rotation=FACING_Z)
    w.spawn("/left", MeshRenderer("floor"), translation=(-1.5, 3.0, 0.0), rotation=FACING_X)
    w.spawn("/box", MeshRenderer("box"), translation=(-1.0, 0.5, -1.0))
    return w


def render_ao(renderer: Renderer, world: World) -> np.ndarray:
    render_world(renderer, world)
    return ssao_pass(renderer).read()


# -- settings -----------------------------------------------------------------------------------


def test_settings_are_an_effect_on_by_default() -> None:
    catalog = default_catalog()
    assert catalog.types["ssao"] is SSAO
    assert any(isinstance(c, SSAO) and c.enabled for c in catalog.defaults())
    components: dict[type, object] = {}
    catalog.apply(components, [catalog.parse_override("ssao.radius=0.25")])
    assert isinstance(components[SSAO], SSAO) and components[SSAO].radius == 0.25


def test_usd_authors_the_settings(tmp_path) -> None:
    stage, path = new_stage(tmp_path)
    prim = UsdGeom.Camera.Define(stage, "/Cam").GetPrim()
    prim.CreateAttribute("engine:ssao:radius", Sdf.ValueTypeNames.Float).Set(0.25)
    prim.CreateAttribute("engine:ssao:mode", Sdf.ValueTypeNames.String).Set("hemisphere")
    stage.GetRootLayer().Save()
    world = World("ssao-usd")
    try:
        load_scene(path, world)
        settings = world.component(world.entity("/Cam"), SSAO)
        assert settings.radius == 0.25 and settings.mode == "hemisphere"
    finally:
        world.close()


@pytest.mark.parametrize(
    "changes", [{"mode": "hbao"}, {"samples": 0}, {"radius": 0.0}, {"bias": 1.0}, {"apply": "all"}, {"steps": 65}]
)
def test_bad_settings_name_the_field(changes: dict[str, object]) -> None:
    with pytest.raises(SettingError, match="SSAO." + next(iter(changes))):
        validate(copy(SSAO(), **changes))
    with pytest.raises(SettingError, match="SSAO." + next(iter(changes))):
        SSAO(**changes)  # type: ignore[arg-type]


# -- the reference ------------------------------------------------------------------------------


def test_reference_of_a_point_on_an_open_plane_and_in_a_right_angle() -> None:
    floor = np.array([[[-9, 0, -9], [-9, 0, 9], [9, 0, 9]], [[-9, 0, -9], [9, 0, 9], [9, 0, -9]]], float)
    wall = floor[:, :, [1, 0, 2]]  # the plane x = 0
    points = np.array([[0.5, 0.0, 0.0], [1e-3, 0.0, 0.0]])
    up = np.array([[0.0, 1.0, 0.0]] * 2)
    np.testing.assert_allclose(trace_ao(points, up, floor, 1.0), 1.0)
    ao = trace_ao(points, up, np.concatenate([floor, wall]), 0.25, rays=1024)
    assert ao[0] == 1.0  # the wall is 0.5 m away, beyond the radius
    assert abs(ao[1] - 0.5) < 0.04  # at the foot of the wall half the cosine-weighted hemisphere is blocked


# -- the pass -----------------------------------------------------------------------------------


@pytest.mark.parametrize("mode", ["gtao", "hemisphere-144"])
def test_open_plane_has_no_occlusion(renderer: Renderer, mode: str) -> None:
    w = camera_world((0.0, 1.6, 4.2), (0.0, 0.6, 0.0), Lighting(view="ao"), Tonemap(), copy(MODES[mode]),
                     camera=Camera(vertical_fov=0.7))
    w.meshes["floor"] = geometry.plane(40.0)
    w.spawn("/floor", MeshRenderer("floor"))
    ao = render_ao(renderer, w)
    drawn = renderer.read_gbuffer()["depth"] < 1.0
    inner = np.zeros_like(drawn)
    inner[6:-6, 6:-6] = True
    assert drawn[inner].mean() > 0.5
    assert np.abs(ao[drawn & inner] - 1.0).max() <= 0.02


@pytest.mark.parametrize("scene", ["sphere_on_plane", "box_in_corner"])
@pytest.mark.parametrize("mode", sorted(MODES))
def test_error_against_the_ray_traced_reference(renderer: Renderer, scene: str, mode: str) -> None:
    build = sphere_on_plane if scene == "sphere_on_plane" else box_in_corner
    world = build(copy(MODES[mode]))
    system = render_world(renderer, world)
    ao = ssao_pass(renderer).read()
    assert system.last_frame is not None
    ref = reference_ao(renderer, system.last_frame, world, RADIUS)
    drawn = np.isfinite(ref)
    mae = float(np.abs(ao - ref)[drawn].mean())
    assert mae <= 0.08, f"{scene} {mode}: mean absolute error {mae:.3f}"

    # Darker toward the contact: floor pixels binned by distance from the object's footprint.
    _mask, points, normals = pixel_points(renderer, system.last_frame)
    floor = (normals[:, 1] > 0.99) & (np.abs(points[:, 1]) < 1e-2)
    x, z = points[:, 0], points[:, 2]
    if scene == "sphere_on_plane":
        distance = np.hypot(x, z)  # the ball touches the floor at the origin
        bins = ((0.0, 0.6), (0.8, 1.2), (2.0, 99.0))
        open_floor = floor
    else:  # the box covers x, z in [-1.5, -0.5]; the walls are x = -1.5 and z = -1.5
        distance = np.hypot(np.maximum(x + 0.5, 0.0), np.maximum(z + 0.5, 0.0))
        bins = ((0.0, 0.15), (0.4, 0.7), (1.2, 99.0))
        open_floor = floor & (x > -1.2) & (z > -1.2)
    values = ao[drawn]
    means = [values[open_floor & (distance >= lo) & (distance < hi)].mean() for lo, hi in bins]
    assert means[0] < means[1] - 0.05 and means[1] < means[2], means


def test_contact_occlusion_at_the_default_quality_is_within_a_tenth_of_the_reference(gl_ctx) -> None:
    """Near the contact of a 1 m ball resting on a floor (where the ray-traced AO is below 0.8) the
    default GTAO is on average at most 0.10 brighter than the reference; the old default, 2 slices
    x 4 steps at full size, was 0.17 brighter there."""
    renderer = Renderer(gl_ctx, (192, 144))
    try:
        def ball(settings: SSAO) -> World:
            w = camera_world((0.0, 2.0, 5.5), (0.0, 0.8, 0.0), Lighting(view="ao"), Tonemap(), settings,
                             camera=Camera(vertical_fov=0.7))
            w.meshes["sphere"] = geometry.uv_sphere(1.0, segments=64, rings=32)
            w.meshes["floor"] = geometry.plane(10.0)
            w.spawn("/ball", MeshRenderer("sphere"), translation=(0.0, 1.0, 0.0))
            w.spawn("/floor", MeshRenderer("floor"))
            return w

        biases = {}
        ref = None
        for name, settings in (("default", SSAO(radius=1.0)),
                               ("old", SSAO(radius=1.0, slices=2, steps=4, half_res=False))):
            w = ball(settings)
            system = render_world(renderer, w)
            ao = ssao_pass(renderer).read()
            if ref is None:
                assert system.last_frame is not None
                ref = reference_ao(renderer, system.last_frame, w, 1.0)
            near = np.isfinite(ref) & (ref < 0.8)
            assert near.sum() > 500
            biases[name] = float((ao - ref)[near].mean())
        assert abs(biases["default"]) <= 0.10, biases
        assert biases["old"] > 0.12, biases  # the measurement sees what the issue saw
    finally:
        renderer.release()


def test_blur_does_not_cross_a_depth_discontinuity(gl_ctx: moderngl.Context) -> None:
    """Synthetic geometry: the left half a near plane (1 m) with AO 0, the right half a far wall
    (10 m) with AO 1, both facing the camera; the blur must keep each side's value."""
    renderer = Renderer(gl_ctx, (64, 32))
    try:
        step = ssao_pass(renderer)
        settings = SSAO(blur_radius=8)
        own = step._own((64, 32))
        geometry_ = np.zeros((32, 64, 4), np.float32)
        geometry_[..., 2] = 1.0
        geometry_[:, :32, 3] = 1.0
        geometry_[:, 32:, 3] = 10.0
        own["geometry"].write(geometry_.tobytes())
        source = np.ones((32, 64), np.float16)
        source[:, :32] = 0.0
        own["a"].write(source.tobytes())
        common = {"u_full_size": (64.0, 32.0), "u_proj_scale": (1.0, 2.0), "u_depth_tolerance": settings.blur_depth}
        d = ssao.defines(settings)
        step.gpu.dispatch(step.shaders.compute("ssao/blur.comp", d), (64, 32),
                          textures=[("u_geometry", own["geometry"]), ("u_source", own["a"])],
                          images=[(own["b"], False, True, 0)], uniforms={**common, "u_axis": (1, 0)})
        out = np.frombuffer(own["b"].read(), np.float16).reshape(32, 64).astype(np.float32)
        np.testing.assert_allclose(out[:, :32], 0.0, atol=1e-3)
        np.testing.assert_allclose(out[:, 32:], 1.0, atol=1e-3)
    finally:
        renderer.release()


def test_foreground_edge_does_not_darken_the_far_wall(renderer: Renderer) -> None:
    """A box 2 m in front of a wall: the wall around its silhouette stays open, blurred or not, at
    full and half resolution (range check / falloff, then edge-stopping blur and upsample)."""
    for settings in (MODES["gtao"], MODES["hemisphere-144"], MODES["gtao-half"], MODES["hemisphere-16-half"]):
        w = camera_world((0.0, 0.0, 3.0), (0.0, 0.0, 0.0), Lighting(view="ao"), Tonemap(), copy(settings))
        w.meshes["wall"] = geometry.plane(30.0)
        w.meshes["box"] = geometry.box(1.0)
        w.spawn("/wall", MeshRenderer("wall"), translation=(0.0, 0.0, -2.0), rotation=FACING_Z)
        w.spawn("/box", MeshRenderer("box"))
        ao = render_ao(renderer, w)
        depth = renderer.read_gbuffer()["depth"]
        wall = depth > depth.min() + 0.5 * (depth.max() - depth.min())
        assert wall.mean() > 0.3
        assert ao[wall].min() >= 0.98, (settings, ao[wall].min())


@pytest.mark.parametrize("mode", sorted(MODES))
def test_no_nan_or_inf_including_sky(renderer: Renderer, mode: str) -> None:
    w = sphere_on_plane(copy(MODES[mode]))
    ao = render_ao(renderer, w)
    depth = renderer.read_gbuffer()["depth"]
    assert np.isfinite(ao).all() and ao.min() >= 0.0 and ao.max() <= 1.0
    assert (depth >= 1.0).any() and (ao[depth >= 1.0] == 1.0).all()
    # The `ao` view shows the same buffer, linear, in all three channels (as `--view ao` writes .npy).
    hdr = renderer.read_hdr()
    np.testing.assert_allclose(hdr, np.repeat(ao[..., None], 3, axis=-1), atol=1e-3)


@pytest.mark.parametrize("samples", [12, 144, 1024])
def test_the_seeds_sample_counts_run(gl_ctx: moderngl.Context, samples: int) -> None:
    renderer = Renderer(gl_ctx, (48, 32))
    try:
        ao = render_ao(renderer, sphere_on_plane(SSAO(mode="hemisphere", samples=samples, blur=False)))
        assert np.isfinite(ao).all() and ao.min() < 0.8
    finally:
        renderer.release()


def test_noise_changes_each_frame_and_restarts_at_a_cut(renderer: Renderer) -> None:
    w = sphere_on_plane(SSAO(mode="hemisphere", samples=12, blur=False))
    system = render_world(renderer, w)  # the first frame: no history, as after a cut
    first = ssao_pass(renderer).read()
    system.process(w, 0.0)  # the next frame of the same camera
    second = ssao_pass(renderer).read()
    assert np.abs(first - second).max() > 0.05
    system.cut()
    system.process(w, 0.0)
    np.testing.assert_array_equal(ssao_pass(renderer).read(), first)  # the sequence starts again


def test_ao_darkens_ambient_light_only_unless_final(renderer: Renderer) -> None:
    def lit(view: str, settings: SSAO | None) -> np.ndarray:
        w = sphere_on_plane(settings, view)
        camera = w.entity("/camera")
        w.add_component(camera, IBL(specular_size=16, specular_levels=3, specular_samples=8, cache=False))
        add_sun(w, (0.3, 1.0, 0.4))
        render_world(renderer, w)
        return renderer.read_hdr()

    on, off = SSAO(radius=RADIUS), None
    occluded = render_ao(renderer, sphere_on_plane(copy(on))) < 0.6
    assert occluded.sum() > 20
    # The direct light does not see the AO; the image-based light does, diffuse and specular.
    np.testing.assert_allclose(lit("direct", copy(on)), lit("direct", off), rtol=1e-3, atol=1e-4)
    for view in ("ibl-diffuse", "ibl-specular"):
        with_ao, without = lit(view, copy(on))[occluded], lit(view, off)[occluded]
        assert without.min() > 0.0 and (with_ao < 0.8 * without).all(), view
    # The seed's comparison mode multiplies everything, the direct light included.
    direct = lit("direct", off)[occluded].sum()
    assert direct > 0.0 and lit("direct", copy(on, apply="final"))[occluded].sum() < 0.6 * direct


@pytest.mark.parametrize("settings", [None, SSAO(enabled=False)], ids=["absent", "disabled"])
def test_without_ssao_the_ao_view_is_open_and_the_pass_does_not_run(renderer: Renderer, settings: SSAO | None) -> None:
    render_ao(renderer, sphere_on_plane(SSAO()))  # the target now holds a real occlusion
    step = ssao_pass(renderer)
    frames = step.frame
    render_world(renderer, sphere_on_plane(settings))
    assert step.frame == frames  # not run: the lighting pass is compiled without the input
    assert (renderer.read_hdr() == 1.0).all()  # the "ao" view: nothing occludes (no material occlusion)
