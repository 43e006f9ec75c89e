"""History pass (compute): the lit HDR frame kept, with a mip chain, as next frame's SSR input.

Runs after the lighting and sky passes and before tone mapping, so the history is linear radiance
with everything lit (SSAO included) and no exposure. shaders/ssr/history.comp copies the HDR target
into level 0 of an RGBA16F texture this pass owns, writing 0 for any texel that is not finite (so a
NaN or Inf of one frame never reaches the next one, nor the mips), then GL builds the mips (box
filter, glGenerateMipmap): the SSR pass reads a coarser level for glossier reflections (the seed's
roughness-to-mip lookup).

Each frame it keeps one, the pass publishes :data:`HISTORY` (:class:`History`), which the SSR pass
reads the next frame. It keeps one only while SSR is on, and only for the views that shade the
whole frame (views declared with ``history``: ``all`` and the SSR debug views): a debug view of the
G-buffer is no image to reflect. Whether the camera moved is the FrameData's business:
``FrameData.history`` is false after a camera cut or a resize, and the SSR pass then ignores
the history.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import moderngl

from engine.components.effects import SSR
from engine.render import lighting
from engine.render.frame import FrameData
from engine.render.passes import Pass, RenderContext

SHADER = "ssr/history.comp"
#: Published when this frame's lit image was kept (:class:`History`), for the next frame's SSR.
HISTORY = "history"


def mip_levels(size: tuple[int, int]) -> int:
    """Number of mip levels of a full chain for `size` (width, height): 1 + floor(log2(max edge))."""
    return 1 + int(math.floor(math.log2(max(size))))


@dataclass(frozen=True, slots=True)
class History:
    """A kept lit frame: RGBA16F `texture` with `levels` mips, written at `size` (width, height)."""

    texture: moderngl.Texture
    levels: int
    size: tuple[int, int]


class HistoryPass(Pass):
    """Keeps the lit HDR frame (with mips) for the next frame (see the module docstring)."""

    name = "history"
    settings = SSR
    reads = (lighting.HDR,)
    writes = (HISTORY,)
    own_bytes_per_pixel = 8 * 4 / 3  # RGBA16F with its mip chain

    def __init__(self, gpu: RenderContext) -> None:
        super().__init__(gpu)
        self._texture: moderngl.Texture | None = None

    @property
    def texture(self) -> moderngl.Texture:
        """The RGBA16F history with mips, at the targets' size (GL orientation)."""
        size = self.targets.size
        if self._texture is None or self._texture.size != size:
            if self._texture is not None:
                self._texture.release()
            tex = self.ctx.texture(size, 4, dtype="f2")
            tex.build_mipmaps()  # allocates the chain (undefined contents until written)
            tex.filter = (moderngl.LINEAR_MIPMAP_LINEAR, moderngl.LINEAR)
            tex.repeat_x = False
            tex.repeat_y = False
            self._texture = tex
        return self._texture

    def run(self, frame: FrameData) -> None:
        if not self.gpu.view.history:
            return
        texture = self.texture
        size = self.targets.size
        self.gpu.dispatch(
            self.shaders.compute(SHADER), size,
            textures=[("u_hdr", self.targets[lighting.HDR])], images=[(texture, False, True, 0)],
        )
        texture.build_mipmaps()
        self.publish(HISTORY, History(texture, mip_levels(size), size))

    def release(self) -> None:
        if self._texture is not None:
            self._texture.release()
        self._texture = None
