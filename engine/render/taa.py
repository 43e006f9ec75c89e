"""Temporal anti-aliasing pass (compute): jittered frames resolved into one anti-aliased image.

Each frame samples its pixels at another sub-pixel offset, :func:`jitter_offset` (RenderSystem puts
it in ``FrameData.jitter``; the G-buffer, the sky and the transparent pass move their draws by it,
the shadow maps do not), and shaders/taa/resolve.comp blends the frame into the previous frames'
resolve, reprojected by the G-buffer's motion vectors (``gbuffer.MOTION``) and clipped to this
frame's neighbourhood (the shader cites Karis 2014, Salvi 2016, Pettineo/Jimenez 2016 for the
Catmull-Rom reprojection). The resolve is copied back into the lit HDR target (a framebuffer blit:
the resolve reads a neighbourhood of that target, so it cannot write it in place), so the history
pass (SSR's next-frame input), the debug views, exposure, tone mapping and the linear outputs
(.exr/.npy) all see the resolved image.

The jitter sequence: the first :data:`JITTER_SAMPLES` points of the Halton (2, 3) sequence
(indices 0..15), rotated by half a pixel on the torus (Cranley-Patterson rotation: ``frac(h +
1/2) - 1/2``) so that point 0, Halton's (0, 0), lands on the pixel's centre. The first frame after a
cut is therefore unjittered -- a single-frame render is the image without TAA, bit for bit -- and
the 16 points are a rotation of Halton's, as well spread (x takes every multiple of 1/16 in
[-1/2, 1/2)). 16 is the cycle: after it the sequence repeats.

Where it sits: after the transparent pass (the whole lit frame is resolved, glass included) and
before the history pass, so SSR reads last frame's *resolved* image -- stable, anti-aliased, with no
jitter to shimmer in reflections -- and the debug views drawn after the history pass are never
blended.

The blend weight of the new frame is ``max(1 - feedback, 1 / frames)`` (:func:`blend_weight`): a
running mean right after a cut, so a still is the exact average of its jittered samples once the
running mean has covered the cycle (the default feedback, 15/16, keeps it for 16 frames), then an
exponential blend. The history is dropped -- the next frame starts again from itself -- on a cut
(``FrameData.history`` false: the first frame, a camera cut or teleport, another camera, a resize),
when TAA was off the frame before, and while a raw debug view is shown (raw views are shown as
stored: neither jittered nor resolved).

Cost, at 1280x720 on llvmpipe (2 cores; docs/benchmarks.md): the resolve reads the history with the
5-tap Catmull-Rom (Jimenez 2016) instead of Pettineo's 9 taps, resolves 2x2 pixels an invocation
from their 4x4 neighbourhood (:data:`BLOCK`), and the copies are framebuffer blits (0.6 ms) instead
of a compute pass (12 ms): the pass went from 59 ms to 36 in one interleaved run.

How close 16 samples get to the exact coverage of an edge depends on the edge: the worst pixel
along a straight edge is off by the 16 points' discrepancy for that direction, from about 0.06 at
some angles to 0.19 at others for these points (tests/test_taa.py; a 16-point set cannot do much
better: half-plane discrepancy falls as n^-3/4).
"""

from __future__ import annotations

import moderngl

from engine.components.effects import TAA
from engine.render import gbuffer, lighting
from engine.render.frame import FrameData
from engine.render.passes import Pass, RenderContext, Target

#: Frames in the jitter cycle (the Halton points used).
JITTER_SAMPLES = 16
#: RGBA16F ping-pong pair: the resolve of the previous frame and this one's.
HISTORY = ("taa.history0", "taa.history1")
RESOLVE_SHADER = "taa/resolve.comp"
#: Pixels along each edge of the square block that one invocation of the resolve resolves.
BLOCK = 2
#: Motion (pixels per frame) under which the clipping box widens to the neighbourhood's min and
#: max (resolve.comp): one pixel, the size of the jitter's own movement.
STILL_PIXELS = 1.0


def halton(index: int, base: int) -> float:
    """The radical inverse of `index` >= 0 in `base` >= 2: the Halton sequence's coordinate, in [0, 1)."""
    result, f = 0.0, 1.0
    while index > 0:
        f /= base
        result += f * (index % base)
        index //= base
    return result


def jitter_offset(index: int) -> tuple[float, float]:
    """(x, y) pixels from the pixel's centre, in [-1/2, 1/2), of frame `index` since the cut (see
    the module docstring); (0, 0) for index 0 (and every JITTER_SAMPLES frames)."""
    i = index % JITTER_SAMPLES
    return ((halton(i, 2) + 0.5) % 1.0 - 0.5, (halton(i, 3) + 0.5) % 1.0 - 0.5)


def blend_weight(feedback: float, frames: int) -> float:
    """Weight of the new frame when `frames` frames are in the history (see the module docstring)."""
    return max(1.0 - float(feedback), 1.0 / (frames + 1))


class TAAPass(Pass):
    """Resolves the lit HDR target with the previous frames' (see the module docstring)."""

    name = "taa"
    settings = TAA
    reads = (lighting.HDR, gbuffer.MOTION, gbuffer.DEPTH)
    writes = (lighting.HDR, *(Target(name, 4, "f2") for name in HISTORY))

    def __init__(self, gpu: RenderContext) -> None:
        super().__init__(gpu)
        #: Frames in the history (0: none; the next frame starts it again).
        self.frames = 0
        #: Which of HISTORY holds the last resolve, and the targets' generation it was made at.
        self._current = 0
        self._generation = -1
        #: Framebuffers of HDR and HISTORY to copy from (of the targets' current generation).
        self._framebuffers: dict[str, moderngl.Framebuffer] = {}

    def skip(self, frame: FrameData) -> None:
        self.frames = 0

    def frames_wanted(self, frame: FrameData) -> int:
        """A whole jitter cycle after a change: a still is then the mean of its JITTER_SAMPLES
        samples (after a cut, the running mean's exact average; else the blend with what came
        before has had a cycle of still frames); 0 when the frame is not jittered or not resolved."""
        settings = self.settings_of(frame)
        return JITTER_SAMPLES if settings.jitter and not self.gpu.view.raw else 0

    def run(self, frame: FrameData) -> None:
        settings = self.settings_of(frame)
        t = self.targets
        if self.gpu.view.raw:
            self.frames = 0
            return
        if not frame.history or t.generation != self._generation:
            self.frames = 0
        if t.generation != self._generation:
            self._release_framebuffers()
        previous, following = HISTORY[self._current], HISTORY[1 - self._current]
        if self.frames == 0:  # this frame alone, untouched: kept as the history
            self.ctx.copy_framebuffer(self._framebuffer(following), self._framebuffer(lighting.HDR))
        else:
            t[previous].filter = (moderngl.LINEAR, moderngl.LINEAR)  # reprojected between texels
            width, height = t.size
            self.gpu.dispatch(
                self.shaders.compute(RESOLVE_SHADER, {"STILL_PIXELS": STILL_PIXELS}),
                ((width + BLOCK - 1) // BLOCK, (height + BLOCK - 1) // BLOCK),
                textures=[("u_current", t[lighting.HDR]), ("u_history", t[previous]), ("u_motion", t[gbuffer.MOTION]),
                          ("u_depth", t[gbuffer.DEPTH])],
                images=[(t[following], False, True, 0)],
                uniforms={"u_alpha": blend_weight(settings.feedback, self.frames),
                          "u_gamma": float(settings.variance_gamma)},
            )
            self.ctx.copy_framebuffer(self._framebuffer(lighting.HDR), self._framebuffer(following))
        self._current = 1 - self._current
        self._generation = t.generation
        self.frames += 1

    def _framebuffer(self, name: str) -> moderngl.Framebuffer:
        """A framebuffer of target `name` alone, to copy it to or from (glBlitFramebuffer between
        two RGBA16F targets of one size: a plain copy of the texels in the driver, 0.6 ms against
        12 ms for a compute pass at 1280x720 on llvmpipe; a copy into a texture would be
        glCopyTexImage2D, which moderngl calls with an unsized format: RGBA8, clamped)."""
        fbo = self._framebuffers.get(name)
        if fbo is None:
            fbo = self._framebuffers[name] = self.ctx.framebuffer(color_attachments=[self.targets[name]])
        return fbo

    def _release_framebuffers(self) -> None:
        for fbo in self._framebuffers.values():
            fbo.release()
        self._framebuffers = {}

    def release(self) -> None:
        self._release_framebuffers()
