"""Deferred lighting pass (compute): G-buffer + depth -> linear HDR radiance (RGBA16F).

For each pixel, the world position is rebuilt from depth with the inverse view-projection
(shaders/common/camera.glsl); then, with the BRDF of shaders/common/brdf.glsl:

* every DirectionalLight (up to ``Lighting.max_directional_lights``, the brightest kept):
  GGX/Smith specular + Lambert diffuse weighted by (1 - F), times radiance = color * illuminance;
  the brightest one is shadowed by the shadow pass's cascaded maps (when it published them);
* image-based light (when the IBL pass published the environment's light): split sum, diffuse
  from the irradiance SH, specular from the prefiltered cube and the DFG table;
* multi-scatter energy compensation on both specular lobes (``Lighting.multiscatter``); the
  ambient (image-based) terms are occluded by the material's occlusion times the ambient
  occlusion written into :data:`AMBIENT_OCCLUSION` when a pass produced it this frame (the SSAO
  pass does), the specular one through specular occlusion (``Lighting.specular_occlusion``); the
  direct light never -- unless its producer publishes it with ``AO_FINAL``: then it multiplies
  the whole lit colour instead (the seed's way, ``SSAO.apply = "final"``);
* screen-space reflections written into :data:`SCREEN_REFLECTIONS` when a pass produced them (the
  SSR pass does): where they hit, their radiance is the split sum's specular radiance, blended by
  their confidence with the prefiltered environment;
* emissive radiance from RT2.

The two inputs are this pass's own slots: the passes that fill them name them, not the other way
round. Sky pixels (depth == 1) are 0: the sky pass fills them in the views that show the sky.
``Lighting.view`` selects what the frame shows; this pass draws its own views (:attr:`LightingPass.views`)
and shades the whole frame for the views of other passes. The HDR image is linear radiance before
exposure, clamped to the largest half float.
"""

from __future__ import annotations

import logging
import math
from typing import Any

import numpy as np

from engine.components.effects import Lighting
from engine.render import gbuffer, ibl, lights, local_shadows, shadows
from engine.render.frame import FrameData, LightData
from engine.render.passes import Input, Pass, RenderContext, Target, View
from engine.render.shaders import DefineValue
from engine.settings import choice_define
from engine.settings import defines as settings_defines

log = logging.getLogger(__name__)

HDR = "lighting.hdr"
SHADER = "lighting/lighting.comp"
#: The optional input slot for ambient occlusion: red channel in [0, 1] (any size: read with linear
#: filtering). It multiplies the ambient terms (or, published with AO_FINAL, the whole colour).
AMBIENT_OCCLUSION = "ambient_occlusion"
#: The optional input slot for screen-space reflections at full size: rgb radiance and a confidence.
#: Where a > 0 it replaces the prefiltered environment as the specular radiance, blended by a.
SCREEN_REFLECTIONS = "screen_reflections"

# Rec. 709 luminance weights (ITU-R BT.709), to rank lights by brightness.
_LUMA = np.array([0.2126, 0.7152, 0.0722])


def view_define(view: str) -> str:
    """The GLSL name of `view`: ``direct+diffuse`` -> ``VIEW_DIRECT_DIFFUSE``."""
    return "VIEW_" + choice_define(view)


def defines(
    settings: Lighting, view: str = "all", inputs: dict[str, DefineValue] | None = None
) -> dict[str, DefineValue]:
    """The #defines lighting.comp is compiled with: the settings' own, `view` (one of
    LightingPass.views, else ``all``) and the defines of the inputs (see LightingPass.run);
    without `inputs`, as with none of them produced."""
    out: dict[str, DefineValue] = {**settings_defines(settings)}
    own = [v.name for v in LightingPass.views]
    out.update({view_define(name): i for i, name in enumerate(own)})
    out["VIEW"] = view_define(view if view in own else "all")
    out.update({"HAS_AO": False, "AO_FINAL": False, "HAS_SSR": False, "HAS_IBL": False, "HAS_LOCAL_LIGHTS": False,
                "HAS_LOCAL_SHADOWS": False, **shadows.NO_SHADOWS})
    out.update(inputs or {})
    return out


def default_rig(frame: FrameData, settings: Lighting) -> LightData | None:
    """The key light of the default rig (Lighting.default_light), or None when the frame has a
    light the engine draws, a DomeLight, or the rig is off: as usdview's camera light, from above
    the camera's left shoulder (toward-light = 0.45 up, 0.35 left, 0.82 back, in the camera's
    frame), of Lighting.default_light_intensity; the environment stays the soft uniform ambient."""
    if not settings.default_light or frame.lights or frame.local_lights or frame.environment is not None:
        return None
    camera = np.linalg.inv(frame.view)
    direction = camera[:3, :3] @ np.array([-0.35, 0.45, 0.82])
    direction /= np.linalg.norm(direction)
    return LightData(direction=direction, radiance=np.full(3, float(settings.default_light_intensity)))


def select_lights(lights: list[LightData], limit: int) -> list[LightData]:
    """At most `limit` lights: all of them in order when they fit, else the brightest."""
    if len(lights) <= limit:
        return lights
    ranked = sorted(lights, key=lambda light: -float(_LUMA @ np.asarray(light.radiance, dtype=float)))
    return ranked[:limit]


#: What lighting a surface reads besides the G-buffer (shaders/lighting/surface.glsl): the DFG
#: table, the environment, the shadow maps, the local lights and their shadows. A pass that lights
#: surfaces (this one, the transparent pass) reads these and fills :func:`light_bindings`.
LIGHT_READS = (
    ibl.DFG_TABLE,
    Input(ibl.ENVIRONMENT_LIGHT, optional=True, define="HAS_IBL"),
    Input(shadows.MAPS, optional=True),
    Input(lights.LOCAL_LIGHTS, optional=True, define="HAS_LOCAL_LIGHTS"),
    Input(local_shadows.LOCAL_SHADOWS, optional=True, define="HAS_LOCAL_SHADOWS"),
)


def directional_lights(frame: FrameData, settings: Lighting) -> list[LightData]:
    """The directional lights a frame shades with: at most Lighting.max_directional_lights, the
    brightest, or the default rig's key light (see default_rig)."""
    rig = default_rig(frame, settings)
    if rig is not None:
        return [rig]
    return select_lights(frame.lights, settings.max_directional_lights)


def light_bindings(reader: Pass, frame: FrameData, settings: Lighting,
                   directional: list[LightData]) -> tuple[list[tuple[str, Any]], dict[str, object]]:
    """(textures, uniforms) of shaders/lighting/surface.glsl for `reader`, a pass whose reads
    include LIGHT_READS, shading `directional` (binds the local lights' storage buffers)."""
    maps = reader.input(shadows.MAPS)
    env = reader.input(ibl.ENVIRONMENT_LIGHT)
    dfg = reader.input(ibl.DFG_TABLE)
    assert dfg is not None, "the IBL pass publishes the DFG table every frame"
    textures: list[tuple[str, Any]] = [("u_dfg", dfg.texture)]
    if env is not None:
        textures.append(("u_prefiltered", env.maps.prefiltered))
    if maps is not None:
        textures.append(("u_shadow_atlas", maps.atlas))
    n = settings.max_directional_lights
    directions = np.zeros((n, 3))
    radiance = np.zeros((n, 3))
    sin_sigma = np.zeros(n)
    for i, light in enumerate(directional):
        directions[i] = light.direction
        radiance[i] = light.radiance
        sin_sigma[i] = math.sin(math.radians(min(max(float(light.angle), 0.0), 180.0)) / 2.0)
    uniforms: dict[str, object] = {}
    shadowed = -1
    if maps is not None:
        caster = frame.lights[maps.light]
        shadowed = next((i for i, light in enumerate(directional) if light is caster), -1)
        uniforms.update(maps.uniforms())
    camera = np.linalg.inv(frame.view)
    forward = -camera[:3, 2] / np.linalg.norm(camera[:3, 2])
    uniforms.update({
        "u_camera_position": tuple(float(c) for c in frame.camera_position),
        "u_camera_forward": tuple(float(c) for c in forward),
        "u_light_count": len(directional),
        "u_light_direction": directions,
        "u_light_radiance": radiance,
        "u_light_sin_sigma": sin_sigma,
        "u_shadow_light": shadowed,
        "u_dfg_size": float(dfg.size),
    })
    local = reader.input(lights.LOCAL_LIGHTS)
    if local is not None:
        local.bind()
        uniforms.update(local.uniforms())
        textures += local.textures()
        local_maps = reader.input(local_shadows.LOCAL_SHADOWS)
        if local_maps is not None:
            local_maps.bind()
            uniforms.update(local_maps.uniforms())
            textures.append(("u_local_shadow_atlas", local_maps.atlas))
    if env is not None:
        uniforms.update({
            "u_prefiltered_lods": float(env.maps.levels - 1),
            "u_sh": env.maps.sh,
            "u_env_from_world": env.from_world,
            "u_env_radiance": tuple(float(c) for c in env.radiance),
        })
    return textures, uniforms


class LightingPass(Pass):
    """Shades the G-buffer into the HDR target, with what the IBL, shadow, AO and reflection passes
    produced this frame."""

    name = "lighting"
    settings = Lighting
    reads = (
        gbuffer.ALBEDO_ROUGHNESS,
        gbuffer.NORMAL_METALLIC,
        gbuffer.EMISSIVE,
        gbuffer.SPECULAR,
        gbuffer.COAT,
        gbuffer.DEPTH,
        *LIGHT_READS,
        Input(AMBIENT_OCCLUSION, optional=True, define="HAS_AO"),
        Input(SCREEN_REFLECTIONS, optional=True, define="HAS_SSR"),
    )
    writes = (Target(HDR, 4, "f2"),)
    views = (
        View("all", sky=True, history=True, aliases=("lit",), doc="the lit frame"),
        View("none", sky=True, doc="unlit: albedo + emissive (the seed's first figure)"),
        View("direct", sky=True, doc="direct light + emissive"),
        View("direct+diffuse", sky=True, doc="+ diffuse image-based light"),
        View("ibl-diffuse", doc="the image-based diffuse term alone"),
        View("ibl-specular", doc="the image-based specular term alone"),
        View("irradiance", doc="what a white Lambertian surface reflects of the environment"),
        View("prefiltered", doc="the prefiltered radiance read for the specular term"),
        View("dfg", raw=True, doc="the split-sum scale and bias in red and green"),
        View("specular-occlusion", raw=True, doc="specular occlusion"),
        View("shadow", raw=True, doc="1 = lit by the shadowed light"),
        View("cascades", raw=True, doc="shadow cascades tinted red, green, blue, yellow"),
    )

    def __init__(self, gpu: RenderContext) -> None:
        super().__init__(gpu)
        self._warned_lights = False
        self._told_rig = False

    def run(self, frame: FrameData) -> None:
        settings = self.settings_of(frame)
        shader = self.shaders.compute(SHADER, defines(settings, self.gpu.view.name, self.input_defines()))
        t = self.targets
        directional = directional_lights(frame, settings)
        if default_rig(frame, settings) is not None and not self._told_rig:
            log.info("no light the engine draws and no DomeLight: lit by the default rig, a key light that "
                     "follows the camera (--set lighting.default_light=false turns it off)")
            self._told_rig = True
        if len(directional) < len(frame.lights) and not self._warned_lights:
            log.warning(
                "%d directional lights, shading the %d brightest (Lighting.max_directional_lights)",
                len(frame.lights),
                len(directional),
            )
            self._warned_lights = True
        light_textures, uniforms = light_bindings(self, frame, settings, directional)
        textures: list[tuple[str, Any]] = [
            ("u_albedo_roughness", t[gbuffer.ALBEDO_ROUGHNESS]),
            ("u_normal_metallic", t[gbuffer.NORMAL_METALLIC]),
            ("u_emissive", t[gbuffer.EMISSIVE]),
            ("u_specular", t[gbuffer.SPECULAR]),
            ("u_coat", t[gbuffer.COAT]),
            ("u_depth", t[gbuffer.DEPTH]),
            *light_textures,
        ]
        for slot, uniform in ((AMBIENT_OCCLUSION, "u_ao"), (SCREEN_REFLECTIONS, "u_ssr")):
            if self.has(slot):
                textures.append((uniform, t[slot]))
        uniforms["u_inverse_view_projection"] = np.linalg.inv(frame.view_projection)
        self.gpu.dispatch(shader, t.size, textures=textures, images=[(t[HDR], False, True, 0)], uniforms=uniforms)
