"""Deferred lighting pass (compute): G-buffer + depth -> linear HDR radiance (RGBA16F).

For each pixel, the world position is rebuilt from depth with the inverse view-projection
(shaders/common/camera.glsl); then, with the BRDF of shaders/common/brdf.glsl:

* every DirectionalLight (up to ``Lighting.max_directional_lights``, the brightest kept):
  GGX/Smith specular + Lambert diffuse weighted by (1 - F), times radiance = color * illuminance;
  the brightest one is shadowed by the shadow pass's cascaded maps (when the camera has Shadows);
* image-based light (when the camera has IBL settings) from the IBL pass's maps, split sum:
  diffuse from the irradiance SH, specular from the prefiltered cube and the DFG table;
* multi-scatter energy compensation on both specular lobes (``Lighting.multiscatter``); the
  ambient (image-based) terms are occluded by the material's occlusion times the screen-space
  ambient occlusion of a pass that declares the target :data:`AMBIENT_OCCLUSION` (engine/render/
  ssao.py: 1 where the camera has no SSAO settings), the specular one through specular occlusion
  (``Lighting.specular_occlusion``); the direct light never. With ``SSAO.apply = "final"`` the
  screen-space occlusion multiplies the whole lit colour instead (the seed's way, for comparison);
* screen-space reflections of a pass that declares :data:`SCREEN_REFLECTIONS` (engine/render/ssr.py,
  when the camera has SSR settings): where they hit, their radiance is the split sum's specular
  radiance, blended by their confidence with the prefiltered environment;
* emissive radiance from RT2.

Sky pixels (depth == 1) are 0: the sky pass fills them in the views that show the sky.
``Lighting.view`` selects what the frame shows (:data:`VIEWS`). The HDR image is linear radiance
before exposure, clamped to the largest half float.
"""

from __future__ import annotations

import logging
import math

import moderngl
import numpy as np

from engine.components.effects import Lighting, Shadows
from engine.render import gbuffer, shadows
from engine.render.checks import in_range
from engine.render.frame import FrameData, LightData
from engine.render.ibl import IBLPass
from engine.render.shaders import DefineValue, ShaderLibrary
from engine.render.shadows import ShadowPass
from engine.render.targets import Targets
from engine.render.uniforms import set_uniform

log = logging.getLogger(__name__)

HDR = "lighting.hdr"
SHADER = "lighting/lighting.comp"
#: The optional input this pass reads when a pass declared it: screen-space ambient occlusion,
#: red channel in [0, 1] (any size: read with linear filtering). It multiplies the ambient terms.
AMBIENT_OCCLUSION = "ssao.ao"
#: The optional input read when a pass declared it and the camera has SSR settings: screen-space
#: reflections at full size, rgb radiance and a confidence (engine/render/ssr.py). Where a > 0 it
#: replaces the prefiltered environment as the specular radiance, blended by a.
SCREEN_REFLECTIONS = "ssr.reflection"
#: Work-group edge in pixels (8 x 8 = 64 invocations, a multiple of NVIDIA's 32 and AMD's 64 lanes).
LOCAL_SIZE = 8
#: Shaded views, exposed and tonemapped. "lit" is an alias of "all".
SHADED_VIEWS = (
    "all",
    "lit",
    "none",
    "direct",
    "direct+diffuse",
    "ibl-diffuse",
    "ibl-specular",
    "irradiance",
    "prefiltered",
    "ssr",
)
#: Views shown as stored (no exposure, curve or sRGB encoding): values in [0, 1].
RAW_VIEWS = (
    "albedo",
    "normal",
    "roughness",
    "metallic",
    "depth",
    "occlusion",
    "dfg",
    "specular-occlusion",
    "ao",
    "shadow",
    "cascades",
    "ssr-confidence",
    "ssr_confidence",
)
#: Every Lighting.view value.
VIEWS = SHADED_VIEWS + RAW_VIEWS
#: Views where the sky pass draws the environment behind the surfaces.
SKY_VIEWS = frozenset({"all", "lit", "none", "direct", "direct+diffuse", "ssr", "ssr-confidence", "ssr_confidence"})
ALIASES = {"lit": "all", "ssr_confidence": "ssr-confidence"}
#: Accepted range of Lighting.max_directional_lights.
MAX_LIGHTS_RANGE = (1, 64)

# Rec. 709 luminance weights (ITU-R BT.709), to rank lights by brightness.
_LUMA = np.array([0.2126, 0.7152, 0.0722])


def view_define(view: str) -> str:
    """The GLSL name of `view`: ``direct+diffuse`` -> ``VIEW_DIRECT_DIFFUSE`` (aliases resolved)."""
    name = ALIASES.get(view, view)
    return "VIEW_" + name.upper().replace("+", "_").replace("-", "_")


def is_raw(view: str) -> bool:
    """Whether `view` is shown as stored (no exposure, curve or sRGB encoding)."""
    return view in RAW_VIEWS


def check_view(view: str) -> None:
    if view not in VIEWS:
        raise ValueError(f"Lighting.view must be one of {', '.join(VIEWS)}; got {view!r}")


def defines(
    settings: Lighting,
    shadow_settings: Shadows | None = None,
    has_ibl: bool = True,
    has_ao: bool = False,
    ao_final: bool = False,
    has_ssr: bool = False,
) -> dict[str, DefineValue]:
    """The #defines lighting.comp is compiled with for `settings` (ValueError on a bad value)."""
    check_view(settings.view)
    in_range(settings, "max_directional_lights", *MAX_LIGHTS_RANGE)
    count = settings.max_directional_lights
    out: dict[str, DefineValue] = {"LOCAL_SIZE": LOCAL_SIZE, "MAX_DIRECTIONAL_LIGHTS": count}
    canonical = [v for v in VIEWS if v not in ALIASES]
    out.update({view_define(name): i for i, name in enumerate(canonical)})
    out["VIEW"] = view_define(settings.view)
    out["HAS_IBL"] = has_ibl
    out["HAS_AO"] = has_ao
    out["AO_FINAL"] = has_ao and ao_final
    out["HAS_SSR"] = has_ssr
    out["MULTISCATTER"] = bool(settings.multiscatter)
    out["SPECULAR_OCCLUSION"] = bool(settings.specular_occlusion)
    out.update(shadows.defines(shadow_settings))
    return out


def select_lights(lights: list[LightData], limit: int) -> list[LightData]:
    """At most `limit` lights: all of them in order when they fit, else the brightest."""
    if len(lights) <= limit:
        return lights
    ranked = sorted(lights, key=lambda light: -float(_LUMA @ np.asarray(light.radiance, dtype=float)))
    return ranked[:limit]


class LightingPass:
    """Shades the G-buffer into the HDR target, with the maps of the IBL and shadow passes."""

    def __init__(
        self, ctx: moderngl.Context, shaders: ShaderLibrary, targets: Targets, ibl: IBLPass, shadow: ShadowPass
    ) -> None:
        self.ctx = ctx
        self.shaders = shaders
        self.targets = targets
        self.ibl = ibl
        self.shadow = shadow
        targets.declare(HDR, 4, "f2")
        self._warned_lights = False

    def run(self, frame: FrameData) -> None:
        settings = frame.lighting
        maps = self.shadow.maps
        has_ao = AMBIENT_OCCLUSION in self.targets
        ao_final = frame.ssao is not None and frame.ssao.apply == "final"
        has_ibl = frame.ibl is not None and self.ibl.maps is not None
        has_ssr = SCREEN_REFLECTIONS in self.targets and frame.ssr is not None
        shader = self.shaders.compute(
            SHADER, defines(settings, maps.settings if maps is not None else None, has_ibl, has_ao, ao_final, has_ssr)
        )
        t = self.targets
        units: list[tuple[str, moderngl.Texture | moderngl.TextureCube]] = [
            ("u_albedo_roughness", t[gbuffer.ALBEDO_ROUGHNESS]),
            ("u_normal_metallic", t[gbuffer.NORMAL_METALLIC]),
            ("u_emissive", t[gbuffer.EMISSIVE]),
            ("u_depth", t[gbuffer.DEPTH]),
        ]
        if has_ao:
            units.append(("u_ao", t[AMBIENT_OCCLUSION]))
        if has_ssr:
            units.append(("u_ssr", t[SCREEN_REFLECTIONS]))
        assert self.ibl.dfg is not None, "the IBL pass runs before the lighting pass"
        units.append(("u_dfg", self.ibl.dfg))
        if has_ibl:
            assert self.ibl.maps is not None
            units.append(("u_prefiltered", self.ibl.maps.prefiltered))
        if maps is not None:
            units.append(("u_shadow_atlas", maps.atlas))
        for unit, (name, texture) in enumerate(units):
            texture.use(unit)
            set_uniform(shader, name, unit)
        t[HDR].bind_to_image(0, read=False, write=True)

        lights = select_lights(frame.lights, settings.max_directional_lights)
        if len(lights) < len(frame.lights) and not self._warned_lights:
            log.warning(
                "%d directional lights, shading the %d brightest (Lighting.max_directional_lights)",
                len(frame.lights),
                len(lights),
            )
            self._warned_lights = True
        n = settings.max_directional_lights
        directions = np.zeros((n, 3))
        radiance = np.zeros((n, 3))
        for i, light in enumerate(lights):
            directions[i] = light.direction
            radiance[i] = light.radiance
        shadowed = -1
        if maps is not None:
            caster = frame.lights[maps.light]
            shadowed = next((i for i, light in enumerate(lights) if light is caster), -1)
            self._shadow_uniforms(shader, maps)

        camera = np.linalg.inv(frame.view)
        forward = -camera[:3, 2] / np.linalg.norm(camera[:3, 2])
        set_uniform(shader, "u_inverse_view_projection", np.linalg.inv(frame.view_projection))
        set_uniform(shader, "u_camera_position", tuple(float(c) for c in frame.camera_position))
        set_uniform(shader, "u_camera_forward", tuple(float(c) for c in forward))
        set_uniform(shader, "u_light_count", len(lights))
        set_uniform(shader, "u_light_direction", directions)
        set_uniform(shader, "u_light_radiance", radiance)
        set_uniform(shader, "u_shadow_light", shadowed)
        set_uniform(shader, "u_dfg_size", float(self.ibl.dfg_size))
        if has_ibl:
            assert self.ibl.maps is not None
            env = frame.uniform_environment()
            set_uniform(shader, "u_prefiltered_lods", float(self.ibl.maps.levels - 1))
            set_uniform(shader, "u_sh", self.ibl.maps.sh)
            set_uniform(shader, "u_env_from_world", np.asarray(env.from_world, dtype=float))
            set_uniform(shader, "u_env_radiance", tuple(float(c) for c in env.radiance))
        width, height = t.size
        shader.run(math.ceil(width / LOCAL_SIZE), math.ceil(height / LOCAL_SIZE))
        self.ctx.memory_barrier()

    @staticmethod
    def _shadow_uniforms(shader: moderngl.ComputeShader, maps: shadows.ShadowMaps) -> None:
        count = maps.settings.cascades
        matrices = np.tile(np.eye(4), (count, 1, 1))
        splits = np.full(count, -1.0)  # a cascade that was not fitted (nothing drawn) holds nothing
        texels = np.ones(count)
        for i, c in enumerate(maps.cascades[:count]):
            matrices[i] = c.to_tile
            splits[i] = c.far
            texels[i] = c.texel
        set_uniform(shader, "u_shadow_matrix", matrices.transpose(0, 2, 1))  # (C, 4, 4): GL's column-major
        set_uniform(shader, "u_shadow_split", splits)
        set_uniform(shader, "u_shadow_texel", texels)
        set_uniform(shader, "u_shadow_texels", float(maps.settings.resolution))
        set_uniform(shader, "u_shadow_depth_bias", float(maps.settings.depth_bias))
        set_uniform(shader, "u_shadow_normal_bias", float(maps.settings.normal_bias))
        set_uniform(shader, "u_shadow_fade", tuple(float(f) for f in maps.fade))

    def release(self) -> None:
        pass
