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

With ``tracer = "hiz"`` a min-depth pyramid of the depth buffer (shaders/ssr/hiz.comp, after Uludag
2014) is built first and the march skips 2^level pixels at once where the ray is in front of every
surface under them, testing single pixels only near one: the stride-1 DDA's hits in fewer
iterations (tests/test_ssr.py).

Without history (first frame, resize, camera cut: ``FrameData.previous_view_projection`` None, or
the history pass kept nothing) the buffer is 0 and the environment alone lights the specular term.
Settings: engine.components.effects.SSR; the pass runs when the camera has them.

With ``temporal`` in the stochastic mode, the trace writes :data:`RAW` and shaders/ssr/temporal.comp
blends it into an accumulation of the previous frames (reprojected by this pixel's surface point,
then clipped to the 3x3 neighbourhood's mean +- ``temporal_clip`` standard deviations: Salvi 2016,
after Karis 2014) with weight ``temporal_alpha``, writing :data:`REFLECTION`. The accumulation is
dropped whenever the history is (first frame, resize, camera cut) and when a frame is not
accumulated (SSR off, another mode, ``temporal`` off).

:class:`SSRViewPass` shows the buffer for the ``ssr`` and ``ssr-confidence`` views, after the
history pass has kept the lit frame.
"""

from __future__ import annotations

import math

import moderngl
import numpy as np

from engine.components.effects import SSR
from engine.render import gbuffer, lighting
from engine.render.checks import in_range, one_of
from engine.render.frame import FrameData
from engine.render.history import HistoryPass
from engine.render.history import mip_levels as history_levels
from engine.render.shaders import DefineValue, ShaderLibrary
from engine.render.targets import Targets
from engine.render.uniforms import set_uniform

#: RGBA16F: rgb reflected radiance (linear), a confidence in [0, 1].
REFLECTION = lighting.SCREEN_REFLECTIONS
#: RGBA16F: this frame's trace before temporal accumulation (stochastic mode with SSR.temporal).
RAW = "ssr.raw"
#: RGBA16F ping-pong pair: the accumulated reflection, premultiplied (rgb * a, a).
ACCUMULATED = ("ssr.accumulated0", "ssr.accumulated1")
SHADER = "ssr/ssr.comp"
TEMPORAL_SHADER = "ssr/temporal.comp"
VIEW_SHADER = "ssr/view.comp"
#: Work-group edge in pixels.
LOCAL_SIZE = 8
#: SSR.mode values.
MODES = ("mip", "stochastic")
#: SSR.tracer values.
TRACERS = ("dda", "hiz")
HIZ_SHADER = "ssr/hiz.comp"
#: The Lighting.view values this module draws (the second has an alias with an underscore).
VIEWS = ("ssr", "ssr-confidence")
VIEW_ALIASES = {"ssr_confidence": "ssr-confidence"}


def check(settings: SSR) -> None:
    """ValueError naming the first field of `settings` out of its range."""
    one_of(settings, "mode", MODES)
    one_of(settings, "tracer", TRACERS)
    in_range(settings, "stride", 1.0, 64.0)
    in_range(settings, "max_steps", 1, 1024)
    in_range(settings, "refine_steps", 0, 16)
    in_range(settings, "rays", 1, 1024)
    in_range(settings, "jitter", 0.0, 1.0)
    in_range(settings, "fade_steps", 0.0, 1.0)
    in_range(settings, "fade_edge", 0.0, 0.5)
    in_range(settings, "fade_facing", 0.0, 1.0)
    in_range(settings, "max_roughness", 0.0, 1.0)
    in_range(settings, "fade_roughness", 0.0, settings.max_roughness)
    if not 0.0 < settings.temporal_alpha <= 1.0:
        raise ValueError(f"SSR.temporal_alpha must be in (0, 1]; got {settings.temporal_alpha}")
    if not 0.0 < settings.temporal_clip <= 100.0:
        raise ValueError(f"SSR.temporal_clip must be in (0, 100] standard deviations; got {settings.temporal_clip}")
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
    out.update({f"TRACER_{name.upper()}": i for i, name in enumerate(TRACERS)})
    out["TRACER"] = f"TRACER_{settings.tracer.upper()}"
    out["MAX_STEPS"] = int(settings.max_steps)
    out["REFINE_STEPS"] = int(settings.refine_steps)
    out["RAYS"] = int(settings.rays)
    return out


def temporal(settings: SSR) -> bool:
    """Whether `settings` accumulate the reflection over frames (stochastic mode with temporal)."""
    return settings.mode == "stochastic" and bool(settings.temporal)


def blend_weight(alpha: float, frames: int) -> float:
    """Weight of the new frame when `frames` frames are accumulated: a running mean (1 / (frames +
    1)) until that falls below `alpha`, then the exponential blend's `alpha`."""
    return max(alpha, 1.0 / (frames + 1))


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
        targets.declare(RAW, 4, "f2")
        for name in ACCUMULATED:
            targets.declare(name, 4, "f2")
        #: Frames traced so far (drives the jitter's per-frame pattern).
        self.frame_index = 0
        #: Frames in the accumulation (0: none; it is then rebuilt from this frame).
        self.accumulated_frames = 0
        #: Which of ACCUMULATED holds the accumulation, and the targets' generation it was made at.
        self._current = 0
        self._generation = -1
        #: The min-depth pyramid of the hiz tracer (R32F with mips), made at first use and resize.
        self._hiz: moderngl.Texture | None = None

    def run(self, frame: FrameData) -> None:
        settings = frame.ssr
        if settings is None:
            self.accumulated_frames = 0
            return
        accumulate = temporal(settings)
        shader = self.shaders.compute(SHADER, defines(settings))
        t = self.targets
        has_history = self.history.valid and frame.previous_view_projection is not None
        units = [
            ("u_depth", t[gbuffer.DEPTH]),
            ("u_normal_metallic", t[gbuffer.NORMAL_METALLIC]),
            ("u_albedo_roughness", t[gbuffer.ALBEDO_ROUGHNESS]),
            ("u_history", self.history.texture),
        ]
        if settings.tracer == "hiz":
            units.append(("u_hiz", self._build_hiz()))
            set_uniform(shader, "u_hiz_levels", history_levels(t.size))
        for unit, (name, texture) in enumerate(units):
            texture.use(unit)
            set_uniform(shader, name, unit)
        t[RAW if accumulate else REFLECTION].bind_to_image(0, read=False, write=True)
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
        if accumulate:
            self._accumulate(frame, settings, has_history)
        else:
            self.accumulated_frames = 0

    def _build_hiz(self) -> moderngl.Texture:
        """The min-depth pyramid of this frame's depth buffer (hiz.comp), every level."""
        size = self.targets.size
        if self._hiz is None or self._hiz.size != size:
            if self._hiz is not None:
                self._hiz.release()
            self._hiz = self.ctx.texture(size, 1, dtype="f4")
            self._hiz.build_mipmaps()  # allocates the chain; hiz.comp writes every level
            self._hiz.filter = (moderngl.NEAREST_MIPMAP_NEAREST, moderngl.NEAREST)
        hiz = self._hiz
        for level in range(history_levels(size)):
            shader = self.shaders.compute(HIZ_SHADER, {"LOCAL_SIZE": LOCAL_SIZE, "FROM_DEPTH": int(level == 0)})
            if level == 0:
                self.targets[gbuffer.DEPTH].use(0)
                set_uniform(shader, "u_depth", 0)
            else:
                hiz.bind_to_image(1, read=True, write=False, level=level - 1)
            hiz.bind_to_image(0, read=False, write=True, level=level)
            width, height = max(1, size[0] >> level), max(1, size[1] >> level)
            shader.run(math.ceil(width / LOCAL_SIZE), math.ceil(height / LOCAL_SIZE))
            self.ctx.memory_barrier()
        return hiz

    def _accumulate(self, frame: FrameData, settings: SSR, has_history: bool) -> None:
        """Blend :data:`RAW` into the accumulation; write :data:`REFLECTION` (temporal.comp)."""
        t = self.targets
        if not has_history or t.generation != self._generation:
            self.accumulated_frames = 0
        shader = self.shaders.compute(TEMPORAL_SHADER, {"LOCAL_SIZE": LOCAL_SIZE})
        previous, following = t[ACCUMULATED[self._current]], t[ACCUMULATED[1 - self._current]]
        previous.filter = (moderngl.LINEAR, moderngl.LINEAR)  # reprojected between texels
        for unit, (name, texture) in enumerate(
            [("u_current", t[RAW]), ("u_accumulated", previous), ("u_depth", t[gbuffer.DEPTH])]
        ):
            texture.use(unit)
            set_uniform(shader, name, unit)
        t[REFLECTION].bind_to_image(0, read=False, write=True)
        following.bind_to_image(1, read=False, write=True)
        view = np.asarray(frame.view, dtype=float)
        last = frame.previous_view_projection if frame.previous_view_projection is not None else np.eye(4)
        set_uniform(shader, "u_has_accumulated", self.accumulated_frames > 0)
        set_uniform(shader, "u_inverse_projection", np.linalg.inv(np.asarray(frame.projection, dtype=float)))
        set_uniform(shader, "u_view_to_previous_clip", np.asarray(last, dtype=float) @ np.linalg.inv(view))
        set_uniform(shader, "u_alpha", blend_weight(settings.temporal_alpha, self.accumulated_frames))
        set_uniform(shader, "u_clip", float(settings.temporal_clip))
        width, height = t.size
        shader.run(math.ceil(width / LOCAL_SIZE), math.ceil(height / LOCAL_SIZE))
        self.ctx.memory_barrier()
        self._current = 1 - self._current
        self._generation = t.generation
        # A frame without history traced nothing (all 0): the accumulation starts at the next one.
        self.accumulated_frames = self.accumulated_frames + 1 if has_history else 0

    def release(self) -> None:
        if self._hiz is not None:
            self._hiz.release()
        self._hiz = None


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
