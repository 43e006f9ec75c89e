"""Renderer: the deferred pipeline behind RenderSystem — targets, caches and the ordered pass list.

The pass list below is the whole pipeline (STYLE.md 4): each pass is one module of engine/render/
with one shader folder, declares the targets it writes when built and reads earlier passes' targets
by name (the lighting and sky passes also read what the IBL and shadow passes keep). Adding a pass
is one line here. In order: G-buffer (raster), shadows (raster, cascaded maps), IBL (compute, only
when the environment or its settings change), SSAO (compute), SSR (compute, reads last frame's
history), lighting (compute), sky (raster, depth-tested background), history (compute: the lit HDR
kept with mips for next frame's SSR), the SSR debug views, tonemap (compute). After the passes, GPU
meshes, instance buffers and textures whose source left the World are released.

Readback helpers return images with row 0 at the TOP (numpy/PIL order); GL's row 0 is the bottom.

Profiling: with ``Renderer.profile = True`` each pass runs inside a GL timer query and
:attr:`Renderer.timings` holds its GPU time in milliseconds (reading a query waits for the GPU, so
leave it off outside measurements). On llvmpipe, rasterisation is deferred until something needs
its result, so a raster pass's work can land in the query of the compute pass that reads it:
tools/bench_render.py also times each pass's wall time with ctx.finish() around it.
"""

from __future__ import annotations

from typing import Protocol

import moderngl
import numpy as np

from engine.render import gbuffer, lighting, tonemap
from engine.render.frame import FrameData
from engine.render.gbuffer import GBufferPass
from engine.render.history import HistoryPass
from engine.render.ibl import IBLPass
from engine.render.lighting import LightingPass
from engine.render.meshes import InstanceCache, MeshCache
from engine.render.shaders import ShaderLibrary
from engine.render.shadows import ShadowPass
from engine.render.sky import SkyPass
from engine.render.ssao import SSAOPass
from engine.render.ssr import SSRPass, SSRViewPass
from engine.render.targets import Targets
from engine.render.textures import TextureCache
from engine.render.tonemap import TonemapPass


class Pass(Protocol):
    """One step of the frame: reads and writes named targets (or resources it owns)."""

    def run(self, frame: FrameData) -> None: ...

    def release(self) -> None: ...


class Renderer:
    """Draws FrameData into offscreen targets of `size` (width, height) pixels on `ctx`.

    `shaders` may be shared between renderers (programs compile once); by default each renderer
    makes its own library over the shipped shaders folder.
    """

    def __init__(
        self,
        ctx: moderngl.Context,
        size: tuple[int, int] = (640, 480),
        shaders: ShaderLibrary | None = None,
    ) -> None:
        self.ctx = ctx
        self._owns_shaders = shaders is None
        self.shaders = shaders if shaders is not None else ShaderLibrary(ctx)
        self.targets = Targets(ctx, size)
        self.meshes = MeshCache(ctx)
        self.instances = InstanceCache(ctx, self.meshes)
        self.textures = TextureCache(ctx)
        self.shadows = ShadowPass(ctx, self.shaders, self.meshes, self.instances)
        self.ibl = IBLPass(ctx, self.shaders)
        self.history = HistoryPass(ctx, self.shaders, self.targets)
        #: (name, pass) in the order a frame runs them.
        self.passes: list[tuple[str, Pass]] = [
            ("gbuffer", GBufferPass(ctx, self.shaders, self.targets, self.meshes, self.instances, self.textures)),
            ("shadows", self.shadows),
            ("ibl", self.ibl),
            ("ssao", SSAOPass(ctx, self.shaders, self.targets)),
            ("ssr", SSRPass(ctx, self.shaders, self.targets, self.history)),
            ("lighting", LightingPass(ctx, self.shaders, self.targets, self.ibl, self.shadows)),
            ("sky", SkyPass(ctx, self.shaders, self.targets, self.ibl)),
            ("history", self.history),
            ("ssr-view", SSRViewPass(ctx, self.shaders, self.targets)),
            ("tonemap", TonemapPass(ctx, self.shaders, self.targets)),
        ]
        #: Time each pass queries with GL timer queries (see the module docstring).
        self.profile = False
        #: Pass name -> GPU milliseconds of the last frame (with profile on).
        self.timings: dict[str, float] = {}
        self._queries: dict[str, moderngl.Query] = {}

    @property
    def size(self) -> tuple[int, int]:
        """(width, height) in pixels."""
        return self.targets.size

    @property
    def output(self) -> moderngl.Texture:
        """The RGBA8 sRGB output texture (GL orientation), e.g. for a window to blit."""
        return self.targets[tonemap.LDR]

    def resize(self, width: int, height: int) -> None:
        """Render at `width` x `height` pixels from the next frame on (targets are recreated)."""
        self.targets.resize((width, height))

    def render(self, frame: FrameData) -> None:
        """Draw one frame; the results stay in the targets until the next render."""
        for name, step in self.passes:
            if not self.profile:
                step.run(frame)
                continue
            query = self._queries.get(name)
            if query is None:
                query = self._queries[name] = self.ctx.query(time=True)
            with query:
                step.run(frame)
            self.timings[name] = query.elapsed / 1e6
        # Release what the World no longer holds.
        if frame.mesh_keys is not None:
            self.meshes.prune(frame.mesh_keys)
        self.instances.end_frame()
        self.textures.prune(frame.textures)

    # -- readback -----------------------------------------------------------------------------

    def read_hdr(self) -> np.ndarray:
        """(H, W, 3) float32 linear radiance before exposure and tone mapping; row 0 at the top."""
        return self._read(lighting.HDR, 4, np.float16)[..., :3].astype(np.float32)

    def read_ldr(self) -> np.ndarray:
        """(H, W, 3) uint8 sRGB-encoded output; row 0 at the top."""
        return self._read(tonemap.LDR, 4, np.uint8)[..., :3].copy()

    def read_gbuffer(self) -> dict[str, np.ndarray]:
        """The G-buffer, row 0 at the top (formats in engine.render.gbuffer):

        rt0: (H, W, 4) uint8 albedo.rgb, roughness (value * 255). rt1: (H, W, 4) float32 normal.xyz,
        metallic. emissive: (H, W, 3) float32 radiance. occlusion: (H, W) float32 material ambient
        occlusion. depth: (H, W) float32 window depth 0..1.
        """
        rt2 = self._read(gbuffer.EMISSIVE, 4, np.float16).astype(np.float32)
        return {
            "rt0": self._read(gbuffer.ALBEDO_ROUGHNESS, 4, np.uint8).copy(),
            "rt1": self._read(gbuffer.NORMAL_METALLIC, 4, np.float16).astype(np.float32),
            "emissive": rt2[..., :3].copy(),
            "occlusion": rt2[..., 3].copy(),
            "depth": self._read(gbuffer.DEPTH, 1, np.float32)[..., 0].copy(),
        }

    def _read(self, name: str, components: int, dtype: type[np.generic]) -> np.ndarray:
        texture = self.targets[name]
        width, height = texture.size
        data = np.frombuffer(texture.read(alignment=1), dtype=dtype)
        return data.reshape(height, width, components)[::-1]

    def release(self) -> None:
        """Release every GPU object this renderer made (and its shader library if it made it)."""
        for _name, step in self.passes:
            step.release()
        self.instances.release()
        self.textures.release()
        self.meshes.release()
        self.targets.release()
        if self._owns_shaders:
            self.shaders.release()
