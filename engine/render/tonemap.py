"""Tone mapping pass (compute): HDR radiance * 2^exposure -> filmic curve -> sRGB OETF -> RGBA8.

The curve is Narkowicz's fit of the ACES filmic curve (shaders/post/tonemap.comp cites it), or a
clamp (``Tonemap.curve = "linear"``). When the lighting pass shows a debug view, values are passed
through unchanged (clamped to [0, 1], no exposure, curve or sRGB encoding), so the 8-bit output
reads back as round(value * 255).
"""

from __future__ import annotations

import math

import moderngl

from engine.components.effects import Tonemap
from engine.render import lighting
from engine.render.frame import FrameData
from engine.render.shaders import DefineValue, ShaderLibrary
from engine.render.targets import Targets
from engine.render.uniforms import set_uniform

LDR = "tonemap.ldr"
SHADER = "post/tonemap.comp"
#: Work-group edge in pixels.
LOCAL_SIZE = 8
#: Tonemap.curve values; "raw" is used for the lighting pass's debug views.
CURVES = ("aces", "linear")


def defines(settings: Tonemap, raw: bool = False) -> dict[str, DefineValue]:
    """The #defines tonemap.comp is compiled with (ValueError on an unknown curve)."""
    if settings.curve not in CURVES:
        raise ValueError(f"Tonemap.curve must be one of {', '.join(CURVES)}; got {settings.curve!r}")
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
        raw = frame.lighting.view != "lit"
        shader = self.shaders.compute(SHADER, defines(frame.tonemap, raw))
        t = self.targets
        t[lighting.HDR].use(0)
        set_uniform(shader, "u_hdr", 0)
        set_uniform(shader, "u_exposure", float(frame.tonemap.exposure))
        t[LDR].bind_to_image(0, read=False, write=True)
        width, height = t.size
        shader.run(math.ceil(width / LOCAL_SIZE), math.ceil(height / LOCAL_SIZE))
        self.ctx.memory_barrier()

    def release(self) -> None:
        pass
