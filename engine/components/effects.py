"""Per-camera effect settings: a pass runs for a camera when its settings component is on it.

Each class here is the one place that declares a pass's parameters (STYLE.md 6): the pass module
in engine/render/ reads it and turns its constants into GLSL #defines. Field comments give unit,
default and valid range; `speculum render --set NAME.FIELD=VALUE` sets them by the names in
:data:`EFFECTS`. A camera loaded from USD gets :func:`default_effects`.

Fields documented as *compile-time* reach the shaders as #defines (a change recompiles once);
the others are per-frame uniforms that scripts may animate freely.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any


@dataclass(slots=True)
class MaterialOverride:
    """Global scale and offset of every material's roughness and metallic (the G-buffer pass).

    The G-buffer stores ``clamp(value * scale + offset, 0, 1)``, so every view (and the debug views
    of roughness and metallic) sees the overridden values: the seed's "rugosité augmentée,
    métallicité diminuée" figures are ``--set materials.roughness_offset=0.3 --set
    materials.metallic_scale=0.5``. Per-frame uniforms. Without this component: no override.
    """

    roughness_scale: float = 1.0
    """Factor on perceptual roughness. Default 1, range [0, 10]."""
    roughness_offset: float = 0.0
    """Added to perceptual roughness after the scale. Default 0, range [-1, 1]."""
    metallic_scale: float = 1.0
    """Factor on metallic. Default 1, range [0, 10]."""
    metallic_offset: float = 0.0
    """Added to metallic after the scale. Default 0, range [-1, 1]."""


@dataclass(slots=True)
class Shadows:
    """Cascaded shadow maps of the brightest DirectionalLight, filtered with PCF.

    The view frustum up to ``max_distance`` (or the farthest drawn point, if nearer) is split into
    ``cascades`` slices (Zhang et al. 2006's practical split scheme, blended by ``split_lambda``);
    each slice gets a ``resolution``² depth map fitted to its bounding sphere and snapped to whole
    texels so that shadows do not shimmer as the camera moves (Valient 2008), filtered with
    percentage-closer filtering. Remove the component to render without shadows.
    """

    cascades: int = 4
    """Number of cascades, count. Compile-time. Default 4, range [1, 4]."""
    resolution: int = 1024
    """Edge of each cascade's depth map in texels (the maps share one atlas of 2 x 2 tiles). Default
    1024, range [64, 4096]."""
    max_distance: float = 100.0
    """Farthest distance from the camera that gets shadows, metres; shadows fade out over the last
    10 %. Default 100, range (near, far]."""
    split_lambda: float = 0.8
    """Blend of logarithmic (1) and uniform (0) cascade splits (Zhang 2006's lambda). Default 0.8,
    range [0, 1]."""
    depth_bias: float = 0.5
    """Receiver moved toward the light before the depth test, in texels of its cascade (so the bias
    follows the cascade's size). Default 0.5, range [0, 10]."""
    normal_bias: float = 0.5
    """Receiver moved along its normal before the lookup by this many texels of its cascade beyond
    the filter's own reach, times the sine of the light's angle to the normal (Holbert 2011, "Saying
    Goodbye to Shadow Acne"; shaders/shadows/lookup.glsl derives the reach). Default 0.5, range
    [0, 10]."""
    filter_size: int = 3
    """Percentage-closer filter edge, texels: 1 (one bilinear comparison), 3, 5 or 7 (4, 9 or 16
    bilinear comparisons weighted into a smooth kernel, Castaño 2013). Compile-time. Default 3."""


@dataclass(slots=True)
class Lighting:
    """The deferred lighting pass: direct GGX/Smith light + image-based light (split sum) + emissive.

    ``view`` and ``max_directional_lights`` are compile-time: they reach lighting.comp as #defines
    (a change recompiles the shader once). ``ambient`` and ``ambient_color`` are per-frame uniforms,
    so scripts may animate them without recompiling.
    """

    ambient: float = 0.25
    """Radiance of the uniform environment used when the world has no Environment, linear, relative
    to white. Default 0.25, range [0, 100]."""
    ambient_color: tuple[float, float, float] = (0.6, 0.7, 0.9)
    """Linear RGB tint of that uniform environment, each in [0, 1]. Default pale blue."""
    view: str = "all"
    """What the frame shows (engine.render.lighting.VIEWS). Shaded, then exposed and tonemapped:
    ``all`` (alias ``lit``), and the seed's progressive contributions ``none`` (unlit albedo),
    ``direct`` (direct light), ``direct+diffuse`` (+ diffuse image-based light); each image-based term
    alone: ``ibl-diffuse``, ``ibl-specular``, ``irradiance`` (what a white Lambertian surface reflects
    of the environment), ``prefiltered`` (the prefiltered radiance read for the specular term).
    Shown as stored, without exposure, curve or sRGB encoding: the G-buffer ``albedo``, ``normal``
    (n * 0.5 + 0.5), ``roughness``, ``metallic``, ``depth`` (raw 0..1), ``occlusion`` (material);
    ``dfg`` (the split-sum scale and bias in red and green), ``specular-occlusion``, ``ao`` (linear occlusion of the
    ambient light: material times screen-space, i.e. the SSAO buffer where materials have no
    occlusion map; 1 on the sky), ``shadow`` (1 = lit by the shadowed light) and ``cascades`` (shadow cascades
    tinted red, green, blue, yellow). The SSR buffer (engine/render/ssr.py; black without SSR):
    ``ssr`` (reflected radiance times confidence, shaded) and ``ssr-confidence`` (alias
    ``ssr_confidence``; the confidence in [0, 1], as stored). Default all."""
    max_directional_lights: int = 4
    """How many DirectionalLights are shaded (the brightest first are kept), count. Default 4,
    range [1, 64]."""
    multiscatter: bool = True
    """Multi-scatter energy compensation of the specular lobe, ``1 + f0 (1 / dfg.y - 1)`` (Filament,
    after Kulla & Conty 2017), on direct and image-based light. Compile-time. Default on."""
    specular_occlusion: bool = True
    """Specular occlusion from ambient occlusion (Lagarde & de Rousiers 2014). Compile-time. Default
    on."""


@dataclass(slots=True)
class IBL:
    """Image-based light from the Environment (a DomeLight), split sum (Karis 2013).

    The environment becomes a cube map on the GPU; from it, also on the GPU: order-2 spherical
    harmonics of the irradiance (Ramamoorthi & Hanrahan 2001), the specular radiance prefiltered with
    GGX importance sampling per roughness level (filtered importance sampling, Křivánek & Colbert
    2008), and the DFG table of the height-correlated Smith GGX BRDF. The results are cached on
    disk, keyed by a hash of the environment's pixels and of these settings. Sizes and sample counts
    are compile-time. Remove the component to light with direct light only (the sky is still drawn).
    """

    specular_size: int = 256
    """Face edge of the prefiltered cube map's first level (roughness 0), texels; also the sky's
    resolution. Default 256, range [4, 2048], a power of two."""
    specular_levels: int = 6
    """Roughness levels of the prefiltered map (level k: perceptual roughness k / (levels - 1)).
    Default 6, range [2, log2(specular_size) + 1]."""
    specular_samples: int = 64
    """GGX samples per texel of the first prefiltered level (roughness 1 / (levels - 1)); each rougher
    level takes 4x more, up to 4096 (its texels are 4x fewer: the same work per level). Default 64,
    range [1, 4096]."""
    dfg_size: int = 64
    """Edge of the DFG table, texels (rows: roughness 0..1, columns: NoV). Default 64, range [8, 512]."""
    dfg_samples: int = 1024
    """Samples of the visible GGX normals per texel of the DFG table. Default 1024 (every entry within
    1 % of a quadrature), range [16, 65536]."""
    cache: bool = True
    """Keep the computed maps on disk, so that the next start with the same environment and
    settings loads them. Default on."""
    cache_dir: str = ""
    """Folder of that cache; empty: $SPECULUM_CACHE_DIR, else the user cache folder (platformdirs
    ``user_cache_dir("speculum")``/ibl). Default empty."""


@dataclass(slots=True)
class Sky:
    """The environment drawn as the background, where nothing was drawn.

    Remove the component for a black background (the environment still lights the scene).
    """

    blur: float = 0.0
    """Perceptual roughness at which the background is read from the prefiltered environment:
    0 = sharp, 1 = as blurred as the roughest level. Per-frame. Default 0, range [0, 1]."""


@dataclass(slots=True)
class Tonemap:
    """Exposure, filmic curve and sRGB encoding of the lit HDR frame into the 8-bit output.

    The HDR frame is scaled by ``2^exposure`` times the camera's exposure (``exposure_mode``), then
    the curve maps it to [0, 1] and the sRGB transfer function encodes it. Linear outputs (.exr,
    .npy) are the HDR frame before all of this.
    """

    exposure: float = 0.0
    """Exposure compensation in stops (EV), on top of the camera's: the HDR frame is scaled by
    2^exposure. Default 0, range [-16, 16]."""
    exposure_mode: str = "camera"
    """``camera``: physical exposure from the Camera's USD exposure attributes, the linear scale
    ``responsivity * 2^camera.exposure * time * (iso / 100) / fStop²`` = ``2^(camera.exposure - EV100)``
    (UsdGeomCamera::ComputeLinearExposureScale; 1 for USD's defaults). ``manual``: ``2^-ev100``,
    ignoring the camera. Default camera."""
    ev100: float = 0.0
    """Exposure value at ISO 100 used when exposure_mode is manual, EV: the frame is scaled by
    2^-ev100 (e.g. about 15 for a scene lit by a sun of 100000 lux; 0 = no scaling). Default 0,
    range [-10, 24]."""
    curve: str = "aces"
    """Tone curve applied after exposure, before the sRGB encoding: ``aces`` (Narkowicz's fit of the
    ACES filmic curve), ``agx`` (Sobotka's AgX, Wrensch's polynomial fit) or ``linear`` (clamp to
    [0, 1]). Compile-time. Default aces."""


@dataclass(slots=True)
class SSAO:
    """Screen-space ambient occlusion of the ambient (image-based) light (engine/render/ssao.py).

    ``mode`` picks the estimator: ``hemisphere``, the seed's (``samples`` points in the normal's
    hemisphere, directions regular (spherical Fibonacci, cosine-weighted), random lengths up to
    ``radius``, each counted when it ends behind the depth buffer), or ``gtao``, ground-truth ambient
    occlusion (Jimenez et al. 2016; Intel's XeGTAO): ``slices`` screen directions, ``steps`` depth
    samples per side of each, the cosine-weighted visible arc between the two horizons integrated
    analytically. Both are rotated per pixel by interleaved gradient noise that changes each frame
    (Jimenez 2014), then denoised by a depth- and normal-aware separable blur. The result multiplies
    the ambient light only (diffuse irradiance, and the specular through specular occlusion), never
    the direct light, unless ``apply`` says otherwise. Compile-time fields reach
    shaders/ssao/ as #defines; the others are per-frame uniforms. Remove the component to disable.
    """

    mode: str = "gtao"
    """``gtao`` or ``hemisphere``. Compile-time. Default gtao."""
    samples: int = 16
    """Hemisphere mode: points per pixel, count (the seed's 12, 144 and 1024 all work).
    Compile-time. Default 16, range [1, 4096]."""
    slices: int = 2
    """GTAO mode: screen-space slice directions per pixel, count. Compile-time. Default 2, range
    [1, 16]."""
    steps: int = 4
    """GTAO mode: depth samples per side of each slice, count. Compile-time. Default 4, range
    [1, 64]."""
    radius: float = 0.5
    """Reach of the occlusion in metres of the scene: geometry farther than this from the shaded
    point does not occlude it. Default 0.5, range (0, 100]."""
    bias: float = 0.02
    """Hemisphere mode: depth bias in metres: a sample counts as occluded only when it is at least
    this far behind the depth buffer (and the points start this far off the surface along its
    normal), against self-occlusion of flat and curved surfaces. Default 0.02, range [0, radius)."""
    falloff: float = 0.2
    """GTAO mode: fraction of ``radius`` over which an occluder's weight fades to 0 toward the
    radius (0: a hard cut at the radius). XeGTAO uses 0.615; against the ray-traced reference (an
    occluder within the radius occludes fully) that doubled the mean error of the test scenes (0.062
    and 0.073 against 0.039 and 0.047 at 0.2), so the default softens only the last fifth. Default
    0.2, range [0, 1]."""
    thickness: float = 0.0
    """GTAO mode: thickness heuristic (Jimenez et al. 2016, section 4.3): 0 keeps the highest
    horizon found (every occluder infinitely thick); toward 1 a horizon that a farther sample falls
    below of is lowered toward it, so that thin objects occlude less. Default 0, range [0, 1]."""
    intensity: float = 1.0
    """Exponent on the occlusion, ``ao^intensity``: 1 keeps the estimate (what the tests compare with
    the ray-traced reference), above 1 darkens. Default 1, range [0, 8]."""
    blur: bool = True
    """Denoise with the depth- and normal-aware separable blur. Compile-time. Default on."""
    blur_radius: int = 4
    """Half-width of the blur kernel in pixels of the AO buffer (the kernel is 2r + 1 taps per axis,
    Gaussian with sigma r / 2). Compile-time. Default 4, range [1, 16]."""
    blur_depth: float = 0.05
    """Blur edge stop: a tap whose view depth differs from the centre's by this fraction of the
    centre's depth weighs e^-1 (times the plane distance). Default 0.05, range (0, 1]."""
    half_res: bool = False
    """Compute (and blur) the occlusion at half the width and height, then upsample it with depth-
    and normal-aware weights. Compile-time. Default off."""
    apply: str = "ambient"
    """``ambient``: the occlusion multiplies the ambient light (diffuse irradiance, and specular
    through specular occlusion). ``final``: the seed's way, for comparison: the whole lit colour,
    direct sunlight included, is multiplied by it. Compile-time. Default ambient."""


@dataclass(slots=True)
class SSR:
    """Screen-space reflections: the reflected ray marched across the depth buffer, the hit read
    from the previous frame's lit image (engine/render/ssr.py, shaders/ssr/).

    From each pixel's view position and G-buffer normal, the mirror direction is marched in screen
    space with a perspective-correct DDA (McGuire & Mara 2014) every ``stride`` pixels, the first
    crossing of the depth buffer refined by ``refine_steps`` bisections, the start jittered per pixel
    and per frame. The hit is moved to world space and reprojected with last frame's view-projection
    into the lit HDR history (engine/render/history.py), read at a mip level that widens with
    roughness. Where it hit, that radiance replaces the prefiltered environment as the split sum's
    specular radiance, blended by the confidence (the product of the fades). The first frame, a
    resize or a camera change have no history: the environment alone. The stochastic mode's result
    is accumulated over frames (``temporal``), and ``tracer`` can swap the DDA for a
    hierarchical-Z march over a min-depth pyramid. Fields marked compile-time
    reach ssr.comp as #defines; the others are per-frame uniforms. Remove the component to disable.
    """

    mode: str = "mip"
    """``mip``: one mirror ray, glossy reflections by reading a coarser mip of the history where the
    GGX lobe's footprint is wider (the seed's roughness-to-mip lookup). ``stochastic``: ``rays``
    rays per pixel with directions importance-sampled from the GGX distribution of visible normals
    (Heitz 2018), averaged: the brute-force reference. Compile-time. Default mip."""
    tracer: str = "dda"
    """``dda``: the strided perspective-correct DDA (McGuire & Mara 2014; stride, jitter).
    ``hiz``: hierarchical-Z, skipping empty space with a min-depth pyramid of the depth buffer
    (after Uludag 2014) and testing single pixels near a surface: the stride-1 DDA's hits without
    its cost over open space (stride and jitter unused). Compile-time. Default dda."""
    stride: float = 4.0
    """Pixels between two depth tests along the ray's major screen axis. Default 4, range [1, 64]."""
    max_steps: int = 96
    """Most depth tests per ray (before refinement), count. Compile-time. Default 96, range
    [1, 1024]."""
    max_distance: float = 50.0
    """Longest ray, metres in view space (cut at the near plane). Default 50, range (0, 1e6]."""
    thickness: float = 0.3
    """Depth behind the depth buffer's surface still counted as a hit, metres. Default 0.3, range
    (0, 100]."""
    refine_steps: int = 4
    """Bisection steps between the last step in front of the surface and the first behind it,
    count. Compile-time. Default 4, range [0, 16]."""
    jitter: float = 1.0
    """Per-pixel, per-frame offset of the first step, fraction of a stride (interleaved gradient
    noise, Jimenez 2014): turns the stride's banding into noise. Default 1, range [0, 1]."""
    fade_steps: float = 0.2
    """Fraction of max_steps (and of max_distance) at the end of the march over which the weight
    falls to 0. Default 0.2, range [0, 1] (0: no fade)."""
    fade_edge: float = 0.1
    """Distance from the screen edge, fraction of the screen, over which the weight of a hit falls
    to 0 at the edge. Default 0.1, range [0, 0.5] (0: no fade)."""
    fade_facing: float = 0.5
    """Cosine between the reflected ray and the direction toward the camera at which the weight has
    fallen (linearly from cosine 0) to 0: rays toward the camera find little on screen. Default 0.5,
    range [0, 1] (0: no fade)."""
    max_roughness: float = 0.6
    """Perceptual roughness above which no ray is traced (the environment alone). Default 0.6,
    range [0, 1]."""
    fade_roughness: float = 0.1
    """Roughness range below max_roughness over which the weight falls to 0. Default 0.1, range
    [0, max_roughness]."""
    rays: int = 16
    """Rays per pixel in the stochastic mode, count. Compile-time. Default 16, range [1, 1024]."""
    temporal: bool = True
    """Stochastic mode only: accumulate the reflection over frames, the reprojected accumulation
    clipped to this frame's 3x3 neighbourhood (Salvi 2016 variance clipping, after Karis 2014) so
    that a stale reflection does not linger. Reset with the history (first frame, resize, camera
    cut). Default on; ignored by the mip mode."""
    temporal_alpha: float = 0.1
    """Weight of the new frame in the temporal blend (a running mean until 1 / alpha frames are
    accumulated), fraction. Default 0.1 (Karis 2014), range (0, 1] (1: no accumulation)."""
    temporal_clip: float = 1.0
    """Half-width of the clipping box around the neighbourhood's mean, standard deviations.
    Default 1 (Salvi 2016's gamma; tests/test_ssr.py found 1 both closer to the reference and less
    stale than 1.25 at 2 rays), range (0, 100] (large: almost no clipping)."""


#: settings name (as used by --set and by USD's ``engine:<name>:<field>``) -> settings class
EFFECTS: dict[str, type] = {
    "materials": MaterialOverride,
    "shadows": Shadows,
    "lighting": Lighting,
    "ibl": IBL,
    "sky": Sky,
    "tonemap": Tonemap,
    "ssao": SSAO,
    "ssr": SSR,
}


def default_effects() -> list[Any]:
    """The settings components every camera gets unless the scene says otherwise."""
    return [cls() for cls in EFFECTS.values()]


def setting_names() -> list[str]:
    """Every `name.field` that --set accepts, sorted."""
    return sorted(f"{name}.{f.name}" for name, cls in EFFECTS.items() for f in dataclasses.fields(cls))
