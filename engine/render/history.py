"""History pass (compute): the lit HDR frame kept, with a mip chain, as next frame's SSR input.

Runs after the lighting and sky passes and before tone mapping, so the history is linear radiance
with everything lit (SSAO included) and no exposure. shaders/ssr/history.comp copies the HDR target
into level 0 of an RGBA16F texture this pass owns, writing 0 for any texel that is not finite (so a
NaN or Inf of one frame never reaches the next one, nor the mips), then GL builds the mips (box
filter, glGenerateMipmap): the SSR pass reads a coarser level for glossier reflections (the seed's
roughness-to-mip lookup).

The history is *valid* for the next frame when it was written at the current size. It is kept only
while the camera has SSR settings, and only for the views that shade the whole frame (``all`` and
the SSR debug views): a debug view of the G-buffer is no image to reflect. Whether the camera moved
is the FrameData's business: ``previous_view_projection`` is None after a camera cut or a resize,
and the SSR pass then ignores the history.
"""

from __future__ import annotations

import math

import moderngl

from engine.render import lighting
from engine.render.frame import FrameData
from engine.render.shaders import ShaderLibrary
from engine.render.targets import Targets
from engine.render.uniforms import set_uniform

SHADER = "ssr/history.comp"
#: Work-group edge in pixels.
LOCAL_SIZE = 8
#: The Lighting.view values whose HDR frame is kept as history.
HISTORY_VIEWS = frozenset({"all", "lit", "ssr", "ssr-confidence", "ssr_confidence"})


def mip_levels(size: tuple[int, int]) -> int:
    """Number of mip levels of a full chain for `size` (width, height): 1 + floor(log2(max edge))."""
    return 1 + int(math.floor(math.log2(max(size))))


class HistoryPass:
    """Keeps the lit HDR frame (with mips) for the next frame; :attr:`valid` says if it holds one."""

    def __init__(self, ctx: moderngl.Context, shaders: ShaderLibrary, targets: Targets) -> None:
        self.ctx = ctx
        self.shaders = shaders
        self.targets = targets
        self._texture: moderngl.Texture | None = None
        #: Whether :attr:`texture` holds a lit frame at the targets' current size.
        self._written_size: tuple[int, int] | None = None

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
            self._written_size = None
        return self._texture

    @property
    def levels(self) -> int:
        """Mip levels of the history."""
        return mip_levels(self.targets.size)

    @property
    def valid(self) -> bool:
        """Whether the history holds a lit frame at the current size."""
        return self._written_size is not None and self._written_size == self.targets.size

    def invalidate(self) -> None:
        """Forget the kept frame (the next SSR frame falls back to the environment)."""
        self._written_size = None

    def run(self, frame: FrameData) -> None:
        if frame.ssr is None or frame.lighting.view not in HISTORY_VIEWS:
            self.invalidate()
            return
        texture = self.texture
        shader = self.shaders.compute(SHADER, {"LOCAL_SIZE": LOCAL_SIZE})
        self.targets[lighting.HDR].use(0)
        set_uniform(shader, "u_hdr", 0)
        texture.bind_to_image(0, read=False, write=True, level=0)
        width, height = self.targets.size
        shader.run(math.ceil(width / LOCAL_SIZE), math.ceil(height / LOCAL_SIZE))
        self.ctx.memory_barrier()
        texture.build_mipmaps()
        self._written_size = self.targets.size

    def release(self) -> None:
        if self._texture is not None:
            self._texture.release()
        self._texture = None
        self._written_size = None
