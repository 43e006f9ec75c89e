"""Tone mapping pass (compute): HDR radiance * exposure -> filmic curve -> sRGB OETF -> RGBA8.

Exposure is a linear factor on radiance, ``2^Tonemap.exposure`` times the exposure of the mode.
It is read from the GPU, from the storage buffer published in the slot :data:`EXPOSURE` by the
exposure pass (engine/render/exposure.py; ``exposure_mode = "auto"`` meters the frame there), or,
in a pipeline without that pass, from a uniform of :func:`exposure_scale` (``auto`` then counts as
``camera``). :func:`exposure_scale`: with ``exposure_mode = "camera"``, USD's linear exposure
scale of the Camera's exposure attributes, ``responsivity * 2^exposure * time * (iso / 100) /
fStop^2`` (UsdGeomCamera::ComputeLinearExposureScale), i.e. ``2^(exposure - EV100)`` with
EV100 = log2(N^2 / t) - log2(S / 100) (the exposure value at ISO 100; Lagarde & de Rousiers
2014, "Moving Frostbite to PBR", section 5.1) -- 1 for USD's default camera; with ``"manual"``,
``2^-Tonemap.ev100``. (Frostbite's
saturation-based exposure divides by a further 1.2; we keep USD's, so that a USD camera means the
same here as in other USD renderers.)

The curve is Narkowicz's fit of the ACES filmic curve, AgX (Sobotka; Wrensch's fit), or a clamp
(``Tonemap.curve = "linear"``): shaders/post/tonemap.comp cites them. When the frame shows a raw
view (a View declared ``raw``), values are passed through unchanged (clamped to [0, 1], no
exposure, curve or sRGB encoding), so the 8-bit output reads back as round(value * 255).
"""

from __future__ import annotations

from engine.components.effects import Tonemap
from engine.components.render import Camera
from engine.render import lighting
from engine.render.frame import FrameData
from engine.render.passes import Input, Pass, Target
from engine.render.shaders import DefineValue
from engine.settings import defines as settings_defines
from engine.settings import field

LDR = "tonemap.ldr"
#: The exposure slot this pass reads: the exposure pass publishes its state buffer there.
EXPOSURE = "tonemap.exposure"
SHADER = "post/tonemap.comp"


def exposure_scale(settings: Tonemap, camera: Camera) -> float:
    """The linear factor on radiance before the curve (see the module docstring)."""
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
    """The #defines tonemap.comp is compiled with: the curve's family, plus CURVE_RAW for raw views."""
    out = settings_defines(settings)
    curves = field(Tonemap, "curve").spec.choices
    assert isinstance(curves, tuple)
    out["CURVE_RAW"] = len(curves)  # after the curves' own numbers
    if raw:
        out["CURVE"] = "CURVE_RAW"
    return out


class TonemapPass(Pass):
    """Writes the 8-bit sRGB output target from the HDR target."""

    name = "tonemap"
    settings = Tonemap
    reads = (lighting.HDR, Input(EXPOSURE, optional=True, define="EXPOSURE_BUFFER"))
    writes = (Target(LDR, 4, "f1"),)

    def run(self, frame: FrameData) -> None:
        settings = self.settings_of(frame)
        raw = self.gpu.view.raw
        shader = self.shaders.compute(SHADER, {**defines(settings, raw), **self.input_defines()})
        t = self.targets
        state = self.input(EXPOSURE)
        if state is not None:
            state.bind_to_storage_buffer(0)
        self.gpu.dispatch(
            shader, t.size, textures=[("u_hdr", t[lighting.HDR])], images=[(t[LDR], False, True, 0)],
            uniforms={} if state is not None or raw else {"u_exposure": exposure_scale(settings, frame.camera)},
        )
