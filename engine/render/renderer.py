"""Renderer: the deferred pipeline behind RenderSystem -- the pass list, its targets and caches.

:data:`PASSES` below is the whole pipeline (STYLE.md 4), one line per pass; each pass is one module
of engine/render/ with one shader folder and declares its settings type, what it reads and writes,
and its debug views (engine/render/passes.py). The Renderer checks those declarations once when it
is built (:func:`~engine.render.passes.check_order`: every read has an earlier writer, or is
optional and becomes a define), allocates the targets the passes declare, and runs the passes in
order each frame -- skipping a pass whose effect the frame has off. After the passes, GPU meshes,
instance buffers and textures whose source left the World are released.

:func:`catalog` is the pipeline's settings schema: its settings types by key and its views, which
the USD loader, ``--set`` and RenderSystem validate against.

Readback helpers return images with row 0 at the TOP (numpy/PIL order); GL's row 0 is the bottom.

Profiling: with ``Renderer.profile = True`` each pass runs inside a GL timer query and
:attr:`Renderer.timings` holds its GPU time in milliseconds (reading a query waits for the GPU, so
leave it off outside measurements). On llvmpipe, rasterisation is deferred until something needs
its result, so a raster pass's work can land in the query of the compute pass that reads it:
tools/bench_render.py also times each pass's wall time with ctx.finish() around it.
"""

from __future__ import annotations

import functools
import os
from collections.abc import Sequence
from typing import TypeVar

import moderngl
import numpy as np

from engine.components.effects import Lighting
from engine.render import gbuffer, lighting, tonemap
from engine.render.bloom import BloomPass
from engine.render.exposure import ExposurePass
from engine.render.frame import FrameData
from engine.render.gbuffer import GBufferPass
from engine.render.history import HistoryPass
from engine.render.ibl import IBLPass
from engine.render.lighting import LightingPass
from engine.render.lights import LightsPass
from engine.render.local_shadows import LocalShadowPass
from engine.render.meshes import InstanceCache, MeshCache
from engine.render.passes import (
    Pass,
    RenderContext,
    View,
    bytes_per_pixel,
    check_order,
    is_optional_effect,
    targets_of,
    views_of,
)
from engine.render.shaders import ShaderLibrary
from engine.render.shadows import ShadowPass
from engine.render.sky import SkyPass
from engine.render.ssao import SSAOPass
from engine.render.ssr import SSRPass
from engine.render.taa import TAAPass
from engine.render.targets import Targets
from engine.render.textures import TextureCache
from engine.render.tonemap import TonemapPass
from engine.render.transparent import TransparentPass
from engine.settings import Catalog

P = TypeVar("P", bound=Pass)


class ShowViewPass(Pass):
    """The debug view of the frame, drawn by the pass that owns it (:meth:`Pass.show`) into the lit
    HDR target, after the history pass kept the lit frame and before tone mapping."""

    name = "views"
    writes = (lighting.HDR,)

    def __init__(self, gpu: RenderContext) -> None:
        super().__init__(gpu)
        #: Pass name -> pass, filled by the renderer.
        self.owners: dict[str, Pass] = {}

    def run(self, frame: FrameData) -> None:
        view = self.gpu.view
        owner = self.owners.get(self.gpu.views[view.name][1]) if view.name in self.gpu.views else None
        if owner is not None:
            owner.show(frame, view.name, self.targets[lighting.HDR])


#: The pipeline, in the order a frame runs it: G-buffer (raster), shadows (raster, cascaded maps),
#: IBL (compute, when the environment or its settings change), SSAO (compute), SSR (compute, reads
#: last frame's history), local shadows (raster, the atlas of the shadowed local lights), local
#: lights (packed and clustered, compute), lighting (compute), sky
#: (raster, depth-tested background), transparent (raster: the surfaces that are not opaque, lit
#: forward and blended over the frame), TAA (compute: the jittered frame resolved with the previous
#: ones, before the history so that SSR reflects the resolved image), history (the lit HDR kept with
#: mips for next frame's SSR),
#: exposure (compute: metered from the lit frame, kept on the GPU), bloom (compute: the light spread
#: around, after the history so that SSR does not reflect it, before the debug views so that they
#: are not bloomed), the debug view, tonemap (compute).
PASSES: tuple[type[Pass], ...] = (
    GBufferPass,
    ShadowPass,
    IBLPass,
    SSAOPass,
    SSRPass,
    LocalShadowPass,
    LightsPass,
    LightingPass,
    SkyPass,
    TransparentPass,
    TAAPass,
    HistoryPass,
    ExposurePass,
    BloomPass,
    ShowViewPass,
    TonemapPass,
)


def catalog(passes: Sequence[type[Pass]] = PASSES) -> Catalog:
    """The settings schema of a pipeline: the settings types its passes name (in pass order) and
    its views (Lighting.view's choices)."""
    if tuple(passes) == PASSES:
        return _default_catalog()
    return _catalog(tuple(passes))


def _catalog(passes: tuple[type[Pass], ...]) -> Catalog:
    types = list(dict.fromkeys(cls.settings for cls in passes if cls.settings is not None))
    return Catalog(types, {"views": tuple(views_of(passes))})


@functools.cache
def _default_catalog() -> Catalog:
    return _catalog(PASSES)


#: GPU memory the targets of a render may take by default, bytes ($SPECULUM_MAX_GPU_MEMORY, in MiB,
#: overrides it): 4 GiB holds an 8K frame of the default pipeline (about 100 bytes a pixel).
MAX_GPU_MEMORY = 4 << 30
MAX_GPU_MEMORY_ENV = "SPECULUM_MAX_GPU_MEMORY"


class RenderSizeError(ValueError):
    """An output size the GL context or the memory budget cannot hold; the message says which."""


def check_size(ctx: moderngl.Context, size: tuple[int, int], passes: Sequence[type[Pass]] = PASSES) -> None:
    """RenderSizeError unless `size` (width, height) fits the context's texture and viewport limits
    and the memory budget (see MAX_GPU_MEMORY), before anything is allocated."""
    width, height = size
    limit = int(ctx.info.get("GL_MAX_TEXTURE_SIZE", 16384))
    viewport = ctx.info.get("GL_MAX_VIEWPORT_DIMS", (limit, limit))
    if width > min(limit, int(viewport[0])) or height > min(limit, int(viewport[1])):
        raise RenderSizeError(
            f"{width}x{height} is larger than this OpenGL ({ctx.info.get('GL_RENDERER', 'driver')}) allows: "
            f"{min(limit, int(viewport[0]))}x{min(limit, int(viewport[1]))} at most"
        )
    needed = memory_needed(size, passes)
    text = os.environ.get(MAX_GPU_MEMORY_ENV, "")
    budget = int(text) << 20 if text.isdigit() else MAX_GPU_MEMORY
    if needed > budget:
        raise RenderSizeError(
            f"{width}x{height} needs about {needed / (1 << 30):.1f} GiB of render targets, more than the "
            f"{budget / (1 << 30):.1f} GiB allowed (set ${MAX_GPU_MEMORY_ENV} in MiB to allow more)"
        )


def memory_needed(size: tuple[int, int], passes: Sequence[type[Pass]] = PASSES) -> int:
    """Bytes of GPU memory the targets and pass textures of a `size` frame take (an estimate)."""
    return int(size[0] * size[1] * bytes_per_pixel(passes))


class Renderer:
    """Draws FrameData into offscreen targets of `size` (width, height) pixels on `ctx`.

    `shaders` may be shared between renderers (programs compile once); by default each renderer
    makes its own library over the shipped shaders folder. `passes`: the pipeline (default
    :data:`PASSES`), checked here (PipelineError naming the passes at fault).
    """

    def __init__(
        self,
        ctx: moderngl.Context,
        size: tuple[int, int] = (640, 480),
        shaders: ShaderLibrary | None = None,
        passes: Sequence[type[Pass]] = PASSES,
    ) -> None:
        check_order(passes)
        self.ctx = ctx
        self._owns_shaders = shaders is None
        self.shaders = shaders if shaders is not None else ShaderLibrary(ctx)
        for cls in passes:
            for folder in cls.shader_dirs:
                self.shaders.add_root(folder)
        #: The settings schema of this pipeline (engine.settings.Catalog).
        self.catalog = catalog(passes)
        self.targets = Targets(ctx, size)
        for target in targets_of(passes):
            self.targets.declare(target.name, target.components, target.dtype, target.depth)
        meshes = MeshCache(ctx)
        self.gpu = RenderContext(ctx, self.shaders, self.targets, meshes, InstanceCache(ctx, meshes), TextureCache(ctx))
        self.gpu.views = views_of(passes)
        #: The passes, in the order a frame runs them.
        self.passes: list[Pass] = [cls(self.gpu) for cls in passes]
        #: The last frame rendered and the passes that ran in it (frames_wanted).
        self._last: tuple[FrameData, list[Pass]] | None = None
        for step in self.passes:
            if isinstance(step, ShowViewPass):
                step.owners = {p.name: p for p in self.passes}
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
    def meshes(self) -> MeshCache:
        """The GPU copies of World.meshes."""
        return self.gpu.meshes

    @property
    def instances(self) -> InstanceCache:
        """The GPU copies of instance matrices."""
        return self.gpu.instances

    @property
    def textures(self) -> TextureCache:
        """The GPU copies of World.textures."""
        return self.gpu.textures

    @property
    def output(self) -> moderngl.Texture:
        """The RGBA8 sRGB output texture (GL orientation), e.g. for a window to blit."""
        return self.targets[tonemap.LDR]

    @property
    def views(self) -> list[str]:
        """The debug views of the pipeline, in pass order (Lighting.view values; the catalog's
        choices add their aliases)."""
        return [name for name, (view, _owner) in self.gpu.views.items() if name == view.name]

    def find(self, cls: type[P]) -> P:
        """The pass of type `cls` (KeyError when the pipeline has none)."""
        for step in self.passes:
            if isinstance(step, cls):
                return step
        raise KeyError(f"the pipeline has no {cls.__name__}")

    def pass_named(self, name: str) -> Pass:
        """The pass called `name` (KeyError when there is none)."""
        for step in self.passes:
            if step.name == name:
                return step
        raise KeyError(f"no pass {name!r}; passes: {', '.join(p.name for p in self.passes)}")

    def resize(self, width: int, height: int) -> None:
        """Render at `width` x `height` pixels from the next frame on (targets are recreated)."""
        self.targets.resize((width, height))

    def view_of(self, frame: FrameData) -> View:
        """The View `frame` shows (its Lighting.view, aliases resolved; ``all`` for an unknown one)."""
        settings = frame.get(Lighting)
        name = settings.view if settings is not None else "all"
        found = self.gpu.views.get(name) or self.gpu.views.get("all")
        return found[0] if found is not None else View("all")

    def render(self, frame: FrameData) -> None:
        """Draw one frame; the results stay in the targets until the next render."""
        self.gpu.begin_frame(self.view_of(frame))
        ran: list[Pass] = []
        for step in self.passes:
            cls = type(step)
            if is_optional_effect(cls) and frame.get(cls.settings) is None:  # type: ignore[arg-type]
                step.skip(frame)
                continue
            self.run_pass(step, frame)
            ran.append(step)
        self._last = (frame, ran)
        # Release what the World no longer holds.
        if frame.mesh_keys is not None:
            self.gpu.meshes.prune(frame.mesh_keys)
        self.gpu.instances.end_frame()
        self.gpu.textures.prune(frame.textures)

    def frames_wanted(self) -> int:
        """The most frames that a pass that ran in the last frame wants drawn after it, when it was
        a change (:meth:`Pass.frames_wanted`); 0 before the first frame."""
        if self._last is None:
            return 0
        frame, ran = self._last
        return max((step.frames_wanted(frame) for step in ran), default=0)

    def run_pass(self, step: Pass, frame: FrameData) -> None:
        """Run one pass of this frame (timed with profile on), then make the targets it allocates
        available to the passes after it."""
        if not self.profile:
            step.run(frame)
        else:
            query = self._queries.get(step.name)
            if query is None:
                query = self._queries[step.name] = self.ctx.query(time=True)
            with query:
                step.run(frame)
            self.timings[step.name] = query.elapsed / 1e6
        for target in targets_of([type(step)]):
            if target.name not in self.gpu.published:
                step.publish(target.name)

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
        occlusion. depth: (H, W) float32 window depth 0..1. motion: (H, W, 2) float32 GL uv motion
        to the previous frame (x right, y UP, as engine.render.gbuffer says).
        """
        rt2 = self._read(gbuffer.EMISSIVE, 4, np.float16).astype(np.float32)
        return {
            "rt0": self._read(gbuffer.ALBEDO_ROUGHNESS, 4, np.uint8).copy(),
            "rt1": self._read(gbuffer.NORMAL_METALLIC, 4, np.float16).astype(np.float32),
            "emissive": rt2[..., :3].copy(),
            "occlusion": rt2[..., 3].copy(),
            "rt3": self._read(gbuffer.SPECULAR, 4, np.uint8).copy(),
            "coat": self._read(gbuffer.COAT, 1, np.uint8)[..., 0].copy(),
            "depth": self._read(gbuffer.DEPTH, 1, np.float32)[..., 0].copy(),
            "motion": self._read(gbuffer.MOTION, 2, np.float16).astype(np.float32),
        }

    def _read(self, name: str, components: int, dtype: type[np.generic]) -> np.ndarray:
        texture = self.targets[name]
        width, height = texture.size
        data = np.frombuffer(texture.read(alignment=1), dtype=dtype)
        return data.reshape(height, width, components)[::-1]

    def release(self) -> None:
        """Release every GPU object this renderer made (and its shader library if it made it)."""
        for step in self.passes:
            step.release()
        self.gpu.instances.release()
        self.gpu.textures.release()
        self.gpu.meshes.release()
        self.targets.release()
        if self._owns_shaders:
            self.shaders.release()
