"""Screen-space reflections pass (compute): G-buffer + last frame's lit HDR -> reflected radiance.

shaders/ssr/ssr.comp marches each pixel's reflected ray across the depth buffer with the
perspective-correct DDA of McGuire & Mara 2014 (pixel stride, max steps, max distance, thickness),
refines the crossing by bisection, jitters the start per pixel and frame, rejects back faces, and
reads the hit in the previous frame's lit image (engine/render/history.py) reprojected with the
previous view-projection — at a coarser mip for rougher surfaces (mode ``mip``), or averaged over
GGX visible-normal rays (mode ``stochastic``, the reference). It writes :data:`REFLECTION`:
rgb = reflected radiance, a = confidence (the product of the fades). The lighting pass uses it as
the split sum's specular radiance where it hit, blended by the confidence with the prefiltered
environment (shaders/lighting/lighting.comp, ``HAS_SSR``).

Beyond the paper, a strided step that crosses a silhouette (the depth buffer jumps by more than the
ray moved) or passes within one step's depth of the surface is marched again pixel by pixel, so a
stride does not step over an edge: this keeps the outline of a reflection within a pixel at stride
8, at the price of extra samples where a hit is near (docs/benchmarks.md, "SSR").

Without history (first frame, resize, camera cut: ``FrameData.previous_view_projection`` None, or
the history pass kept nothing) the buffer is 0 and the environment alone lights the specular term.
Settings: engine.components.effects.SSR; the pass runs when the camera has them.

:class:`SSRViewPass` shows the buffer for the ``ssr`` and ``ssr-confidence`` views, after the
history pass has kept the lit frame.
"""

from __future__ import annotations

import math

import moderngl
import numpy as np

from engine.components.effects import SSR
from engine.render import gbuffer, lighting
from engine.render.frame import FrameData
from engine.render.history import HistoryPass
from engine.render.shaders import DefineValue, ShaderLibrary
from engine.render.targets import Targets
from engine.render.uniforms import set_uniform

#: RGBA16F: rgb reflected radiance (linear), a confidence in [0, 1].
REFLECTION = lighting.SCREEN_REFLECTIONS
SHADER = "ssr/ssr.comp"
VIEW_SHADER = "ssr/view.comp"
#: Work-group edge in pixels.
LOCAL_SIZE = 8
#: SSR.mode values.
MODES = ("mip", "stochastic")
#: The Lighting.view values this module draws (the second has an alias with an underscore).
VIEWS = ("ssr", "ssr-confidence")
VIEW_ALIASES = {"ssr_confidence": "ssr-confidence"}


def _check(name: str, value: float, lo: float, hi: float) -> None:
    if not lo <= value <= hi:
        raise ValueError(f"SSR.{name} must be in [{lo}, {hi}]; got {value}")


def check(settings: SSR) -> None:
    """ValueError naming the first field of `settings` out of its range."""
    if settings.mode not in MODES:
        raise ValueError(f"SSR.mode must be one of {', '.join(MODES)}; got {settings.mode!r}")
    _check("stride", settings.stride, 1.0, 64.0)
    _check("max_steps", settings.max_steps, 1, 1024)
    _check("refine_steps", settings.refine_steps, 0, 16)
    _check("rays", settings.rays, 1, 1024)
    _check("jitter", settings.jitter, 0.0, 1.0)
    _check("fade_steps", settings.fade_steps, 0.0, 1.0)
    _check("fade_edge", settings.fade_edge, 0.0, 0.5)
    _check("fade_facing", settings.fade_facing, 0.0, 1.0)
    _check("max_roughness", settings.max_roughness, 0.0, 1.0)
    _check("fade_roughness", settings.fade_roughness, 0.0, settings.max_roughness)
    if not 0.0 < settings.max_distance <= 1e6:
        raise ValueError(f"SSR.max_distance must be in (0, 1e6] metres; got {settings.max_distance}")
    if not 0.0 < settings.thickness <= 100.0:
        raise ValueError(f"SSR.thickness must be in (0, 100] metres; got {settings.thickness}")


def defines(settings: SSR) -> dict[str, DefineValue]:
    """The #defines ssr.comp is compiled with (ValueError on a bad value)."""
    check(settings)
    out: dict[str, DefineValue] = {"LOCAL_SIZE": LOCAL_SIZE}
    out.update({f"MODE_{name.upper()}": i for i, name in enumerate(MODES)})
    out["MODE"] = f"MODE_{settings.mode.upper()}"
    out["MAX_STEPS"] = int(settings.max_steps)
    out["REFINE_STEPS"] = int(settings.refine_steps)
    out["RAYS"] = int(settings.rays)
    return out


def to_pixel(projection: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """(4, 4) view -> clip whose x / w, y / w are pixel coordinates of an image of `size` (GL rows)."""
    width, height = size
    scale = np.array(
        [[width / 2, 0, 0, width / 2], [0, height / 2, 0, height / 2], [0, 0, 1, 0], [0, 0, 0, 1]], dtype=float
    )
    return scale @ projection


class SSRPass:
    """Writes :data:`REFLECTION` from the G-buffer and `history` (last frame's lit image)."""

    def __init__(self, ctx: moderngl.Context, shaders: ShaderLibrary, targets: Targets, history: HistoryPass) -> None:
        self.ctx = ctx
        self.shaders = shaders
        self.targets = targets
        self.history = history
        targets.declare(REFLECTION, 4, "f2")
        #: Frames traced so far (drives the jitter's per-frame pattern).
        self.frame_index = 0

    def run(self, frame: FrameData) -> None:
        settings = frame.ssr
        if settings is None:
            return
        shader = self.shaders.compute(SHADER, defines(settings))
        t = self.targets
        has_history = self.history.valid and frame.previous_view_projection is not None
        units = [
            ("u_depth", t[gbuffer.DEPTH]),
            ("u_normal_metallic", t[gbuffer.NORMAL_METALLIC]),
            ("u_albedo_roughness", t[gbuffer.ALBEDO_ROUGHNESS]),
            ("u_history", self.history.texture),
        ]
        for unit, (name, texture) in enumerate(units):
            texture.use(unit)
            set_uniform(shader, name, unit)
        t[REFLECTION].bind_to_image(0, read=False, write=True)
        projection = np.asarray(frame.projection, dtype=float)
        view = np.asarray(frame.view, dtype=float)
        previous = frame.previous_view_projection if frame.previous_view_projection is not None else np.eye(4)
        set_uniform(shader, "u_has_history", has_history)
        set_uniform(shader, "u_inverse_projection", np.linalg.inv(projection))
        set_uniform(shader, "u_to_pixel", to_pixel(projection, t.size))
        set_uniform(shader, "u_view_rotation", view[:3, :3].copy())
        set_uniform(shader, "u_view_to_previous_clip", np.asarray(previous, dtype=float) @ np.linalg.inv(view))
        set_uniform(shader, "u_depth_params", (float(projection[2, 2]), float(projection[2, 3])))
        set_uniform(shader, "u_near", float(frame.near))
        set_uniform(shader, "u_frame", self.frame_index)
        set_uniform(shader, "u_stride", float(settings.stride))
        set_uniform(shader, "u_max_distance", float(settings.max_distance))
        set_uniform(shader, "u_thickness", float(settings.thickness))
        set_uniform(shader, "u_jitter", float(settings.jitter))
        set_uniform(shader, "u_fade_steps", float(settings.fade_steps))
        set_uniform(shader, "u_fade_edge", float(settings.fade_edge))
        set_uniform(shader, "u_fade_facing", float(settings.fade_facing))
        set_uniform(shader, "u_max_roughness", float(settings.max_roughness))
        set_uniform(shader, "u_fade_roughness", float(settings.fade_roughness))
        set_uniform(shader, "u_history_lods", float(self.history.levels - 1))
        width, height = t.size
        shader.run(math.ceil(width / LOCAL_SIZE), math.ceil(height / LOCAL_SIZE))
        self.ctx.memory_barrier()
        self.frame_index += 1

    def release(self) -> None:
        pass


class SSRViewPass:
    """For the ``ssr`` and ``ssr-confidence`` views: the SSR buffer into the HDR target."""

    def __init__(self, ctx: moderngl.Context, shaders: ShaderLibrary, targets: Targets) -> None:
        self.ctx = ctx
        self.shaders = shaders
        self.targets = targets

    def run(self, frame: FrameData) -> None:
        view = VIEW_ALIASES.get(frame.lighting.view, frame.lighting.view)
        if view not in VIEWS:
            return
        has_ssr = frame.ssr is not None
        shader = self.shaders.compute(
            VIEW_SHADER,
            {
                "LOCAL_SIZE": LOCAL_SIZE,
                "VIEW_SSR": 0,
                "VIEW_SSR_CONFIDENCE": 1,
                "VIEW": "VIEW_SSR" if view == "ssr" else "VIEW_SSR_CONFIDENCE",
                "HAS_SSR": has_ssr,
            },
        )
        t = self.targets
        if has_ssr:
            t[REFLECTION].use(0)
            set_uniform(shader, "u_reflection", 0)
        t[lighting.HDR].bind_to_image(0, read=False, write=True)
        width, height = t.size
        shader.run(math.ceil(width / LOCAL_SIZE), math.ceil(height / LOCAL_SIZE))
        self.ctx.memory_barrier()

    def release(self) -> None:
        pass
