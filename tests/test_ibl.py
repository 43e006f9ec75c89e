"""Image-based light on real GL (llvmpipe through EGL), against independent numpy integrations.

The references here are numerical quadratures written from the papers' definitions, not from the
shaders' estimators: the DFG table is integrated over a grid of half vectors (the GPU uses GGX
importance sampling with a Hammersley set), irradiance over a latitude-longitude grid of the
sphere (the GPU projects a cube map onto spherical harmonics). Frames and maps are tiny.
"""

from __future__ import annotations

import math
import shutil
from collections.abc import Iterator
from pathlib import Path

import moderngl
import numpy as np
import pytest
from render_helpers import camera_world, render_world

from engine import geometry
from engine.components import Environment, Lighting, Material, MeshRenderer, TextureData
from engine.components.effects import IBL, Sky, Tonemap
from engine.render.ibl import IBLPass
from engine.render.renderer import Renderer
from engine.render.shaders import ShaderLibrary
from engine.resources import shaders_dir
from engine.systems.render import RenderSystem
from engine.world import World

SIZE = (64, 64)


@pytest.fixture
def renderer(gl_ctx: moderngl.Context, shaders: ShaderLibrary) -> Iterator[Renderer]:
    r = Renderer(gl_ctx, SIZE, shaders)
    yield r
    r.release()


def small_ibl(folder: Path, **overrides: object) -> IBL:
    """IBL settings small enough for llvmpipe tests (the DFG table's rows fall on roughness k / 32)."""
    settings = IBL(specular_size=32, specular_levels=6, specular_samples=64, dfg_size=33, dfg_samples=1024)
    settings.cache_dir = str(folder)
    for name, value in overrides.items():
        setattr(settings, name, value)
    return settings


def latlong_directions(width: int, height: int) -> np.ndarray:
    """(H, W, 3) unit directions of the texel centres of a lat-long image, row 0 at the top, in the
    OpenEXR / UsdLux convention: longitude +pi at the left edge, -pi at the right, 0 along +Z,
    +pi/2 along +X; latitude +pi/2 (+Y) at the top."""
    lat = math.pi / 2 - (np.arange(height) + 0.5) / height * math.pi
    lon = math.pi - (np.arange(width) + 0.5) / width * 2 * math.pi
    lat, lon = np.meshgrid(lat, lon, indexing="ij")
    return np.stack([np.cos(lat) * np.sin(lon), np.sin(lat), np.cos(lat) * np.cos(lon)], axis=-1)


def sky_radiance(d: np.ndarray) -> np.ndarray:
    """An analytic sky, brighter above: (..., 3) radiance 0.25 + 0.75 max(y, 0), tinted per channel."""
    return (0.25 + 0.75 * np.clip(d[..., 1:2], 0.0, None)) * np.array([1.0, 0.8, 0.6])


def sphere_grid(n_theta: int = 200, n_phi: int = 400) -> tuple[np.ndarray, np.ndarray]:
    """Midpoint quadrature of the sphere: (N, 3) directions and (N,) solid angles (sum 4 pi)."""
    t = (np.arange(n_theta) + 0.5) / n_theta * math.pi
    p = (np.arange(n_phi) + 0.5) / n_phi * 2 * math.pi
    t, p = np.meshgrid(t, p, indexing="ij")
    d = np.stack([np.sin(t) * np.cos(p), np.cos(t), np.sin(t) * np.sin(p)], axis=-1).reshape(-1, 3)
    w = (np.sin(t) * (math.pi / n_theta) * (2 * math.pi / n_phi)).reshape(-1)
    return d, w


def reference_irradiance(normals: np.ndarray, radiance: np.ndarray, d: np.ndarray, w: np.ndarray) -> np.ndarray:
    """(N, 3) irradiance / pi at unit `normals`: the integral of L(w) max(n.w, 0) dw / pi."""
    cosines = np.clip(normals @ d.T, 0.0, None)  # (N, M)
    return (cosines * w) @ radiance / math.pi


def ball_scene(settings: IBL, material: Material, lighting: Lighting | None = None, sky: bool = False) -> World:
    extra: list[object] = [Sky()] if sky else []
    w = camera_world((0.0, 0.0, 3.5), (0.0, 0.0, 0.0), lighting or Lighting(), Tonemap(), settings, *extra)
    w.meshes["ball"] = geometry.uv_sphere(1.0, segments=64, rings=32)
    w.materials["m"] = material
    w.spawn("/ball", MeshRenderer("ball", "m"))
    return w


def hit(r: Renderer) -> np.ndarray:
    return r.read_gbuffer()["depth"] < 1.0


# -- white furnace ----------------------------------------------------------------------------


@pytest.mark.parametrize("source", ["color", "image"])
def test_white_furnace(renderer: Renderer, tmp_path: Path, source: str) -> None:
    """A sphere of albedo 1 inside a uniform environment of radiance 1, no other light: with
    multi-scatter compensation every pixel reflects 1 within 2 %, for metallic 0 and 1 and roughness
    0 to 1. `color`: a DomeLight with only a colour (a uniform environment, exact maps); `image`: a
    constant lat-long image, through the whole GPU pipeline (cube map, prefiltering, SH)."""
    worst: dict[bool, float] = {}
    lines = []
    for multiscatter in (True, False):
        errors = []
        for metallic in (0.0, 1.0):
            for roughness in (0.0, 0.25, 0.5, 0.75, 1.0):
                material = Material(diffuse_color=(1.0, 1.0, 1.0), metallic=metallic, roughness=roughness)
                w = ball_scene(small_ibl(tmp_path), material, Lighting(multiscatter=multiscatter))
                if source == "color":
                    w.spawn("/dome", Environment(color=(1.0, 1.0, 1.0), intensity=1.0))
                else:
                    w.textures["white"] = TextureData(np.ones((8, 16, 3), np.float32), srgb=False)
                    w.spawn("/dome", Environment(texture="white"))
                render_world(renderer, w)
                mask = hit(renderer)
                assert mask.sum() > 1000
                values = renderer.read_hdr()[mask]
                error = float(np.abs(values - 1.0).max())
                errors.append(error)
                lines.append(
                    f"{source} compensation {'on ' if multiscatter else 'off'} metallic {metallic:.0f} "
                    f"roughness {roughness:.2f}: mean {values.mean():.4f}, worst error {error:.2%}"
                )
        worst[multiscatter] = max(errors)
    print("\n".join(lines))
    print(f"{source}: worst error {worst[True]:.2%} with compensation, {worst[False]:.2%} without")
    assert worst[True] <= 0.02
    assert worst[False] > 0.1, "without compensation a rough metal loses energy (single scattering)"


def test_white_furnace_with_a_clear_coat(renderer: Renderer, tmp_path: Path) -> None:
    """The clear coat conserves energy: a white sphere under a coat (weight 1, roughness 0.05 and
    0.6) in a uniform environment of radiance 1 still reflects 1 within 2 % (the coat reflects Fc of
    the environment and lets 1 - Fc of the base's through)."""
    errors = []
    for metallic in (0.0, 1.0):
        for coat_roughness in (0.05, 0.6):
            material = Material(diffuse_color=(1.0, 1.0, 1.0), metallic=metallic, roughness=0.5, clearcoat=1.0,
                                clearcoat_roughness=coat_roughness)
            w = ball_scene(small_ibl(tmp_path), material)
            w.spawn("/dome", Environment(color=(1.0, 1.0, 1.0), intensity=1.0))
            render_world(renderer, w)
            mask = hit(renderer)
            errors.append(float(np.abs(renderer.read_hdr()[mask] - 1.0).max()))
    assert max(errors) <= 0.02, errors


# -- DFG table --------------------------------------------------------------------------------


def reference_dfg(nov: float, roughness: float, n_s: int = 800, n_phi: int = 400) -> tuple[float, float]:
    """(scale, bias) of the split sum by quadrature over half vectors h (independent of sampling):
    scale = integral of D V (1 - Fc) n.l 4 (v.h) dw_h, bias the same with Fc = (1 - v.h)^5, with D
    GGX (Walter 2007), V the height-correlated Smith visibility (Heitz 2014) and the Jacobian
    dw_l = 4 (v.h) dw_h. theta_h = atan(alpha tan s) with s on a uniform midpoint grid of (0, pi/2)
    puts the points where the lobe is, whatever its width."""
    a = roughness * roughness
    s = (np.arange(n_s) + 0.5) / n_s * (math.pi / 2)
    theta = np.arctan(a * np.tan(s))
    dtheta = a / np.cos(s) ** 2 / (1 + (a * np.tan(s)) ** 2) * (math.pi / 2 / n_s)
    phi = (np.arange(n_phi) + 0.5) / n_phi * 2 * math.pi
    theta, phi = np.meshgrid(theta, phi, indexing="ij")
    dtheta = np.broadcast_to(dtheta[:, None], theta.shape)
    h = np.stack([np.sin(theta) * np.cos(phi), np.sin(theta) * np.sin(phi), np.cos(theta)], axis=-1)
    v = np.array([math.sqrt(1 - nov * nov), 0.0, nov])
    voh = h @ v
    l_dir = 2 * voh[..., None] * h - v
    nol = l_dir[..., 2]
    noh = h[..., 2]
    ok = (nol > 0) & (voh > 0)
    a2 = a * a
    d = a2 / (math.pi * (noh**2 * (a2 - 1) + 1) ** 2)
    nol_c = np.where(ok, nol, 1.0)
    vis = 0.5 / (nol_c * np.sqrt(nov**2 * (1 - a2) + a2) + nov * np.sqrt(nol_c**2 * (1 - a2) + a2))
    weight = np.where(ok, d * vis * nol_c * 4 * voh * np.sin(theta) * dtheta * (2 * math.pi / n_phi), 0.0)
    fc = (1 - np.clip(voh, 0, 1)) ** 5
    return float((weight * (1 - fc)).sum()), float((weight * fc).sum())


def test_dfg_table_matches_an_independent_integration(renderer: Renderer, tmp_path: Path) -> None:
    settings = small_ibl(tmp_path, cache=False)
    render_world(renderer, ball_scene(settings, Material()))
    table = renderer.find(IBLPass).read_dfg()
    size = settings.dfg_size
    assert table.shape == (size, size, 2)
    nov = (np.arange(size) + 0.5) / size
    # Roughness 0 (row 0): a mirror, h = n: scale 1 - (1 - NoV)^5, bias (1 - NoV)^5, exactly, to the
    # precision of the GPU's pow (llvmpipe's exp2(5 log2 x) is good to about 1e-5).
    np.testing.assert_allclose(table[0, :, 0], 1 - (1 - nov) ** 5, atol=3e-5)
    np.testing.assert_allclose(table[0, :, 1], (1 - nov) ** 5, atol=3e-5)
    np.testing.assert_allclose(table[0].sum(axis=1), 1.0, atol=3e-5)
    worst = 0.0
    for roughness in (0.25, 0.5, 0.75, 1.0):
        row = round(roughness * (size - 1))
        for column in (0, 1, 2, 5, 10, 16, 24, 32):
            scale, bias = reference_dfg(float(nov[column]), roughness)
            got = table[row, column]
            # 1 % of each term, or 1e-4 absolute for terms that are nearly 0 (bias at NoV ~ 1).
            assert abs(got[0] - scale) <= max(0.01 * scale, 1e-4), (roughness, nov[column], got, scale)
            assert abs(got[1] - bias) <= max(0.01 * bias, 1e-4), (roughness, nov[column], got, bias)
            worst = max(worst, abs(got[0] - scale) / scale, abs(got[1] - bias) / max(bias, 1e-2))
    print(f"DFG: worst relative error {worst:.3%}")


# -- irradiance -------------------------------------------------------------------------------


def test_irradiance_of_a_constant_environment_is_the_constant(renderer: Renderer, tmp_path: Path) -> None:
    w = ball_scene(small_ibl(tmp_path, cache=False), Material(), Lighting(view="irradiance"))
    w.textures["grey"] = TextureData(np.full((16, 32, 3), (0.5, 1.5, 3.0), np.float32), srgb=False)
    w.spawn("/dome", Environment(texture="grey", intensity=2.0))
    render_world(renderer, w)
    mask = hit(renderer)
    np.testing.assert_allclose(renderer.read_hdr()[mask], np.broadcast_to([1.0, 3.0, 6.0], (mask.sum(), 3)), rtol=4e-3)


def test_irradiance_of_a_sky_brighter_above_matches_the_integral(renderer: Renderer, tmp_path: Path) -> None:
    """The analytic sky 0.25 + 0.75 max(y, 0) (not band-limited: the SH series is truncated):
    the SH irradiance the GPU projected agrees with the quadrature within 2 % at every normal, and
    the `irradiance` view shows it per pixel (through the environment's rotation: turned 90 degrees
    about X, the bright pole faces -Z, away from the camera)."""
    image = sky_radiance(latlong_directions(256, 128)).astype(np.float32)
    d, w_sphere = sphere_grid()
    radiance = sky_radiance(d)
    normals = np.array(
        [[0, 1, 0], [0, -1, 0], [1, 0, 0], [0, 0, 1], [0.6, 0.8, 0], [0, -0.6, 0.8], [-0.48, 0.6, -0.64]]
    )
    expected = reference_irradiance(normals, radiance, d, w_sphere)

    world = ball_scene(small_ibl(tmp_path, cache=False), Material(), Lighting(view="irradiance"))
    world.textures["sky"] = TextureData(image, srgb=False)
    dome = world.spawn("/dome", Environment(texture="sky"))
    render_world(renderer, world)
    maps = renderer.find(IBLPass).maps
    assert maps is not None
    sh = maps.sh
    y = np.stack(
        [
            0.282095 * np.ones(len(normals)),
            0.488603 * normals[:, 1],
            0.488603 * normals[:, 2],
            0.488603 * normals[:, 0],
            1.092548 * normals[:, 0] * normals[:, 1],
            1.092548 * normals[:, 1] * normals[:, 2],
            0.315392 * (3 * normals[:, 2] ** 2 - 1),
            1.092548 * normals[:, 0] * normals[:, 2],
            0.546274 * (normals[:, 0] ** 2 - normals[:, 1] ** 2),
        ],
        axis=1,
    )
    got = y @ sh
    np.testing.assert_allclose(got, expected, rtol=0.02)

    # Per pixel, on the sphere: the normal of each pixel from the G-buffer, the sky turned by the dome.
    from engine.components import Transform

    c, s = math.cos(math.pi / 4), math.sin(math.pi / 4)
    world.component(dome, Transform).rotation = (c, -s, 0.0, 0.0)  # -90 degrees about X: env +Y -> world -Z
    render_world(renderer, world)
    mask = hit(renderer)
    n_world = renderer.read_gbuffer()["rt1"][..., :3][mask].astype(np.float64)
    n_world /= np.linalg.norm(n_world, axis=1, keepdims=True)
    rotation = np.array([[1, 0, 0], [0, 0, 1], [0, -1, 0]], dtype=float)  # env -> world for that turn
    n_env = n_world @ rotation  # rows: R^T n
    sample = np.random.default_rng(1).choice(len(n_env), 200, replace=False)
    expected = reference_irradiance(n_env[sample], radiance, d, w_sphere)
    np.testing.assert_allclose(renderer.read_hdr()[mask][sample], expected, rtol=0.025)
    # The bright pole is now behind the ball: its visible side is lit less than its back would be.
    assert renderer.read_hdr()[mask].mean() < expected.mean() * 1.1


# -- the environment map ----------------------------------------------------------------------


def test_latlong_orientation_follows_openexr(renderer: Renderer, tmp_path: Path) -> None:
    """A lat-long image that is red where +X is, green at +Z, blue at +Y: a camera at the origin
    looking along each axis sees that colour in the sky (UsdLux / OpenEXR orientation)."""
    d = latlong_directions(64, 32)
    image = np.stack([d[..., 0] > 0.7, d[..., 2] > 0.7, d[..., 1] > 0.7], axis=-1).astype(np.float32)
    for axis, expected in (((1, 0, 0), 0), ((0, 0, 1), 1), ((0, 1, 0), 2), ((-1, 0, 0), None)):
        w = camera_world((0, 0, 0), axis, Lighting(), Tonemap(), small_ibl(tmp_path, cache=False), Sky())
        w.textures["axes"] = TextureData(image, srgb=False)
        w.spawn("/dome", Environment(texture="axes"))
        render_world(renderer, w)
        centre = renderer.read_hdr()[28:36, 28:36].mean(axis=(0, 1))
        if expected is None:
            assert centre.max() < 0.05, centre
        else:
            assert centre[expected] > 0.9 and np.delete(centre, expected).max() < 0.05, (axis, centre)


def test_prefiltered_levels_blur_and_keep_energy(renderer: Renderer, tmp_path: Path) -> None:
    """Level 0 is the environment itself; rougher levels spread a bright spot (lower peak) while the
    mean radiance over the sphere stays: a convolution with a normalised, rotation-invariant kernel
    keeps the integral (levels 0..4 here; the last, one texel a face, is too coarse to integrate)."""
    d = latlong_directions(128, 64)
    image = (0.1 + 50.0 * (d[..., 2] > 0.97)[..., None] * np.ones(3)).astype(np.float32)
    w = ball_scene(small_ibl(tmp_path, cache=False), Material(), sky=True)
    w.textures["spot"] = TextureData(image, srgb=False)
    w.spawn("/dome", Environment(texture="spot"))
    render_world(renderer, w)
    levels = renderer.find(IBLPass).read_environment()
    assert [lv.shape[1] for lv in levels] == [32, 16, 8, 4, 2, 1]
    peaks = [float(lv[..., 0].max()) for lv in levels[:5]]
    assert all(a > b for a, b in zip(peaks, peaks[1:], strict=False)), peaks
    means = []
    for lv in levels[:5]:
        edge = lv.shape[1]
        st = (np.arange(edge) + 0.5) / edge * 2 - 1
        u, v = np.meshgrid(st, st)
        omega = (1 + u * u + v * v) ** -1.5  # solid angle of each texel, up to a constant
        means.append(float((lv[..., 0] * omega).sum() / (6 * omega.sum())))
    exact = 0.1 + 50.0 * (1 - 0.97) / 2  # the image's mean: the spot covers (1 - 0.97) / 2 of the sphere
    assert means[0] == pytest.approx(exact, rel=0.02), means
    np.testing.assert_allclose(means, means[0], rtol=0.03)


def test_second_start_loads_the_maps_from_the_disk_cache(
    gl_ctx: moderngl.Context, shaders: ShaderLibrary, tmp_path: Path
) -> None:
    image = sky_radiance(latlong_directions(64, 32)).astype(np.float32)

    def start() -> tuple[Renderer, np.ndarray]:
        r = Renderer(gl_ctx, SIZE, shaders)
        world = ball_scene(small_ibl(tmp_path), Material(metallic=1.0, roughness=0.3), sky=True)
        world.textures["sky"] = TextureData(image.copy(), srgb=False)
        world.spawn("/dome", Environment(texture="sky"))
        render_world(r, world)
        return r, r.read_hdr()

    first, cold = start()
    assert first.find(IBLPass).last_environment is not None and first.find(IBLPass).last_environment.source == "gpu"
    assert first.find(IBLPass).last_dfg is not None and first.find(IBLPass).last_dfg.source == "gpu"
    files = sorted(p.name for p in tmp_path.iterdir())
    assert len(files) == 2 and all(f.endswith(".npz") for f in files), files
    first.release()
    second, warm = start()
    assert second.find(IBLPass).last_environment is not None and second.find(IBLPass).last_environment.source == "cache"
    assert second.find(IBLPass).last_dfg is not None and second.find(IBLPass).last_dfg.source == "cache"
    np.testing.assert_array_equal(warm, cold)
    # Other settings, other entry.
    second.release()
    r = Renderer(gl_ctx, SIZE, shaders)
    world = ball_scene(small_ibl(tmp_path, specular_samples=16), Material())
    world.textures["sky"] = TextureData(image, srgb=False)
    world.spawn("/dome", Environment(texture="sky"))
    render_world(r, world)
    assert r.find(IBLPass).last_environment is not None and r.find(IBLPass).last_environment.source == "gpu"
    r.release()


def test_environment_radiance_and_rotation_change_no_maps(renderer: Renderer, tmp_path: Path) -> None:
    image = sky_radiance(latlong_directions(64, 32)).astype(np.float32)
    w = ball_scene(small_ibl(tmp_path, cache=False), Material(), sky=True)
    w.textures["sky"] = TextureData(image, srgb=False)
    dome = w.spawn("/dome", Environment(texture="sky"))
    system = render_world(renderer, w)
    before = renderer.find(IBLPass).maps
    first = renderer.read_hdr()
    w.component(dome, Environment).intensity = 2.0
    system.process(w, 0.0)
    assert renderer.find(IBLPass).maps is before
    np.testing.assert_allclose(renderer.read_hdr(), 2.0 * first, rtol=2e-3, atol=1e-4)


def test_a_saved_ibl_shader_recomputes_the_maps(gl_ctx: moderngl.Context, tmp_path: Path) -> None:
    """Hot reload of the precompute: saving prefilter.comp recomputes the maps in the running
    renderer; a save that does not compile keeps the current maps and reports the error; the fix
    brings the first maps back (from the disk cache)."""
    root = tmp_path / "shaders"
    shutil.copytree(shaders_dir(), root, ignore=shutil.ignore_patterns("__pycache__", "*.py"))
    library = ShaderLibrary(gl_ctx, root)
    r = Renderer(gl_ctx, SIZE, library)
    try:
        world = ball_scene(small_ibl(tmp_path / "cache"), Material(metallic=1.0, roughness=0.3))
        world.textures["sky"] = TextureData(sky_radiance(latlong_directions(64, 32)).astype(np.float32), srgb=False)
        world.spawn("/dome", Environment(texture="sky"))
        system = render_world(r, world)
        first = r.find(IBLPass).read_environment()
        prefilter = root / "ibl" / "prefilter.comp"
        original = prefilter.read_text()
        marker = "imageStore(u_out, id, vec4(min(color, vec3(HALF_MAX)), 1.0));"
        assert marker in original

        prefilter.write_text(original.replace(marker, "color *= 0.5;\n    " + marker))
        library.invalidate([prefilter])
        system.process(world, 0.0)
        assert r.find(IBLPass).last_environment is not None and r.find(IBLPass).last_environment.source == "gpu"
        halved = r.find(IBLPass).read_environment()
        for level, half in zip(first, halved, strict=True):
            np.testing.assert_allclose(half[..., :3], 0.5 * level[..., :3], rtol=2e-3, atol=1e-6)  # half floats
        system.process(world, 0.0)
        ibl_pass = r.find(IBLPass)
        assert ibl_pass.last_environment.source == "gpu" and ibl_pass.maps is not None  # not computed again

        lines = original.splitlines()
        lines.insert(20, "not glsl;")
        prefilter.write_text("\n".join(lines) + "\n")
        library.invalidate([prefilter])
        system.process(world, 0.0)  # no exception: the current maps stay
        for kept, half in zip(r.find(IBLPass).read_environment(), halved, strict=True):
            np.testing.assert_array_equal(kept, half)
        errors = library.errors()
        assert len(errors) == 1 and "prefilter.comp:21" in errors[0], errors

        prefilter.write_text(original)
        library.invalidate([prefilter])
        system.process(world, 0.0)
        assert r.find(IBLPass).last_environment.source == "cache"
        for back, level in zip(r.find(IBLPass).read_environment(), first, strict=True):
            np.testing.assert_array_equal(back, level)
        assert library.errors() == []
    finally:
        r.release()
        library.release()


def test_a_broken_ibl_shader_save_keeps_maps_loaded_from_the_disk_cache(
    gl_ctx: moderngl.Context, tmp_path: Path
) -> None:
    """The usual start: the maps come from the disk cache, so the IBL programs were never built.
    A save that does not compile then has no previous program to fall back on: the maps stay and
    the error is listed; the fix computes the maps of the fixed text."""
    root = tmp_path / "shaders"
    shutil.copytree(shaders_dir(), root, ignore=shutil.ignore_patterns("__pycache__", "*.py"))
    image = sky_radiance(latlong_directions(64, 32)).astype(np.float32)

    def start() -> tuple[ShaderLibrary, Renderer, World, RenderSystem]:
        library = ShaderLibrary(gl_ctx, root)
        r = Renderer(gl_ctx, SIZE, library)
        world = ball_scene(small_ibl(tmp_path / "cache"), Material(metallic=1.0, roughness=0.3))
        world.textures["sky"] = TextureData(image.copy(), srgb=False)
        world.spawn("/dome", Environment(texture="sky"))
        return library, r, world, render_world(r, world)

    library, r, _, _ = start()
    first = r.find(IBLPass).read_environment()
    r.release()
    library.release()
    library, r, world, system = start()
    try:
        assert r.find(IBLPass).last_environment is not None and r.find(IBLPass).last_environment.source == "cache"
        prefilter = root / "ibl" / "prefilter.comp"
        original = prefilter.read_text()
        prefilter.write_text(original + "\nnot glsl;\n")
        library.invalidate([prefilter])
        system.process(world, 0.0)  # no exception: the maps from the cache stay
        for kept, level in zip(r.find(IBLPass).read_environment(), first, strict=True):
            np.testing.assert_array_equal(kept, level)
        errors = library.errors()
        assert len(errors) == 1 and "prefilter.comp" in errors[0], errors
        marker = "imageStore(u_out, id, vec4(min(color, vec3(HALF_MAX)), 1.0));"
        prefilter.write_text(original.replace(marker, "color *= 0.5;\n    " + marker))
        library.invalidate([prefilter])
        system.process(world, 0.0)
        assert r.find(IBLPass).last_environment.source == "gpu" and library.errors() == []
        for half, level in zip(r.find(IBLPass).read_environment(), first, strict=True):
            np.testing.assert_allclose(half[..., :3], 0.5 * level[..., :3], rtol=2e-3, atol=1e-6)
    finally:
        r.release()
        library.release()
