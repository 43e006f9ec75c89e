"""Bloom pass (compute): the light of the lit HDR frame spread around, as a lens and the eye do.

Jimenez 2014's chain ("Next Generation Post Processing in Call of Duty: Advanced Warfare", SIGGRAPH
course), in shaders/bloom/:

1. ``downsample.comp``, ``Bloom.levels`` times: the frame, then each level, into the next level of
   a mipmapped RGBA16F chain at half the frame's size, with the 13-tap filter; the first step weighs
   its five boxes by Karis's average of their exposed luminance (so a firefly does not flicker; the
   exposure is read from the exposure pass's buffer, engine/render/exposure.py) and, with a
   ``threshold``, keeps only the light above it;
2. ``upsample.comp``, coarsest first: each level becomes ``mix(itself, tent(the coarser level),
   radius)``, a 3 x 3 tent; every step is a convex blend, so the result is a weighted mean of blurs;
   it stops at level 1;
3. ``composite.comp`` (full size): the last step, ``bloom = mix(level 0, level 1, radius)`` with one
   bilinear tap each (cheaper on llvmpipe than a tent at half size), mixed into the HDR frame as
   ``mix(hdr, bloom, intensity)``: light moves, none is added (the frame's total is kept, within the
   edge clamping's and Karis's share: under 1 % for a small bright ball, tests/test_bloom.py). With a
   threshold the bloom is added instead.

It runs after the exposure pass (which meters the frame before it: the mix keeps the mean, and the
Karis weights need the exposure) and before the debug views and the tone mapping; the history for
SSR is kept before it, so reflections do not bloom twice. Linear outputs (.exr, .npy: the HDR frame
before exposure) include the bloom: it is part of the image. Raw debug views are not bloomed. It owns
the ``bloom`` view: the chain's result alone, exposed and tone-mapped as the frame would be.
"""

from __future__ import annotations

import math

import moderngl

from engine.components.effects import Bloom, Tonemap
from engine.render import lighting, tonemap
from engine.render.frame import FrameData
from engine.render.passes import Input, Pass, RenderContext, View
from engine.render.shaders import DefineValue

DOWNSAMPLE_SHADER = "bloom/downsample.comp"
UPSAMPLE_SHADER = "bloom/upsample.comp"
COMPOSITE_SHADER = "bloom/composite.comp"


def chain_size(size: tuple[int, int]) -> tuple[int, int]:
    """(width, height) of the chain's first level for an output of `size`: half, at least 1 x 1."""
    return max(1, size[0] // 2), max(1, size[1] // 2)


#: Smallest edge of the chain's coarsest level, pixels: below it the clamp to the image's edge
#: weighs the border texels of a level more than the others, and light is lost or gained (a
#: bright ball in a 96 x 64 frame lost 16 % in a 3 x 2 level).
MIN_EDGE = 8


def chain_levels(settings: Bloom, size: tuple[int, int]) -> int:
    """Levels of the chain for an output of `size`: ``settings.levels``, fewer where the coarsest
    level's smaller edge would be under :data:`MIN_EDGE` pixels (always at least one level)."""
    smaller = min(chain_size(size))
    fit = int(math.floor(math.log2(smaller / MIN_EDGE))) + 1 if smaller >= MIN_EDGE else 1
    return max(1, min(int(settings.levels), fit))


class BloomPass(Pass):
    """Spreads the lit frame's light (see the module docstring)."""

    name = "bloom"
    settings = Bloom
    reads = (lighting.HDR, Input(tonemap.EXPOSURE, optional=True, define="EXPOSURE_BUFFER"))
    writes = (lighting.HDR,)
    views = (
        View("bloom", sky=True, history=True, doc="the bloom chain's result alone (the blurred frame it mixes in)"),
    )
    own_bytes_per_pixel = 8 / 4 * 4 / 3  # RGBA16F at half size, with its mips

    def __init__(self, gpu: RenderContext) -> None:
        super().__init__(gpu)
        self._chain: moderngl.Texture | None = None
        self._levels = 0
        self._linear: moderngl.Sampler | None = None
        #: Whether the chain holds this frame's bloom (the view shows it).
        self._ready = False

    def _texture(self, levels: int) -> moderngl.Texture:
        size = chain_size(self.targets.size)
        if self._chain is None or self._chain.size != size or self._levels != levels:
            if self._chain is not None:
                self._chain.release()
            chain = self.ctx.texture(size, 4, dtype="f2")
            chain.build_mipmaps(0, levels - 1)  # allocates the levels (contents written below)
            chain.filter = (moderngl.LINEAR_MIPMAP_NEAREST, moderngl.LINEAR)
            chain.repeat_x = False
            chain.repeat_y = False
            self._chain, self._levels = chain, levels
        return self._chain

    def _sampler(self) -> moderngl.Sampler:
        if self._linear is None:
            self._linear = self.ctx.sampler(
                filter=(moderngl.LINEAR, moderngl.LINEAR), repeat_x=False, repeat_y=False
            )
        return self._linear

    def _exposure(self, frame: FrameData) -> dict[str, float]:
        """The exposure uniform where no exposure buffer was published (else nothing: bound)."""
        state = self.input(tonemap.EXPOSURE)
        if state is not None:
            state.bind_to_storage_buffer(0)
            return {}
        settings = frame.get(Tonemap)
        assert settings is not None
        return {"u_exposure": tonemap.exposure_scale(settings, frame.camera)}

    def run(self, frame: FrameData) -> None:
        self._ready = False
        if self.gpu.view.raw:
            return
        settings: Bloom = self.settings_of(frame)
        size = self.targets.size
        levels = chain_levels(settings, size)
        chain = self._texture(levels)
        hdr = self.targets[lighting.HDR]
        inputs = self.input_defines()
        threshold = float(settings.threshold)
        # 1. Down: the frame (bilinear through a sampler object), then each level from the one above.
        first = self.shaders.compute(DOWNSAMPLE_SHADER, {"FIRST": True, **inputs})
        sampler = self._sampler()
        sampler.use(0)
        self.gpu.dispatch(
            first, chain_size(size), textures=[("u_source", hdr)], images=[(chain, False, True, 0)],
            uniforms={"u_level": 0, "u_threshold": threshold, **self._exposure(frame)},
        )
        sampler.clear(0)
        down = self.shaders.compute(DOWNSAMPLE_SHADER, {"FIRST": False, "EXPOSURE_BUFFER": False})
        for level in range(1, levels):
            self.gpu.dispatch(
                down, _level_size(chain, level), textures=[("u_source", chain)],
                images=[(chain, False, True, level)], uniforms={"u_level": level - 1},
            )
        # 2. Up: coarsest first, each level blended with the tent of the one below it, down to level
        # 1 (the step to level 0 is in the composite, at full size).
        up = self.shaders.compute(UPSAMPLE_SHADER)
        for level in range(levels - 2, 0, -1):
            self.gpu.dispatch(
                up, _level_size(chain, level), textures=[("u_chain", chain)], images=[(chain, True, True, level)],
                uniforms={"u_level": level, "u_radius": float(settings.radius)},
            )
        self._ready = True
        # 3. The mix into the frame.
        self._composite(frame, hdr, view=False)

    def _composite(self, frame: FrameData, out: moderngl.Texture, view: bool) -> None:
        settings: Bloom = self.settings_of(frame) or Bloom()
        defines: dict[str, DefineValue] = {
            "ADDITIVE": float(settings.threshold) > 0.0, "VIEW": view, "COARSER": self._levels > 1,
        }
        assert self._chain is not None
        self.gpu.dispatch(
            self.shaders.compute(COMPOSITE_SHADER, defines), out.size, textures=[("u_chain", self._chain)],
            images=[(out, True, True, 0)],
            uniforms={"u_intensity": float(settings.intensity), "u_radius": float(settings.radius)},
        )

    def skip(self, frame: FrameData) -> None:
        self._ready = False

    def show(self, frame: FrameData, view: str, out: moderngl.Texture) -> None:
        if view != "bloom":
            return
        if not self._ready:  # bloom off: nothing blooms
            out.write(bytes(out.width * out.height * 8))
            return
        self._composite(frame, out, view=True)

    def release(self) -> None:
        if self._chain is not None:
            self._chain.release()
        if self._linear is not None:
            self._linear.release()
        self._chain = self._linear = None


def _level_size(texture: moderngl.Texture, level: int) -> tuple[int, int]:
    """(width, height) of mip `level` of `texture` (GL's rule: halved and floored, at least 1)."""
    return max(1, texture.width >> level), max(1, texture.height >> level)
