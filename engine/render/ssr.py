"""Screen-space reflections pass (compute): G-buffer + last frame's lit HDR -> reflected radiance.

shaders/ssr/ssr.comp marches each pixel's reflected ray across the depth buffer with the
perspective-correct DDA of McGuire & Mara 2014 (pixel stride, max steps, max distance, thickness),
refines the crossing by bisection, jitters the start per pixel and frame, rejects back faces, and
reads the hit in the previous frame's lit image (engine/render/history.py) where its surface was,
by the hit pixel's motion vector (gbuffer.MOTION: camera and object motion) — at a coarser mip
for rougher surfaces (mode ``mip``), or averaged over GGX visible-normal rays (mode
``stochastic``, the reference). It writes :data:`REFLECTION`, the lighting pass's reflection
slot: rgb = reflected radiance, a = confidence (the product of the fades). The lighting pass
uses it as the split sum's specular radiance where it hit, blended by the confidence with the
prefiltered environment (shaders/lighting/lighting.comp, ``HAS_SSR``).

Beyond the paper, a strided step that crosses a silhouette (the depth buffer jumps by more than the
ray moved) or passes within one step's depth of the surface is marched again pixel by pixel, so a
stride does not step over an edge: this keeps the outline of a reflection within a pixel at stride
8, at the price of extra samples where a hit is near (docs/benchmarks.md, "SSR").

With ``tracer = "hiz"`` (the default) a min-depth pyramid of the depth buffer (shaders/ssr/hiz.comp,
after Uludag 2014) is built first, and the DDA also tries to skip 2^k of its steps at once: where
the ray over them is in front of the nearest depth the pyramid holds under them, none of them could
find a crossing, so the hits are the DDA's in fewer iterations across open space
(tests/test_ssr.py). The tracer it replaces climbed the pyramid from single pixels, and on a ray
leaving a surface at a grazing angle the pyramid's cells always held the surface below the ray:
it fell back to one pixel every other iteration and lost to the strided DDA (issue 19).

A glossy surface's ray is marched with a longer stride, ``glossy_stride`` times at
``max_roughness`` (linearly from 1 at roughness 0), in proportionally fewer iterations: its
reflection reads a wide cone of the history, and the refinement keeps the hits.

With ``half_res`` (the default) the trace casts one ray per 2 x 2 block of pixels, from its
bottom-left pixel, into a texture of this pass with the traced pixels' view normal and depth
beside it; shaders/ssr/upsample.comp then resolves every pixel from its four nearest rays, weighted
by how well their surfaces agree with its own (Stachowiak 2015's resolve, with joint bilateral
weights).

With ``reuse`` (the default, with ``half_res``) a frame traces one pixel of every 2 x 2 block of
that half-resolution grid, the four in turn, after shaders/ssr/reuse.comp filled the grid from the
previous frame's where each surface was (by the motion vectors; the same surface by depth, seen
from a direction that turned by less than :data:`REUSE_MAX_TURN`, widened with roughness, since a
reflection moves with the eye); the rest is marked unknown, and the resolve leaves it out. A still
view so has every ray traced again every four frames; while the camera turns faster than that
allows, a mirror's reflection is resolved from the quarter traced this frame.

Without history (first frame, resize, camera cut: ``FrameData.history`` false, or
the history pass kept nothing last frame) the buffer is 0 and the environment alone lights the
specular term. Settings: engine.components.effects.SSR; the pass runs while SSR is on.

With ``temporal`` in the stochastic mode, the trace writes :data:`RAW` and shaders/ssr/temporal.comp
blends it into an accumulation of the previous frames (read where the pixel was last frame, by its
motion vector, then clipped to the 3x3 neighbourhood's mean +- ``temporal_clip`` standard deviations: Salvi 2016,
after Karis 2014) with weight ``temporal_alpha``, writing :data:`REFLECTION`. The accumulation is
dropped whenever the history is (first frame, resize, camera cut) and when a frame is not
accumulated (SSR off, another mode, ``temporal`` off).

The pass owns the ``ssr`` and ``ssr-confidence`` views (shaders/ssr/view.comp): the buffer drawn over
the lit frame after the history pass kept it.
"""

from __future__ import annotations

import math

import moderngl
import numpy as np

from engine.components.effects import SSR
from engine.render import gbuffer, lighting
from engine.render.frame import FrameData
from engine.render.history import HISTORY
from engine.render.history import mip_levels as history_levels
from engine.render.passes import Input, Pass, RenderContext, Target, View
from engine.settings import defines as settings_defines

#: RGBA16F: rgb reflected radiance (linear), a confidence in [0, 1]: the lighting pass's slot.
REFLECTION = lighting.SCREEN_REFLECTIONS
#: RGBA16F: this frame's trace before temporal accumulation (stochastic mode with SSR.temporal).
RAW = "ssr.raw"
#: RGBA16F ping-pong pair: the accumulated reflection, premultiplied (rgb * a, a).
ACCUMULATED = ("ssr.accumulated0", "ssr.accumulated1")
SHADER = "ssr/ssr.comp"
TEMPORAL_SHADER = "ssr/temporal.comp"
VIEW_SHADER = "ssr/view.comp"
HIZ_SHADER = "ssr/hiz.comp"
UPSAMPLE_SHADER = "ssr/upsample.comp"
REUSE_SHADER = "ssr/reuse.comp"
#: Which pixel of each 2 x 2 block of the half-resolution grid is traced, frame after frame (SSR.reuse).
REUSE_PHASES = ((0, 0), (1, 1), (1, 0), (0, 1))
#: How far (radians) the direction from a surface to the eye may turn between frames for its last
#: reflection to be reused at roughness 0 (reuse.comp widens it with roughness): 0.25 degrees.
REUSE_MAX_TURN = math.radians(0.25)


def previous_eye(view_projection: np.ndarray) -> np.ndarray:
    """(3,) world position of the eye of a perspective world-to-clip matrix: the point whose clip
    x, y and w are all 0."""
    rows = view_projection[[0, 1, 3]]
    return np.linalg.solve(rows[:, :3], -rows[:, 3])
#: Plane distance (fraction of the view depth) at which a traced neighbour weighs e^-1 in the
#: half-resolution resolve: SSAO's blur_depth default, which keeps AO from leaking across edges.
UPSAMPLE_DEPTH_TOLERANCE = 0.05


def trace_size(settings: SSR, size: tuple[int, int]) -> tuple[int, int]:
    """(width, height) of the trace for an output of `size`: a ray per pixel, or per 2 x 2 block."""
    if not settings.half_res:
        return size
    return max(1, (size[0] + 1) // 2), max(1, (size[1] + 1) // 2)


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


class SSRPass(Pass):
    """Writes :data:`REFLECTION` from the G-buffer and last frame's kept lit image."""

    name = "ssr"
    settings = SSR
    reads = (
        gbuffer.DEPTH,
        gbuffer.NORMAL_METALLIC,
        gbuffer.ALBEDO_ROUGHNESS,
        gbuffer.MOTION,
        Input(HISTORY, optional=True, previous=True),
    )
    writes = (Target(REFLECTION, 4, "f2"), Target(RAW, 4, "f2"), *(Target(name, 4, "f2") for name in ACCUMULATED))
    own_bytes_per_pixel = 4 * 4 / 3 + 4 * 8 / 4  # the hiz tracer's R32F pyramid; the half-res grids
    views = (
        View("ssr", sky=True, history=True, doc="reflected radiance times confidence, shaded (black without SSR)"),
        View("ssr-confidence", raw=True, sky=True, history=True, aliases=("ssr_confidence",),
             doc="the reflections' confidence in [0, 1]"),
    )

    def __init__(self, gpu: RenderContext) -> None:
        super().__init__(gpu)
        #: Frames traced since the last cut (drives the jitter's per-frame pattern).
        self.frame_index = 0
        #: Frames in the accumulation (0: none; it is then rebuilt from this frame).
        self.accumulated_frames = 0
        #: Which of ACCUMULATED holds the accumulation, and the targets' generation it was made at.
        self._current = 0
        self._generation = -1
        #: The min-depth pyramid of the hiz tracer (R32F with mips), made at first use and resize.
        self._hiz: moderngl.Texture | None = None
        #: The half-resolution trace and its pixels' geometry (RGBA16F), two of each (this frame's
        #: and the previous one's, for SSR.reuse), made at first use and resize.
        self._half: tuple[moderngl.Texture, ...] = ()
        self._half_current = 0
        self._half_generation = -1
        #: Whether the previous frame's half-resolution trace holds a trace to reuse.
        self._half_valid = False
        #: Frames traced with reuse since its grid was last traced whole (the phase).
        self.reuse_frames = 0

    def frames_wanted(self, frame: FrameData) -> int:
        """After a change: the stochastic accumulation's running mean of 1 / temporal_alpha frames,
        or, with reuse, the four frames in which every ray of the half-resolution grid is traced
        again (one more for the lit history that the first of them reads)."""
        settings = self.settings_of(frame)
        wanted = 0
        if temporal(settings) and settings.temporal_alpha > 0:
            wanted = math.ceil(1.0 / settings.temporal_alpha) + 1
        if settings.half_res and settings.reuse:
            wanted = max(wanted, len(REUSE_PHASES) + 1)
        return wanted

    def skip(self, frame: FrameData) -> None:
        self.accumulated_frames = 0
        self._half_valid = False

    def run(self, frame: FrameData) -> None:
        settings = self.settings_of(frame)
        accumulate = temporal(settings)
        shader = self.shaders.compute(SHADER, settings_defines(settings))
        if not frame.history:
            self.frame_index = 0  # a cut restarts the jitter's sequence: the frame is what a fresh start draws
        t = self.targets
        history = self.input(HISTORY)
        has_history = history is not None and history.size == t.size and frame.history
        textures: list[tuple[str, moderngl.Texture]] = [
            ("u_depth", t[gbuffer.DEPTH]),
            ("u_normal_metallic", t[gbuffer.NORMAL_METALLIC]),
            ("u_albedo_roughness", t[gbuffer.ALBEDO_ROUGHNESS]),
            ("u_motion", t[gbuffer.MOTION]),
            # Without history nothing is read from it (u_has_history): any texture fills the unit.
            ("u_history", history.texture if has_history else t[gbuffer.DEPTH]),
        ]
        uniforms: dict[str, object] = {}
        if settings.tracer == "hiz":
            textures.append(("u_hiz", self._build_hiz()))
            uniforms["u_hiz_levels"] = history_levels(t.size)
        projection = np.asarray(frame.projection, dtype=float)
        view = np.asarray(frame.view, dtype=float)
        uniforms.update({
            "u_has_history": has_history,
            "u_inverse_projection": np.linalg.inv(projection),
            "u_to_pixel": to_pixel(projection, t.size),
            "u_view_rotation": view[:3, :3].copy(),
            "u_depth_params": (float(projection[2, 2]), float(projection[2, 3])),
            "u_near": float(frame.near),
            "u_frame": self.frame_index,
            "u_stride": float(settings.stride),
            "u_glossy_stride": float(settings.glossy_stride),
            "u_max_distance": float(settings.max_distance),
            "u_thickness": float(settings.thickness),
            "u_jitter": float(settings.jitter),
            "u_fade_steps": float(settings.fade_steps),
            "u_fade_edge": float(settings.fade_edge),
            "u_fade_facing": float(settings.fade_facing),
            "u_max_roughness": float(settings.max_roughness),
            "u_fade_roughness": float(settings.fade_roughness),
            "u_history_lods": float((history.levels if has_history else history_levels(t.size)) - 1),
        })
        output = t[RAW if accumulate else REFLECTION]
        grid = trace_size(settings, t.size)
        scale = 2 if settings.half_res else 1
        uniforms.update({"u_scale": scale, "u_offset": (0, 0)})
        images = [(output, False, True, 0)]
        uniforms.update({"u_store_scale": 1, "u_store_offset": (0, 0)})
        launch = grid
        if settings.half_res:
            traced, geometry, previous, previous_geometry = self._half_textures(grid)
            images = [(traced, False, True, 0), (geometry, False, True, 0)]
            if settings.reuse and has_history and self._half_valid:
                self._reuse(frame, (previous, previous_geometry), (traced, geometry))
                phase = REUSE_PHASES[self.reuse_frames % len(REUSE_PHASES)]
                uniforms.update({"u_store_scale": 2, "u_store_offset": phase})
                launch = ((grid[0] + 1 - phase[0]) // 2, (grid[1] + 1 - phase[1]) // 2)
                self.reuse_frames += 1
            else:
                self.reuse_frames = 0
            self._half_valid = has_history
        else:
            self._half_valid = False  # the grids are not kept up to date at full resolution
        self.gpu.dispatch(shader, launch, textures=textures, images=images, uniforms=uniforms)
        if settings.half_res:
            self.gpu.dispatch(
                self.shaders.compute(UPSAMPLE_SHADER), t.size,
                textures=[
                    ("u_source", traced),
                    ("u_geometry", geometry),
                    ("u_depth", t[gbuffer.DEPTH]),
                    ("u_normal_metallic", t[gbuffer.NORMAL_METALLIC]),
                    ("u_albedo_roughness", t[gbuffer.ALBEDO_ROUGHNESS]),
                ],
                images=[(output, False, True, 0)],
                uniforms={
                    "u_inverse_projection": uniforms["u_inverse_projection"],
                    "u_view_rotation": uniforms["u_view_rotation"],
                    "u_depth_params": uniforms["u_depth_params"],
                    "u_scale": scale,
                    "u_offset": (0, 0),
                    "u_depth_tolerance": UPSAMPLE_DEPTH_TOLERANCE,
                    "u_max_roughness": float(settings.max_roughness),
                },
            )
        self.frame_index += 1
        if settings.half_res:
            self._half_current = 1 - self._half_current  # this frame's grid is the next one's previous
        if accumulate:
            self._accumulate(frame, settings, has_history)
        else:
            self.accumulated_frames = 0

    def _half_textures(
        self, size: tuple[int, int]
    ) -> tuple[moderngl.Texture, moderngl.Texture, moderngl.Texture, moderngl.Texture]:
        """This frame's half-resolution trace and geometry, then the previous frame's (all RGBA16F),
        (re)made at `size`."""
        if not self._half or self._half[0].size != size or self._half_generation != self.targets.generation:
            for texture in self._half:
                texture.release()
            self._half = tuple(self.ctx.texture(size, 4, dtype="f2") for _ in range(4))
            for texture in self._half:
                texture.filter = (moderngl.NEAREST, moderngl.NEAREST)
            self._half_valid = False
            self._half_generation = self.targets.generation
        c = 2 * self._half_current
        p = 2 * (1 - self._half_current)
        return self._half[c], self._half[c + 1], self._half[p], self._half[p + 1]

    def _reuse(self, frame: FrameData, previous: tuple[moderngl.Texture, moderngl.Texture],
               current: tuple[moderngl.Texture, moderngl.Texture]) -> None:
        """Fill this frame's half-resolution grid from the previous one where its surfaces were
        (reuse.comp); the trace then overwrites the pixels it traces this frame."""
        t = self.targets
        view = np.asarray(frame.view, dtype=float)
        assert frame.previous_view_projection is not None
        previous_vp = np.asarray(frame.previous_view_projection, dtype=float)
        self.gpu.dispatch(
            self.shaders.compute(REUSE_SHADER), current[0].size,
            textures=[
                ("u_previous", previous[0]),
                ("u_previous_geometry", previous[1]),
                ("u_depth", t[gbuffer.DEPTH]),
                ("u_normal_metallic", t[gbuffer.NORMAL_METALLIC]),
                ("u_albedo_roughness", t[gbuffer.ALBEDO_ROUGHNESS]),
                ("u_motion", t[gbuffer.MOTION]),
            ],
            images=[(current[0], False, True, 0), (current[1], False, True, 0)],
            uniforms={
                "u_inverse_projection": np.linalg.inv(np.asarray(frame.projection, dtype=float)),
                "u_view_rotation": view[:3, :3].copy(),
                "u_view_to_previous_clip": np.asarray(frame.previous_view_projection, dtype=float)
                @ np.linalg.inv(view),
                "u_depth_tolerance": UPSAMPLE_DEPTH_TOLERANCE,
                "u_previous_eye": tuple(float(v) for v in (view @ np.append(previous_eye(previous_vp), 1.0))[:3]),
                "u_max_turn": REUSE_MAX_TURN,
            },
        )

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
            shader = self.shaders.compute(HIZ_SHADER, {"FROM_DEPTH": int(level == 0)})
            edge = (max(1, size[0] >> level), max(1, size[1] >> level))
            if level == 0:
                self.gpu.dispatch(shader, edge, textures=[("u_depth", self.targets[gbuffer.DEPTH])],
                                  images=[(hiz, False, True, 0)])
            else:
                self.gpu.dispatch(shader, edge, images=[(hiz, False, True, level), (hiz, True, False, level - 1)])
        return hiz

    def _accumulate(self, frame: FrameData, settings: SSR, has_history: bool) -> None:
        """Blend :data:`RAW` into the accumulation; write :data:`REFLECTION` (temporal.comp)."""
        t = self.targets
        if not has_history or t.generation != self._generation:
            self.accumulated_frames = 0
        previous, following = t[ACCUMULATED[self._current]], t[ACCUMULATED[1 - self._current]]
        previous.filter = (moderngl.LINEAR, moderngl.LINEAR)  # reprojected between texels
        self.gpu.dispatch(
            self.shaders.compute(TEMPORAL_SHADER), t.size,
            textures=[("u_current", t[RAW]), ("u_accumulated", previous), ("u_depth", t[gbuffer.DEPTH]),
                      ("u_motion", t[gbuffer.MOTION])],
            images=[(t[REFLECTION], False, True, 0), (following, False, True, 0)],
            uniforms={
                "u_has_accumulated": self.accumulated_frames > 0,
                "u_alpha": blend_weight(settings.temporal_alpha, self.accumulated_frames),
                "u_clip": float(settings.temporal_clip),
            },
        )
        self._current = 1 - self._current
        self._generation = t.generation
        # A frame without history traced nothing (all 0): the accumulation starts at the next one.
        self.accumulated_frames = self.accumulated_frames + 1 if has_history else 0

    def show(self, frame: FrameData, view: str, out: moderngl.Texture) -> None:
        ran = REFLECTION in self.gpu.published  # SSR off this frame: black
        defines = {"VIEW_SSR": 0, "VIEW_SSR_CONFIDENCE": 1, "HAS_SSR": ran,
                   "VIEW": "VIEW_SSR" if view == "ssr" else "VIEW_SSR_CONFIDENCE"}
        textures = [("u_reflection", self.targets[REFLECTION])] if ran else []
        self.gpu.dispatch(self.shaders.compute(VIEW_SHADER, defines), self.targets.size, textures=textures,
                          images=[(out, False, True, 0)])

    def release(self) -> None:
        for texture in (self._hiz, *self._half):
            if texture is not None:
                texture.release()
        self._hiz = None
        self._half = ()
