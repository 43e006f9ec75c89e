"""Per-camera settings of the built-in passes: plain data components, declared on the schema.

Each class is the one place that declares a pass's parameters (STYLE.md 6): every field says its
documentation, unit, valid values and whether it is compile-time (the GLSL #define it reaches) with
:func:`engine.settings.setting`, and the one validation of engine/settings.py checks it wherever a
value enters. The ranges, units and defaults are listed in docs/settings.md, generated from here.

:class:`~engine.settings.Effect` types (shadows, SSAO, SSR, IBL, sky, the material override) run for
a camera while their component is on it and ``enabled``; :class:`~engine.settings.Settings` types
(lighting, tonemap) always run, with their defaults when the camera has none. The pass that reads
each type names it (engine/render/); the renderer's catalog of these types is what ``--set
key.field=value`` and USD's ``engine:key:field`` address (:func:`engine.render.renderer.catalog`).

Compile-time fields reach the shaders as #defines (a change recompiles once); the others are
per-frame uniforms that scripts may animate freely.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

from engine.settings import Derived, Effect, Settings, setting


@dataclass(slots=True)
class MaterialOverride(Effect):
    """Global scale and offset of every material's roughness and metallic (the G-buffer pass).

    The G-buffer stores ``clamp(value * scale + offset, 0, 1)``, so every view (and the debug views
    of roughness and metallic) sees the overridden values: the seed's "rugosité augmentée,
    métallicité diminuée" figures are ``--set materials.roughness_offset=0.3 --set
    materials.metallic_scale=0.5``. Per-frame uniforms. Identity by default.
    """

    key: ClassVar[str] = "materials"

    roughness_scale: float = setting(1.0, "Factor on perceptual roughness.", unit="factor", ge=0, le=10)
    roughness_offset: float = setting(0.0, "Added to perceptual roughness after the scale.", ge=-1, le=1)
    metallic_scale: float = setting(1.0, "Factor on metallic.", unit="factor", ge=0, le=10)
    metallic_offset: float = setting(0.0, "Added to metallic after the scale.", ge=-1, le=1)


@dataclass(slots=True)
class Shadows(Effect):
    """Cascaded shadow maps of the brightest DirectionalLight, filtered with PCF.

    The view frustum up to ``max_distance`` (or the farthest drawn point, if nearer) is split into
    ``cascades`` slices (Zhang et al. 2006's practical split scheme, blended by ``split_lambda``);
    each slice gets a ``resolution``² depth map fitted to its bounding sphere and snapped to whole
    texels so that shadows do not shimmer as the camera moves (Valient 2008), filtered with
    percentage-closer filtering.
    """

    key: ClassVar[str] = "shadows"

    cascades: int = setting(4, "Number of cascades.", unit="count", ge=1, le=4, define="SHADOW_CASCADES")
    resolution: int = setting(
        1024,
        "Edge of each cascade's depth map (the maps share one atlas of 2 x 2 tiles).",
        unit="texels",
        ge=64,
        le=4096,
    )
    max_distance: float = setting(
        100.0,
        "Farthest distance from the camera that gets shadows; shadows fade out over the last 10 %. "
        "The camera's far plane, or the farthest drawn point, ends them instead where nearer; "
        "nearer than the near plane, nothing is shadowed.",
        unit="m",
        gt=0,
    )
    split_lambda: float = setting(
        0.8, "Blend of logarithmic (1) and uniform (0) cascade splits (Zhang 2006's lambda).", ge=0, le=1
    )
    depth_bias: float = setting(
        0.5,
        "Receiver moved toward the light before the depth test, in texels of its cascade (so the "
        "bias follows the cascade's size).",
        unit="texels",
        ge=0,
        le=10,
    )
    normal_bias: float = setting(
        0.5,
        "Receiver moved along its normal before the lookup by this many texels of its cascade beyond "
        "the filter's own reach, times the sine of the light's angle to the normal (Holbert 2011, "
        '"Saying Goodbye to Shadow Acne"; shaders/shadows/lookup.glsl derives the reach).',
        unit="texels",
        ge=0,
        le=10,
    )
    filter_size: int = setting(
        3,
        "Percentage-closer filter edge: 1 (one bilinear comparison), 3, 5 or 7 (4, 9 or 16 bilinear "
        "comparisons weighted into a smooth kernel, Castaño 2013).",
        unit="texels",
        choices=(1, 3, 5, 7),
        define="FILTER_SIZE",
    )


@dataclass(slots=True)
class Lighting(Settings):
    """The deferred lighting pass: direct GGX/Smith light + image-based light (split sum) + emissive."""

    key: ClassVar[str] = "lighting"

    ambient: float = setting(
        0.25,
        "Radiance of the uniform environment used when the world has no Environment, linear, "
        "relative to white.",
        ge=0,
        le=100,
    )
    ambient_color: tuple[float, float, float] = setting(
        (0.6, 0.7, 0.9), "Linear RGB tint of that uniform environment (pale blue).", ge=0, le=1
    )
    view: str = setting(
        "all",
        "What the frame shows: ``all`` (alias ``lit``) or a debug view of a pass (the list grows "
        "with the passes; docs/settings.md has the built-in ones, ``speculum render --view x`` prints "
        "the valid ones). Shaded views are exposed and tonemapped; raw views (G-buffer contents, "
        "occlusion, confidence) are shown as stored.",
        choices="views",
        compile_time=True,
    )
    max_directional_lights: int = setting(
        4,
        "How many DirectionalLights are shaded (the brightest first are kept).",
        unit="count",
        ge=1,
        le=64,
        define="MAX_DIRECTIONAL_LIGHTS",
    )
    multiscatter: bool = setting(
        True,
        "Multi-scatter energy compensation of the specular lobe, ``1 + f0 (1 / dfg.y - 1)`` "
        "(Filament, after Kulla & Conty 2017), on direct and image-based light.",
        define="MULTISCATTER",
    )
    specular_occlusion: bool = setting(
        True,
        "Specular occlusion from ambient occlusion (Lagarde & de Rousiers 2014).",
        define="SPECULAR_OCCLUSION",
    )
    default_light: bool = setting(
        True,
        "When the scene has no light the engine draws and no DomeLight, light it as usdview does: a "
        "key light that follows the camera (from above its left shoulder) over the soft uniform "
        "environment of ``ambient``.",
    )
    default_light_intensity: float = setting(
        2.0, "Illuminance of that key light, in the units of a DistantLight's intensity.", ge=0, le=1e6
    )


@dataclass(slots=True)
class Lights(Settings):
    """The local lights (UsdLux SphereLight, RectLight, DiskLight, CylinderLight, with ShapingAPI
    spots): packed for the GPU each frame and assigned to view-space clusters (froxels) by a compute
    pass, so that the lighting pass shades each pixel with the lights of its cluster only
    (engine/render/lights.py). Always on, as the scene's lights are part of the scene."""

    key: ClassVar[str] = "lights"

    clustered: bool = setting(
        True,
        "Shade with the lights of each pixel's cluster; off: every pixel loops over every light "
        "(the naive deferred loop, for comparison).",
        define="CLUSTERED",
    )
    threshold: float = setting(
        0.005,
        "A light reaches as far as the irradiance it gives a surface facing it stays above this, in "
        "the units of a DistantLight's intensity (1/600 of the default sun); ``engine:light:range`` "
        "on a light sets its reach instead. The light fades to 0 at its reach (Karis 2013's window).",
        gt=0,
        le=1e3,
    )
    area_specular: str = setting(
        "ltc",
        "The specular lobe of an area light: ``ltc``, its integral over the light's polygon by "
        "linearly transformed cosines (Heitz et al. 2016, tables fitted by tools/fit_ltc.py), or "
        "``representative``, the lobe toward the light's point nearest the reflected ray with "
        "Karis 2013's normalisation (cheaper; tools/light_error.py measures both).",
        choices=("ltc", "representative"),
        define="AREA_SPECULAR",
    )
    max_per_cluster: int = setting(
        256,
        "Most lights one cluster holds; beyond, the faintest are left out of it (a warning says so).",
        unit="count",
        ge=8,
        le=4096,
        define="MAX_PER_CLUSTER",
    )
    shadows: int = setting(
        4,
        "Most local lights that cast shadows, chosen each frame by how bright they are where the "
        "camera is (a light's ``engine:light:shadows = true`` puts it first, ``false`` leaves it "
        "out): a spot (cone up to 60 degrees) gets one perspective map, any other light a cube of "
        "six, in one atlas. 0: no local shadows.",
        unit="count",
        ge=0,
        le=64,
    )
    shadow_resolution: int = setting(
        512, "Edge of each local shadow map (a spot's, or each face of a cube).", unit="texels", ge=32, le=4096
    )
    shadow_filter: int = setting(
        3,
        "Percentage-closer filter edge of local shadows: 1, 3, 5 or 7 (shaders/shadows/pcf.glsl).",
        unit="texels",
        choices=(1, 3, 5, 7),
        define="LOCAL_FILTER_SIZE",
    )
    shadow_bias: float = setting(
        1.0,
        "Receiver moved along its normal (times the sine of the light's angle to it) and toward the "
        "light by this many texels of its map beyond the filter's reach (Holbert 2011's normal "
        "offset, as the cascaded shadows do).",
        unit="texels",
        ge=0,
        le=10,
    )


@dataclass(slots=True)
class Transparency(Settings):
    """Surfaces that are not opaque (engine/render/transparent.py): those with opacity below 1 and
    no opacity threshold, drawn after the deferred lighting and lit by the same lights, image-based
    light and shadows, blended over what is behind them; and glass (transmission), which refracts
    the lit frame behind it. Always on: they are part of the scene."""

    key: ClassVar[str] = "transparency"

    mode: str = setting(
        "sorted",
        "How the blended surfaces combine: ``sorted``, drawn back to front (by the centre of each "
        "draw's box) with alpha blending; ``weighted``, weighted blended order-independent "
        "transparency (McGuire & Bavoil 2013), no sorting, exact where one surface covers a pixel.",
        choices=("sorted", "weighted"),
        define="TRANSPARENCY",
    )
    glass_thickness: float = setting(
        0.0,
        "How far the refracted ray runs inside glass before the frame behind is read where it "
        "lands, metres (USD says nothing of a surface's thickness); 0: the smallest side of the "
        "glass object's box (a pane bends little, a ball a lot).",
        unit="m",
        ge=0,
        le=100,
    )


@dataclass(slots=True)
class IBL(Effect):
    """Image-based light from the Environment (a DomeLight), split sum (Karis 2013).

    The environment becomes a cube map on the GPU; from it, also on the GPU: order-2 spherical
    harmonics of the irradiance (Ramamoorthi & Hanrahan 2001), the specular radiance prefiltered with
    GGX importance sampling per roughness level (filtered importance sampling, Křivánek & Colbert
    2008), and the DFG table of the height-correlated Smith GGX BRDF. The results are cached on
    disk, keyed by a hash of the environment's pixels and of these settings. Off: direct light
    only (the sky is still drawn).
    """

    key: ClassVar[str] = "ibl"

    specular_size: int = setting(
        256,
        "Face edge of the prefiltered cube map's first level (roughness 0); also the sky's resolution.",
        unit="texels",
        ge=4,
        le=2048,
        power_of_two=True,
        compile_time=True,
    )
    specular_levels: int = setting(
        6,
        "Roughness levels of the prefiltered map (level k: perceptual roughness k / (levels - 1)).",
        unit="count",
        ge=2,
        le=Derived(lambda s: int(math.log2(max(int(s.specular_size), 1))) + 1, "log2(specular_size) + 1",
                   ("specular_size",)),
        compile_time=True,
    )
    specular_samples: int = setting(
        64,
        "GGX samples per texel of the first prefiltered level (roughness 1 / (levels - 1)); each "
        "rougher level takes 4x more, up to 4096 (its texels are 4x fewer: the same work per level).",
        unit="count",
        ge=1,
        le=4096,
        compile_time=True,
    )
    dfg_size: int = setting(
        64, "Edge of the DFG table (rows: roughness 0..1, columns: NoV).", unit="texels", ge=8, le=512,
        compile_time=True,
    )
    dfg_samples: int = setting(
        1024,
        "Samples of the visible GGX normals per texel of the DFG table (the default puts every entry "
        "within 1 % of a quadrature).",
        unit="count",
        ge=16,
        le=65536,
        compile_time=True,
    )
    cache: bool = setting(
        True, "Keep the computed maps on disk, so that the next start with the same environment and "
        "settings loads them."
    )
    cache_dir: str = setting(
        "",
        "Folder of that cache; empty: $SPECULUM_CACHE_DIR, else the user cache folder (platformdirs "
        '``user_cache_dir("speculum")``/ibl).',
    )


@dataclass(slots=True)
class Sky(Effect):
    """The environment drawn as the background, where nothing was drawn. Off: a black background
    (the environment still lights the scene)."""

    key: ClassVar[str] = "sky"

    blur: float = setting(
        0.0,
        "Perceptual roughness at which the background is read from the prefiltered environment: "
        "0 = sharp, 1 = as blurred as the roughest level.",
        ge=0,
        le=1,
    )


@dataclass(slots=True)
class Tonemap(Settings):
    """Exposure, filmic curve and sRGB encoding of the lit HDR frame into the 8-bit output.

    The HDR frame is scaled by ``2^exposure`` times the exposure ``exposure_mode`` picks (metered
    from the frame by default, engine/render/exposure.py), then the curve maps it to [0, 1] and the
    sRGB transfer function encodes it. Linear outputs (.exr, .npy) are the HDR frame before all of
    this (bloom included, engine/render/bloom.py).
    """

    key: ClassVar[str] = "tonemap"

    exposure: float = setting(
        0.0,
        "Exposure compensation on top of the exposure of ``exposure_mode`` (in every mode): the HDR "
        "frame is scaled by 2^exposure.",
        unit="EV",
        ge=-16,
        le=16,
    )
    exposure_mode: str = setting(
        "auto",
        "``auto``: metered from the frame, adapting over time (``auto_exposure.*``). ``camera``: "
        "physical exposure from the Camera's USD exposure attributes, the linear scale "
        "``responsivity * 2^camera.exposure * time * (iso / 100) / fStop²`` = "
        "``2^(camera.exposure - EV100)`` (UsdGeomCamera::ComputeLinearExposureScale; 1 for USD's "
        "defaults). ``manual``: ``2^-ev100``, ignoring the camera. A USD camera that authors any "
        "exposure attribute is loaded with ``camera`` (unless it authors "
        "``engine:tonemap:exposure_mode``); every other camera meters.",
        choices=("auto", "camera", "manual"),
    )
    ev100: float = setting(
        0.0,
        "Exposure value at ISO 100 used when exposure_mode is manual: the frame is scaled by "
        "2^-ev100 (e.g. about 15 for a scene lit by a sun of 100000 lux; 0 = no scaling).",
        unit="EV",
        ge=-10,
        le=24,
    )
    curve: str = setting(
        "aces",
        "Tone curve applied after exposure, before the sRGB encoding: ``aces`` (Narkowicz's fit of "
        "the ACES filmic curve), ``agx`` (Sobotka's AgX, Wrensch's polynomial fit) or ``linear`` "
        "(clamp to [0, 1]).",
        choices=("aces", "agx", "linear"),
        define="CURVE",
    )


@dataclass(slots=True)
class AutoExposure(Settings):
    """Automatic exposure (engine/render/exposure.py), used when ``tonemap.exposure_mode`` is
    ``auto``: a histogram of the frame's log2 luminance, the mean of its central part (the darkest
    ``low_percent`` and the brightest ``1 - high_percent`` of the pixels left out), turned into the
    EV100 a reflected-light meter would pick (``log2(L * 100 / 12.5)``, Lagarde & de Rousiers 2014)
    and clamped to [``min_ev``, ``max_ev``]; the exposure moves toward it at ``speed_up`` or
    ``speed_down`` EV per second, easing in over the last ``transition`` EV (Bevy's adaptation).
    The first frame, and the first after a camera cut or a resize, take the target at once.
    ``tonemap.exposure`` is the compensation on top of it."""

    key: ClassVar[str] = "auto_exposure"

    min_ev: float = setting(
        -6.0,
        "Lowest exposure value (EV100) the meter picks, and the bottom of the histogram: a darker "
        "frame is not brightened further (-6: a scene lit by the full moon).",
        unit="EV",
        ge=-20,
        lt="max_ev",
    )
    max_ev: float = setting(
        18.0,
        "Highest exposure value (EV100) the meter picks, and the top of the histogram (about 16 for a "
        "scene in direct sun of 100,000 lux).",
        unit="EV",
        le=32,
    )
    low_percent: float = setting(
        0.3,
        "Fraction of the pixels, darkest first, left out of the mean, so that deep shadows and a "
        "black background do not brighten the frame (Bevy leaves out 10 %, Unreal 80 %; 0.3 put "
        "the mean output of the test scenes, McUsd and the demo between 0.36 and 0.44).",
        unit="fraction",
        ge=0,
        lt="high_percent",
    )
    high_percent: float = setting(
        0.95,
        "Fraction of the pixels, darkest first, below which the mean is taken: the brightest "
        "``1 - high_percent`` (the sun, highlights) are left out.",
        unit="fraction",
        le=1,
    )
    speed_up: float = setting(
        3.0,
        "How fast the exposure follows a frame that got brighter (Unreal's and Bevy's 3).",
        unit="EV/s",
        gt=0,
        le=100,
    )
    speed_down: float = setting(
        1.0,
        "How fast the exposure follows a frame that got darker (the eye adapts to the dark slowly; "
        "Unreal's and Bevy's 1).",
        unit="EV/s",
        gt=0,
        le=100,
    )
    transition: float = setting(
        1.5,
        "Distance to the target below which the adaptation slows down exponentially rather than "
        "moving at full speed (Bevy's ``exponential_transition_distance``); 0: linear to the end.",
        unit="EV",
        ge=0,
        le=16,
    )


@dataclass(slots=True)
class Bloom(Effect):
    """Bloom: the glow of bright light scattered in the lens and the eye (engine/render/bloom.py).

    Jimenez 2014's chain ("Next Generation Post Processing in Call of Duty: Advanced Warfare"): the
    lit HDR frame is downsampled ``levels`` times with a 13-tap filter (the first level averaged with
    Karis's weights so that one bright pixel does not flicker), then upsampled back with a 3x3 tent,
    each level blended with the coarser one by ``radius``; the result is mixed into the frame as
    ``lerp(hdr, bloom, intensity)`` in linear HDR, so that light is moved, not added (the frame's
    energy is kept). Physically based by default: every pixel blooms, no threshold.
    """

    key: ClassVar[str] = "bloom"

    intensity: float = setting(
        0.04,
        "Weight of the blurred frame in the mix: the fraction of every pixel's light spread around.",
        unit="fraction",
        ge=0,
        le=1,
    )
    levels: int = setting(
        6,
        "Downsampled levels of the chain (each half the size of the one before, the first at half "
        "the frame's): the widest glow reaches about 2^levels pixels. Fewer where the frame is "
        "small: the coarsest level keeps at least 8 pixels on its smaller edge.",
        unit="count",
        ge=1,
        le=12,
    )
    radius: float = setting(
        0.7,
        "Weight of the coarser level in each upsampling step: larger spreads the glow wider "
        "(0: only the first level's narrow glow).",
        unit="fraction",
        ge=0,
        le=1,
    )
    threshold: float = setting(
        0.0,
        "Only light above this exposed brightness blooms (a soft knee of half the threshold), as "
        "non-physical bloom does; 0: all light does (the default, physically based).",
        ge=0,
        le=100,
    )

@dataclass(slots=True)
class SSAO(Effect):
    """Screen-space ambient occlusion of the ambient (image-based) light (engine/render/ssao.py).

    ``mode`` picks the estimator: ``hemisphere``, the seed's (``samples`` points in the normal's
    hemisphere, directions regular (spherical Fibonacci, cosine-weighted), random lengths up to
    ``radius``, each counted when it ends behind the depth buffer), or ``gtao``, ground-truth ambient
    occlusion (Jimenez et al. 2016; Intel's XeGTAO): ``slices`` screen directions, ``steps`` depth
    samples per side of each, the cosine-weighted visible arc between the two horizons integrated
    analytically. Both are rotated per pixel by interleaved gradient noise that changes each frame
    (Jimenez 2014), then denoised by a depth- and normal-aware separable blur. The result multiplies
    the ambient light only (diffuse irradiance, and the specular through specular occlusion), never
    the direct light, unless ``apply`` says otherwise.
    """

    key: ClassVar[str] = "ssao"

    mode: str = setting("gtao", "The estimator.", choices=("gtao", "hemisphere"), compile_time=True)
    samples: int = setting(
        16, "Hemisphere mode: points per pixel (the seed's 12, 144 and 1024 all work).", unit="count",
        ge=1, le=4096, define="SAMPLES",
    )
    slices: int = setting(
        2, "GTAO mode: screen-space slice directions per pixel.", unit="count", ge=1, le=16, define="SLICES"
    )
    steps: int = setting(
        16,
        "GTAO mode: depth samples per side of each slice. Near a contact the horizon is found only by "
        "fine steps: on a 1 m ball resting on a floor, where the ray-traced AO is below 0.8, 2 x 4 "
        "full size is 0.17 too bright on average, 2 x 16 at half size 0.06 for the same samples a "
        "pixel (tests/test_ssao.py).",
        unit="count",
        ge=1,
        le=64,
        define="STEPS",
    )
    radius: float = setting(
        0.5,
        "Reach of the occlusion in the scene: geometry farther than this from the shaded point does "
        "not occlude it.",
        unit="m",
        gt=0,
        le=100,
    )
    bias: float = setting(
        0.02,
        "Hemisphere mode: a sample counts as occluded only when it is at least this far behind the "
        "depth buffer (and the points start this far off the surface along its normal), against "
        "self-occlusion of flat and curved surfaces.",
        unit="m",
        ge=0,
        lt="radius",
    )
    falloff: float = setting(
        0.2,
        "GTAO mode: fraction of ``radius`` over which an occluder's weight fades to 0 toward the "
        "radius (0: a hard cut at the radius). XeGTAO uses 0.615; against the ray-traced reference "
        "(an occluder within the radius occludes fully) that doubled the mean error of the test "
        "scenes (0.062 and 0.073 against 0.039 and 0.047 at 0.2), so the default softens only the "
        "last fifth.",
        unit="fraction",
        ge=0,
        le=1,
    )
    thickness: float = setting(
        0.0,
        "GTAO mode: thickness heuristic (Jimenez et al. 2016, section 4.3): 0 keeps the highest "
        "horizon found (every occluder infinitely thick); toward 1 a horizon that a farther sample "
        "falls below of is lowered toward it, so that thin objects occlude less.",
        ge=0,
        le=1,
    )
    intensity: float = setting(
        1.0,
        "Exponent on the occlusion, ``ao^intensity``: 1 keeps the estimate (what the tests compare "
        "with the ray-traced reference), above 1 darkens.",
        ge=0,
        le=8,
    )
    blur: bool = setting(True, "Denoise with the depth- and normal-aware separable blur.", compile_time=True)
    blur_radius: int = setting(
        4,
        "Half-width of the blur kernel in pixels of the AO buffer (the kernel is 2r + 1 taps per axis, "
        "Gaussian with sigma r / 2).",
        unit="px",
        ge=1,
        le=16,
        define="BLUR_RADIUS",
    )
    blur_depth: float = setting(
        0.05,
        "Blur edge stop: a tap whose view depth differs from the centre's by this fraction of the "
        "centre's depth weighs e^-1 (times the plane distance).",
        unit="fraction",
        gt=0,
        le=1,
    )
    half_res: bool = setting(
        True,
        "Compute (and blur) the occlusion at half the width and height, then upsample it with depth- "
        "and normal-aware weights (a quarter of the pixels: the default spends them on steps).",
        compile_time=True,
    )
    apply: str = setting(
        "ambient",
        "``ambient``: the occlusion multiplies the ambient light (diffuse irradiance, and specular "
        "through specular occlusion). ``final``: the seed's way, for comparison: the whole lit "
        "colour, direct sunlight included, is multiplied by it.",
        choices=("ambient", "final"),
        compile_time=True,
    )


@dataclass(slots=True)
class SSR(Effect):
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
    is accumulated over frames (``temporal``). By default the DDA skips what a min-depth pyramid
    proves empty (``tracer = "hiz"``) and one ray is traced per 2 x 2 pixels, resolved per pixel
    from its four nearest rays (``half_res``).
    """

    key: ClassVar[str] = "ssr"

    mode: str = setting(
        "mip",
        "``mip``: one mirror ray, glossy reflections by reading a coarser mip of the history where "
        "the GGX lobe's footprint is wider (the seed's roughness-to-mip lookup). ``stochastic``: "
        "``rays`` rays per pixel with directions importance-sampled from the GGX distribution of "
        "visible normals (Heitz 2018), averaged: the brute-force reference.",
        choices=("mip", "stochastic"),
        define="MODE",
    )
    tracer: str = setting(
        "hiz",
        "``dda``: the strided perspective-correct DDA (McGuire & Mara 2014; stride, jitter). "
        "``hiz``: the same DDA, which also skips runs of steps that a min-depth pyramid of the depth "
        "buffer proves empty (after Uludag 2014): the DDA's hits in fewer iterations over open "
        "space (sky, background), and max_steps counts iterations, so it reaches farther.",
        choices=("dda", "hiz"),
        define="TRACER",
    )
    half_res: bool = setting(
        True,
        "Trace one ray per 2 x 2 block of pixels (a quarter of the rays), then resolve every pixel "
        "from its four nearest rays with depth- and normal-aware weights (after Stachowiak 2015).",
        define="HALF_RES",
    )
    reuse: bool = setting(
        True,
        "With half_res: trace a quarter of the half-resolution rays each frame (one pixel of every "
        "2 x 2 block of them, in turn) and reuse the others from the previous frame where their "
        "surface was (by the motion vectors, checked by depth). A cut traces them all.",
    )
    stride: float = setting(8.0, "Pixels between two depth tests along the ray's major screen axis.",
                            unit="px", ge=1, le=64)
    glossy_stride: float = setting(
        4.0,
        "Stride multiplier at max_roughness (1 at roughness 0, linear between), with the iterations "
        "divided by it: a glossy surface reads a wide cone of the history, so its ray keeps its "
        "reach in fewer, longer steps.",
        unit="factor",
        ge=1,
        le=16,
    )
    max_steps: int = setting(
        48,
        "Most iterations per ray (before refinement): the dda tracer's reach is max_steps * stride "
        "pixels; the hiz tracer's skips go farther with the same count.",
        unit="count",
        ge=1,
        le=1024,
        define="MAX_STEPS",
    )
    max_distance: float = setting(
        50.0, "Longest ray, in view space (cut at the near plane).", unit="m", gt=0, le=1e6
    )
    thickness: float = setting(
        0.3, "Depth behind the depth buffer's surface still counted as a hit.", unit="m", gt=0, le=100
    )
    refine_steps: int = setting(
        4,
        "Bisection steps between the last step in front of the surface and the first behind it.",
        unit="count",
        ge=0,
        le=16,
        define="REFINE_STEPS",
    )
    jitter: float = setting(
        1.0,
        "Per-pixel, per-frame offset of the first step, fraction of a stride (interleaved gradient "
        "noise, Jimenez 2014): turns the stride's banding into noise.",
        unit="fraction",
        ge=0,
        le=1,
    )
    fade_steps: float = setting(
        0.2,
        "Fraction of max_steps (and of max_distance) at the end of the march over which the weight "
        "falls to 0 (0: no fade).",
        unit="fraction",
        ge=0,
        le=1,
    )
    fade_edge: float = setting(
        0.1,
        "Distance from the screen edge, fraction of the screen, over which the weight of a hit falls "
        "to 0 at the edge (0: no fade).",
        unit="fraction",
        ge=0,
        le=0.5,
    )
    fade_facing: float = setting(
        0.5,
        "Cosine between the reflected ray and the direction toward the camera at which the weight "
        "has fallen (linearly from cosine 0) to 0: rays toward the camera find little on screen "
        "(0: no fade).",
        ge=0,
        le=1,
    )
    max_roughness: float = setting(
        0.6, "Perceptual roughness above which no ray is traced (the environment alone).", ge=0, le=1
    )
    fade_roughness: float = setting(
        0.1, "Roughness range below max_roughness over which the weight falls to 0.", ge=0, le="max_roughness"
    )
    rays: int = setting(16, "Rays per pixel in the stochastic mode.", unit="count", ge=1, le=1024, define="RAYS")
    temporal: bool = setting(
        True,
        "Stochastic mode only: accumulate the reflection over frames, the reprojected accumulation "
        "clipped to this frame's 3x3 neighbourhood (Salvi 2016 variance clipping, after Karis 2014) "
        "so that a stale reflection does not linger. Reset with the history (first frame, resize, "
        "camera cut). Ignored by the mip mode.",
    )
    temporal_alpha: float = setting(
        0.1,
        "Weight of the new frame in the temporal blend (a running mean until 1 / alpha frames are "
        "accumulated; Karis 2014's 0.1; 1: no accumulation).",
        unit="fraction",
        gt=0,
        le=1,
    )
    temporal_clip: float = setting(
        1.0,
        "Half-width of the clipping box around the neighbourhood's mean (Salvi 2016's gamma; "
        "tests/test_ssr.py found 1 both closer to the reference and less stale than 1.25 at 2 rays; "
        "large: almost no clipping).",
        unit="standard deviations",
        gt=0,
        le=100,
    )


@dataclass(slots=True)
class TAA(Effect):
    """Temporal anti-aliasing (engine/render/taa.py, shaders/taa/): each frame samples its pixels at
    another sub-pixel offset (``jitter``: the first 16 points of the Halton (2, 3) sequence, the
    first frame after a cut at the pixels' centres), and the resolve blends it into the previous
    frames' result reprojected by the G-buffer's motion vectors, clipped to the colours this
    frame's 3x3 neighbourhood holds (Salvi 2016's variance box in YCoCg, Karis 2014's clip toward
    its centre). A still converges to the average of the jittered samples: the first frames are
    a running mean, then the blend is exponential with weight ``1 - feedback`` for the new frame.
    Resolved in linear HDR before exposure and tonemapping; .exr/.npy outputs are the resolved
    frame.
    """

    key: ClassVar[str] = "taa"

    feedback: float = setting(
        0.9375,
        "Weight of the history once the running mean has reached 1 / (1 - feedback) frames (the "
        "new frame's weight is max(1 - feedback, 1 / frames)). The default, 1 - 1/16, keeps the "
        "running mean over one whole jitter cycle of 16 frames, so a still is the exact average of "
        "its 16 samples; lower follows change faster and averages fewer samples.",
        unit="fraction",
        ge=0,
        lt=1,
    )
    variance_gamma: float = setting(
        1.0,
        "Half-width of the clipping box around the 3x3 neighbourhood's mean, in standard deviations "
        "(Salvi 2016's gamma: 1 rejects stale history hard, larger ghosts more). Where the pixel "
        "does not move the box also reaches the neighbourhood's min and max (so an aliased still "
        "edge converges instead of being clipped).",
        unit="standard deviations",
        gt=0,
        le=10,
    )
    jitter: bool = setting(
        True,
        "Move each frame's samples by the sub-pixel jitter sequence (off: no anti-aliasing of "
        "edges, the resolve only smooths over time).",
    )
