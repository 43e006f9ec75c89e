"""Tone mapping pass (compute): HDR radiance * exposure -> filmic curve -> sRGB OETF -> RGBA8.

Exposure (:func:`exposure_scale`) is ``2^Tonemap.exposure`` times the camera's physical exposure:
with ``exposure_mode = "camera"``, USD's linear exposure scale of the Camera's exposure attributes,
``responsivity * 2^exposure * time * (iso / 100) / fStop^2`` (UsdGeomCamera::
ComputeLinearExposureScale), i.e. ``2^(exposure - EV100)`` with EV100 = log2(N^2 / t) - log2(S / 100)
(the exposure value at ISO 100; Lagarde & de Rousiers 2014, "Moving Frostbite to PBR", section
5.1) -- 1 for USD's default camera; with ``"manual"``, ``2^-Tonemap.ev100``. (Frostbite's
saturation-based exposure divides by a further 1.2; we keep USD's, so that a USD camera means the
same here as in other USD renderers.)

The curve is Narkowicz's fit of the ACES filmic curve, AgX (Sobotka; Wrensch's fit), or a clamp
(``Tonemap.curve = "linear"``): shaders/post/tonemap.comp cites them. When the lighting pass shows
a raw view (lighting.RAW_VIEWS), values are passed through unchanged (clamped to [0, 1], no
exposure, curve or sRGB encoding), so the 8-bit output reads back as round(value * 255).
"""

from __future__ import annotations

import math

import moderngl

from engine.components.effects import Tonemap
from engine.components.render import Camera
from engine.render import lighting
from engine.render.checks import one_of
from engine.render.frame import FrameData
from engine.render.shaders import DefineValue, ShaderLibrary
from engine.render.targets import Targets
from engine.render.uniforms import set_uniform

LDR = "tonemap.ldr"
SHADER = "post/tonemap.comp"
#: Work-group edge in pixels.
LOCAL_SIZE = 8
#: Tonemap.curve values; "raw" is used for the lighting pass's raw views.
CURVES = ("aces", "agx", "linear")
#: Tonemap.exposure_mode values.
EXPOSURE_MODES = ("camera", "manual")


def exposure_scale(settings: Tonemap, camera: Camera) -> float:
    """The linear factor on radiance before the curve (see the module docstring)."""
    one_of(settings, "exposure_mode", EXPOSURE_MODES)
    compensation = 2.0 ** float(settings.exposure)
    if settings.exposure_mode == "manual":
        return compensation * 2.0 ** -float(settings.ev100)
    if camera.exposure_f_stop <= 0.0 or camera.exposure_time < 0.0 or camera.exposure_iso < 0.0:
        raise ValueError(
            f"camera exposure needs fStop > 0, time >= 0, iso >= 0; got fStop {camera.exposure_f_stop}, "
            f"time {camera.exposure_time}, iso {camera.exposure_iso}"
        )
    physical = (
        float(camera.exposure_responsivity)
        * 2.0 ** float(camera.exposure)
        * float(camera.exposure_time)
        * (float(camera.exposure_iso) / 100.0)
        / float(camera.exposure_f_stop) ** 2
    )
    return compensation * physical


def defines(settings: Tonemap, raw: bool = False) -> dict[str, DefineValue]:
    """The #defines tonemap.comp is compiled with (ValueError on an unknown curve)."""
    one_of(settings, "curve", CURVES)
    names = [*CURVES, "raw"]
    out: dict[str, DefineValue] = {"LOCAL_SIZE": LOCAL_SIZE}
    out.update({f"CURVE_{name.upper()}": i for i, name in enumerate(names)})
    out["CURVE"] = "CURVE_RAW" if raw else f"CURVE_{settings.curve.upper()}"
    return out


class TonemapPass:
    """Writes the 8-bit sRGB output target from the HDR target."""

    def __init__(self, ctx: moderngl.Context, shaders: ShaderLibrary, targets: Targets) -> None:
        self.ctx = ctx
        self.shaders = shaders
        self.targets = targets
        targets.declare(LDR, 4, "f1")

    def run(self, frame: FrameData) -> None:
        raw = lighting.is_raw(frame.lighting.view)
        shader = self.shaders.compute(SHADER, defines(frame.tonemap, raw))
        t = self.targets
        t[lighting.HDR].use(0)
        set_uniform(shader, "u_hdr", 0)
        set_uniform(shader, "u_exposure", exposure_scale(frame.tonemap, frame.camera))
        t[LDR].bind_to_image(0, read=False, write=True)
        width, height = t.size
        shader.run(math.ceil(width / LOCAL_SIZE), math.ceil(height / LOCAL_SIZE))
        self.ctx.memory_barrier()

    def release(self) -> None:
        pass
