"""Screen-space ambient occlusion pass (compute): depth + normals -> occlusion of the ambient light.

Writes :data:`AO`, the lighting pass's ambient-occlusion slot (``lighting.AMBIENT_OCCLUSION``), an
R16F target at the output size holding the cosine-weighted visibility within ``SSAO.radius`` metres
in [0, 1] (1 = open; 1 on the sky), which the lighting pass multiplies into the ambient terms
(diffuse irradiance, and specular through specular occlusion; the direct light never) -- or, as
this pass publishes it with ``AO_FINAL`` when ``SSAO.apply = "final"``, into the whole lit colour,
the seed's way, for comparison. Stages, each a compute shader in shaders/ssao/:

1. ``prepare.comp``: view-space normal and view distance at the AO resolution (full, or half with
   ``SSAO.half_res``: the bottom-left pixel of each 2 x 2 block);
2. ``hemisphere.comp`` (the seed's method: points in the normal's hemisphere counted behind the depth
   buffer) or ``gtao.comp`` (Jimenez et al. 2016, horizon search with the analytic cosine-weighted
   inner integral; XeGTAO);
3. ``blur.comp`` twice (horizontal, vertical): a depth- and normal-aware separable blur
   (``SSAO.blur``);
4. ``upsample.comp`` at half resolution: depth- and normal-aware bilinear upsampling.

Both estimators are rotated per pixel by interleaved gradient noise whose offset changes with each
frame this pass runs since the last camera cut (Jimenez 2014). With SSAO off the pass does not run
and the lighting pass is compiled without the input. Intermediate textures are the pass's own, at
the AO resolution, rebuilt when the output is resized or ``half_res`` changes. The pass owns the ``ao`` debug view
(shaders/ssao/view.comp): the linear occlusion of the ambient light, material times screen-space.
The CPU reference these are measured against is tests/raytrace_ao.py.
"""

from __future__ import annotations

import math

import moderngl
import numpy as np

from engine.components.effects import SSAO
from engine.render import gbuffer, lighting
from engine.render.frame import FrameData
from engine.render.passes import Pass, RenderContext, Target, View
from engine.render.shaders import DefineValue
from engine.settings import defines as settings_defines

#: The target this pass writes: the lighting pass's ambient-occlusion slot.
AO = lighting.AMBIENT_OCCLUSION
VIEW_SHADER = "ssao/view.comp"


def scale(settings: SSAO) -> int:
    """Output pixels per AO pixel along each axis."""
    return 2 if settings.half_res else 1


def ao_size(settings: SSAO, size: tuple[int, int]) -> tuple[int, int]:
    """(width, height) of the AO buffer for output `size`."""
    s = scale(settings)
    return max(1, math.ceil(size[0] / s)), max(1, math.ceil(size[1] / s))


def defines(settings: SSAO) -> dict[str, DefineValue]:
    """The #defines shared by every shader of the pass."""
    return {**settings_defines(settings), "SCALE": scale(settings)}


class SSAOPass(Pass):
    """Fills the :data:`AO` target from the G-buffer of this frame (see the module docstring)."""

    name = "ssao"
    settings = SSAO
    reads = (gbuffer.DEPTH, gbuffer.NORMAL_METALLIC, gbuffer.EMISSIVE)
    writes = (Target(AO, 1, "f2"),)
    own_bytes_per_pixel = 16 + 2 + 2  # geometry RGBA32F and two R16F images, at full size at most
    views = (View("ao", raw=True, doc="linear occlusion of the ambient light: material times screen-space"),)

    def __init__(self, gpu: RenderContext) -> None:
        super().__init__(gpu)
        #: Frames this pass has run: the noise offset.
        self.frame = 0
        self._key: tuple[int, tuple[int, int]] | None = None
        self._textures: dict[str, moderngl.Texture] = {}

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
        settings = self.settings_of(frame)
        if not frame.history:
            self.frame = 0  # a cut restarts the noise's sequence: the frame is what a fresh start draws
        d = defines(settings)
        full = self.targets.size
        size = ao_size(settings, full)
        own = self._own(size)
        t = self.targets
        p = frame.projection
        # Uniforms by what uses them: every stage (shaders/ssao/common.glsl), the view-space
        # reconstruction (prepare, upsample), the estimators, the edge-aware filters (blur, upsample).
        common = {"u_full_size": (float(full[0]), float(full[1])), "u_proj_scale": (float(p[0, 0]), float(p[1, 1]))}
        view: dict[str, object] = {
            "u_depth_params": (float(p[2, 2]), float(p[2, 3])),
            "u_view_rotation": np.ascontiguousarray(frame.view[:3, :3], dtype=float),
        }
        estimate: dict[str, object] = {
            "u_radius": float(settings.radius), "u_intensity": float(settings.intensity), "u_frame": self.frame
        }
        if settings.mode == "gtao":
            estimate.update({"u_thickness": float(settings.thickness), "u_falloff": float(settings.falloff)})
        else:
            estimate["u_bias"] = float(settings.bias)
        edges: dict[str, object] = {"u_depth_tolerance": float(settings.blur_depth)}
        final = t[AO]

        def stage(shader: str, size: tuple[int, int], inputs: list[tuple[str, moderngl.Texture]],
                  output: moderngl.Texture, uniforms: dict[str, object]) -> None:
            self.gpu.dispatch(self.shaders.compute(shader, d), size, textures=inputs,
                              images=[(output, False, True, 0)], uniforms={**common, **uniforms})

        # 1. geometry at the AO resolution
        stage("ssao/prepare.comp", size,
              [("u_depth", t[gbuffer.DEPTH]), ("u_normal_metallic", t[gbuffer.NORMAL_METALLIC])], own["geometry"],
              view)
        # The chain of AO images: estimator -> blur x -> blur y -> (upsample); the last writes `final`.
        half = settings.half_res
        stages = 1 + (2 if settings.blur else 0)
        outputs = [own["a"], own["b"], own["a"]][:stages]
        if not half:
            outputs[-1] = final
        shader = "ssao/gtao.comp" if settings.mode == "gtao" else "ssao/hemisphere.comp"
        geometry = [("u_geometry", own["geometry"])]
        stage(shader, size, geometry, outputs[0], estimate)
        if settings.blur:
            for axis, source, target in (((1, 0), outputs[0], outputs[1]), ((0, 1), outputs[1], outputs[2])):
                stage("ssao/blur.comp", size, [*geometry, ("u_source", source)], target, {**edges, "u_axis": axis})
        if half:
            stage(
                "ssao/upsample.comp", full,
                [
                    *geometry,
                    ("u_source", outputs[-1]),
                    ("u_depth", t[gbuffer.DEPTH]),
                    ("u_normal_metallic", t[gbuffer.NORMAL_METALLIC]),
                ],
                final,
                {**view, **edges},
            )
        self.frame += 1
        self.publish(AO, AO_FINAL=settings.apply == "final")

    def show(self, frame: FrameData, view: str, out: moderngl.Texture) -> None:
        t = self.targets
        textures = [("u_depth", t[gbuffer.DEPTH]), ("u_emissive", t[gbuffer.EMISSIVE])]
        ran = AO in self.gpu.published  # off this frame: the material's occlusion alone
        if ran:
            textures.append(("u_ao", t[AO]))
        shader = self.shaders.compute(VIEW_SHADER, {"HAS_AO": ran})
        self.gpu.dispatch(shader, t.size, textures=textures, images=[(out, False, True, 0)])

    def read(self) -> np.ndarray:
        """(H, W) float32 AO of the last frame at the output size, row 0 at the top."""
        texture = self.targets[AO]
        width, height = texture.size
        data = np.frombuffer(texture.read(alignment=1), dtype=np.float16).reshape(height, width)
        return data[::-1].astype(np.float32)

    def release(self) -> None:
        self._release_own()
