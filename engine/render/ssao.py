"""Screen-space ambient occlusion pass (compute): depth + normals -> occlusion of the ambient light.

Writes :data:`AO` (= ``lighting.AMBIENT_OCCLUSION``), an R16F target at the output size holding the
cosine-weighted visibility within ``SSAO.radius`` metres in [0, 1] (1 = open; 1 on the sky), which
the lighting pass multiplies into the ambient terms (diffuse irradiance, and specular through
specular occlusion; the direct light never) -- or into the whole lit colour with ``SSAO.apply =
"final"``, the seed's way, for comparison. Stages, each a compute shader in shaders/ssao/:

1. ``prepare.comp``: view-space normal and view distance at the AO resolution (full, or half with
   ``SSAO.half_res``: the bottom-left pixel of each 2 x 2 block);
2. ``hemisphere.comp`` (the seed's method: points in the normal's hemisphere counted behind the depth
   buffer) or ``gtao.comp`` (Jimenez et al. 2016, horizon search with the analytic cosine-weighted
   inner integral; XeGTAO);
3. ``blur.comp`` twice (horizontal, vertical): a depth- and normal-aware separable blur
   (``SSAO.blur``);
4. ``upsample.comp`` at half resolution: depth- and normal-aware bilinear upsampling.

Both estimators are rotated per pixel by interleaved gradient noise whose offset changes with each
frame this pass runs (Jimenez 2014). Without an SSAO component on the camera the target is cleared
to 1 (once per target generation: the lighting pass reads whatever the target holds). Intermediate
textures are the pass's own, at the AO resolution, rebuilt when the output is resized or
``half_res`` changes. The CPU reference these are measured
against is engine/render/raytrace_ao.py.
"""

from __future__ import annotations

import math

import moderngl
import numpy as np

from engine.components.effects import SSAO
from engine.render import gbuffer, lighting
from engine.render.checks import in_range, one_of
from engine.render.frame import FrameData
from engine.render.shaders import DefineValue, ShaderLibrary
from engine.render.targets import Targets
from engine.render.uniforms import set_uniform

#: The AO target the lighting pass reads.
AO = lighting.AMBIENT_OCCLUSION
#: SSAO.mode values.
MODES = ("gtao", "hemisphere")
#: SSAO.apply values.
APPLY = ("ambient", "final")
#: Work-group edge in pixels (8 x 8 = 64 invocations, as the lighting pass).
LOCAL_SIZE = 8
SAMPLES_RANGE = (1, 4096)
SLICES_RANGE = (1, 16)
STEPS_RANGE = (1, 64)
BLUR_RADIUS_RANGE = (1, 16)
INTENSITY_RANGE = (0.0, 8.0)


def check(settings: SSAO) -> None:
    """ValueError naming the field when a setting is out of its range."""
    one_of(settings, "mode", MODES)
    one_of(settings, "apply", APPLY)
    in_range(settings, "samples", *SAMPLES_RANGE)
    in_range(settings, "slices", *SLICES_RANGE)
    in_range(settings, "steps", *STEPS_RANGE)
    in_range(settings, "blur_radius", *BLUR_RADIUS_RANGE)
    in_range(settings, "intensity", *INTENSITY_RANGE)
    in_range(settings, "falloff", 0.0, 1.0)
    in_range(settings, "thickness", 0.0, 1.0)
    if not 0.0 < settings.radius <= 100.0:
        raise ValueError(f"SSAO.radius must be in (0, 100] metres; got {settings.radius}")
    if not 0.0 <= settings.bias < settings.radius:
        raise ValueError(f"SSAO.bias must be in [0, radius); got {settings.bias}")
    if not 0.0 < settings.blur_depth <= 1.0:
        raise ValueError(f"SSAO.blur_depth must be in (0, 1]; got {settings.blur_depth}")


def scale(settings: SSAO) -> int:
    """Output pixels per AO pixel along each axis."""
    return 2 if settings.half_res else 1


def ao_size(settings: SSAO, size: tuple[int, int]) -> tuple[int, int]:
    """(width, height) of the AO buffer for output `size`."""
    s = scale(settings)
    return max(1, math.ceil(size[0] / s)), max(1, math.ceil(size[1] / s))


def defines(settings: SSAO) -> dict[str, DefineValue]:
    """The #defines shared by every shader of the pass (ValueError on a bad setting)."""
    check(settings)
    return {
        "LOCAL_SIZE": LOCAL_SIZE,
        "SCALE": scale(settings),
        "SAMPLES": int(settings.samples),
        "SLICES": int(settings.slices),
        "STEPS": int(settings.steps),
        "BLUR_RADIUS": int(settings.blur_radius),
    }


class SSAOPass:
    """Fills the :data:`AO` target from the G-buffer of this frame (see the module docstring)."""

    def __init__(self, ctx: moderngl.Context, shaders: ShaderLibrary, targets: Targets) -> None:
        self.ctx = ctx
        self.shaders = shaders
        self.targets = targets
        targets.declare(AO, 1, "f2")
        #: Frames this pass has run: the noise offset.
        self.frame = 0
        self._key: tuple[int, tuple[int, int]] | None = None
        self._textures: dict[str, moderngl.Texture] = {}
        self._cleared_generation = -1

    def _own(self, size: tuple[int, int]) -> dict[str, moderngl.Texture]:
        key = (self.targets.generation, size)
        if key != self._key:
            self._release_own()
            self._textures = {
                "geometry": self.ctx.texture(size, 4, dtype="f4"),
                "a": self.ctx.texture(size, 1, dtype="f2"),
                "b": self.ctx.texture(size, 1, dtype="f2"),
            }
            for texture in self._textures.values():
                texture.filter = (moderngl.NEAREST, moderngl.NEAREST)
                texture.repeat_x = False
                texture.repeat_y = False
            self._key = key
        return self._textures

    def _release_own(self) -> None:
        for texture in self._textures.values():
            texture.release()
        self._textures = {}
        self._key = None

    def run(self, frame: FrameData) -> None:
        settings = frame.ssao
        if settings is None:
            # Off: the target holds 1 (cleared once per generation of the targets).
            if self._cleared_generation != self.targets.generation:
                fbo = self.ctx.framebuffer(color_attachments=[self.targets[AO]])
                fbo.clear(1.0, 1.0, 1.0, 1.0)
                fbo.release()
                self._cleared_generation = self.targets.generation
            return
        self._cleared_generation = -1
        d = defines(settings)
        full = self.targets.size
        size = ao_size(settings, full)
        own = self._own(size)
        t = self.targets
        p = frame.projection
        common = {
            "u_full_size": (float(full[0]), float(full[1])),
            "u_proj_scale": (float(p[0, 0]), float(p[1, 1])),
            "u_depth_params": (float(p[2, 2]), float(p[2, 3])),
            "u_view_rotation": np.ascontiguousarray(frame.view[:3, :3], dtype=float),
            "u_radius": float(settings.radius),
            "u_bias": float(settings.bias),
            "u_thickness": float(settings.thickness),
            "u_falloff": float(settings.falloff),
            "u_intensity": float(settings.intensity),
            "u_frame": self.frame,
            "u_depth_tolerance": float(settings.blur_depth),
        }
        final = t[AO]

        # 1. geometry at the AO resolution
        self._dispatch(
            "ssao/prepare.comp", d, common, size,
            [("u_depth", t[gbuffer.DEPTH]), ("u_normal_metallic", t[gbuffer.NORMAL_METALLIC])],
            own["geometry"],
        )
        # The chain of AO images: estimator -> blur x -> blur y -> (upsample); the last writes `final`.
        half = settings.half_res
        stages = 1 + (2 if settings.blur else 0)
        outputs = [own["a"], own["b"], own["a"]][:stages]
        if not half:
            outputs[-1] = final
        shader = "ssao/gtao.comp" if settings.mode == "gtao" else "ssao/hemisphere.comp"
        geometry = [("u_geometry", own["geometry"])]
        self._dispatch(shader, d, common, size, geometry, outputs[0])
        if settings.blur:
            for axis, source, target in (((1, 0), outputs[0], outputs[1]), ((0, 1), outputs[1], outputs[2])):
                self._dispatch(
                    "ssao/blur.comp", d, {**common, "u_axis": axis}, size,
                    [*geometry, ("u_source", source)], target,
                )
        if half:
            self._dispatch(
                "ssao/upsample.comp", d, common, full,
                [
                    *geometry,
                    ("u_source", outputs[-1]),
                    ("u_depth", t[gbuffer.DEPTH]),
                    ("u_normal_metallic", t[gbuffer.NORMAL_METALLIC]),
                ],
                final,
            )
        self.frame += 1

    def _dispatch(
        self,
        name: str,
        defines_: dict[str, DefineValue],
        uniforms: dict[str, object],
        size: tuple[int, int],
        inputs: list[tuple[str, moderngl.Texture]],
        output: moderngl.Texture,
    ) -> None:
        shader = self.shaders.compute(name, defines_)
        for unit, (uniform, texture) in enumerate(inputs):
            texture.use(unit)
            set_uniform(shader, uniform, unit)
        for uniform, value in uniforms.items():
            set_uniform(shader, uniform, value)
        output.bind_to_image(0, read=False, write=True)
        shader.run(math.ceil(size[0] / LOCAL_SIZE), math.ceil(size[1] / LOCAL_SIZE))
        self.ctx.memory_barrier()

    def read(self) -> np.ndarray:
        """(H, W) float32 AO of the last frame at the output size, row 0 at the top."""
        texture = self.targets[AO]
        width, height = texture.size
        data = np.frombuffer(texture.read(alignment=1), dtype=np.float16).reshape(height, width)
        return data[::-1].astype(np.float32)

    def release(self) -> None:
        self._release_own()
