"""Deferred lighting pass (compute): G-buffer + depth -> linear HDR radiance (RGBA16F).

For each pixel, the world position is rebuilt from depth with the inverse view-projection
(shaders/common/camera.glsl); then, with the BRDF of shaders/common/brdf.glsl:

* every DirectionalLight (up to ``Lighting.max_directional_lights``, the brightest kept):
  GGX/Smith specular + Lambert diffuse weighted by (1 - F), times radiance = color * illuminance;
* the uniform ambient sky of radiance L = ambient * ambient_color: diffuse L * albedo * (1 - metallic)
  and specular L * EnvBRDFApprox(f0, roughness, NoV) (Karis 2014) until image-based light lands;
* emissive radiance from RT2.

Sky pixels (depth == 1) get L. ``Lighting.view`` selects a debug view instead (see VIEWS).
The HDR image is linear radiance before exposure, clamped to the largest half float.
"""

from __future__ import annotations

import logging
import math

import moderngl
import numpy as np

from engine.components.effects import Lighting
from engine.render import gbuffer
from engine.render.frame import FrameData, LightData
from engine.render.shaders import DefineValue, ShaderLibrary
from engine.render.targets import Targets
from engine.render.uniforms import set_uniform

log = logging.getLogger(__name__)

HDR = "lighting.hdr"
SHADER = "lighting/lighting.comp"
#: Work-group edge in pixels (8 x 8 = 64 invocations, a multiple of NVIDIA's 32 and AMD's 64 lanes).
LOCAL_SIZE = 8
#: Lighting.view values, in the order of their VIEW_* numbers in lighting.comp.
VIEWS = ("lit", "albedo", "normal", "roughness", "metallic", "depth")
#: Accepted range of Lighting.max_directional_lights.
MAX_LIGHTS_RANGE = (1, 64)

# Rec. 709 luminance weights (ITU-R BT.709), to rank lights by brightness.
_LUMA = np.array([0.2126, 0.7152, 0.0722])


def defines(settings: Lighting) -> dict[str, DefineValue]:
    """The #defines lighting.comp is compiled with for `settings` (ValueError on a bad value)."""
    if settings.view not in VIEWS:
        raise ValueError(f"Lighting.view must be one of {', '.join(VIEWS)}; got {settings.view!r}")
    lo, hi = MAX_LIGHTS_RANGE
    count = settings.max_directional_lights
    if not lo <= count <= hi:
        raise ValueError(f"Lighting.max_directional_lights must be in [{lo}, {hi}]; got {count}")
    out: dict[str, DefineValue] = {"LOCAL_SIZE": LOCAL_SIZE, "MAX_DIRECTIONAL_LIGHTS": count}
    out.update({f"VIEW_{name.upper()}": i for i, name in enumerate(VIEWS)})
    out["VIEW"] = f"VIEW_{settings.view.upper()}"
    return out


def select_lights(lights: list[LightData], limit: int) -> list[LightData]:
    """At most `limit` lights: all of them in order when they fit, else the brightest."""
    if len(lights) <= limit:
        return lights
    ranked = sorted(lights, key=lambda light: -float(_LUMA @ np.asarray(light.radiance, dtype=float)))
    return ranked[:limit]


class LightingPass:
    """Shades the G-buffer into the HDR target."""

    def __init__(self, ctx: moderngl.Context, shaders: ShaderLibrary, targets: Targets) -> None:
        self.ctx = ctx
        self.shaders = shaders
        self.targets = targets
        targets.declare(HDR, 4, "f2")
        self._warned_lights = False

    def run(self, frame: FrameData) -> None:
        settings = frame.lighting
        shader = self.shaders.compute(SHADER, defines(settings))
        t = self.targets
        for unit, (name, target) in enumerate(
            [
                ("u_albedo_roughness", gbuffer.ALBEDO_ROUGHNESS),
                ("u_normal_metallic", gbuffer.NORMAL_METALLIC),
                ("u_emissive", gbuffer.EMISSIVE),
                ("u_depth", gbuffer.DEPTH),
            ]
        ):
            t[target].use(unit)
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
        sky = float(settings.ambient) * np.asarray(settings.ambient_color, dtype=float)

        set_uniform(shader, "u_inverse_view_projection", np.linalg.inv(frame.view_projection))
        set_uniform(shader, "u_camera_position", tuple(float(c) for c in frame.camera_position))
        set_uniform(shader, "u_sky_radiance", tuple(float(c) for c in sky))
        set_uniform(shader, "u_light_count", len(lights))
        set_uniform(shader, "u_light_direction", directions)
        set_uniform(shader, "u_light_radiance", radiance)
        width, height = t.size
        shader.run(math.ceil(width / LOCAL_SIZE), math.ceil(height / LOCAL_SIZE))
        self.ctx.memory_barrier()

    def release(self) -> None:
        pass
