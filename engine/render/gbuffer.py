"""G-buffer pass (raster): draws every mesh once and stores its surface for the screen-space passes.

Targets written (names exported below):

================  ==============  ===============================================================
target            format          contents
================  ==============  ===============================================================
RT0               RGBA8 UNORM     albedo.rgb (linear, not sRGB-encoded), perceptual roughness
RT1               RGBA16F         world-space unit normal xyz, metallic
RT2 (emissive)    RGBA16F         emissive radiance rgb (linear), a unused
depth             DEPTH32F        window depth 0..1 (1: nothing drawn; OpenGL's default depth range)
================  ==============  ===============================================================

RT1 stores the normal uncompressed (half floats, about 1e-3 precision per component) rather than
octahedral-packed: 8 bytes a pixel buys exact readback and no decode cost, and memory is not what
limits us at the resolutions we render. Cleared to 0 (sky: albedo 0, normal 0) and depth 1.
Back faces are culled (MeshData triangles are counter-clockwise); a draw whose world matrix mirrors
(negative determinant) flips the front-face winding so it is culled correctly too.
"""

from __future__ import annotations

import logging

import moderngl
import numpy as np

from engine.render.frame import FrameData
from engine.render.meshes import MeshCache
from engine.render.shaders import ShaderLibrary
from engine.render.targets import Targets
from engine.render.uniforms import set_uniform

log = logging.getLogger(__name__)

ALBEDO_ROUGHNESS = "gbuffer.albedo_roughness"
NORMAL_METALLIC = "gbuffer.normal_metallic"
EMISSIVE = "gbuffer.emissive"
DEPTH = "gbuffer.depth"

VERTEX = "gbuffer/gbuffer.vert"
FRAGMENT = "gbuffer/gbuffer.frag"


class GBufferPass:
    """Rasterises `frame.draws` into the G-buffer targets, uploading meshes through `meshes`."""

    def __init__(self, ctx: moderngl.Context, shaders: ShaderLibrary, targets: Targets, meshes: MeshCache) -> None:
        self.ctx = ctx
        self.shaders = shaders
        self.targets = targets
        self.meshes = meshes
        targets.declare(ALBEDO_ROUGHNESS, 4, "f1")
        targets.declare(NORMAL_METALLIC, 4, "f2")
        targets.declare(EMISSIVE, 4, "f2")
        targets.declare(DEPTH, depth=True)
        self._fbo: moderngl.Framebuffer | None = None
        self._fbo_generation = -1

    def framebuffer(self) -> moderngl.Framebuffer:
        """The framebuffer over the current G-buffer targets (rebuilt after a resize)."""
        if self._fbo is None or self._fbo_generation != self.targets.generation:
            if self._fbo is not None:
                self._fbo.release()
            t = self.targets
            self._fbo = self.ctx.framebuffer(
                color_attachments=[t[ALBEDO_ROUGHNESS], t[NORMAL_METALLIC], t[EMISSIVE]],
                depth_attachment=t[DEPTH],
            )
            self._fbo_generation = t.generation
        return self._fbo

    def run(self, frame: FrameData) -> None:
        ctx = self.ctx
        fbo = self.framebuffer()
        fbo.use()
        ctx.viewport = (0, 0, *self.targets.size)
        fbo.clear(0.0, 0.0, 0.0, 0.0, depth=1.0)
        program = self.shaders.program(VERTEX, FRAGMENT)
        set_uniform(program, "u_view_projection", frame.view_projection)
        ctx.enable_only(moderngl.DEPTH_TEST | moderngl.CULL_FACE)
        ctx.depth_func = "<"
        try:
            for draw in frame.draws:
                gpu = self.meshes.get(draw.mesh_key, draw.mesh)
                if gpu.count == 0:
                    continue
                linear = draw.world[:3, :3]
                det = float(np.linalg.det(linear))
                if not np.isfinite(det) or abs(det) < 1e-30:
                    continue  # scaled to nothing: no area to draw, no normal matrix
                m = draw.material
                set_uniform(program, "u_model", draw.world)
                set_uniform(program, "u_normal_matrix", np.linalg.inv(linear).T)
                set_uniform(program, "u_albedo", tuple(m.diffuse_color))
                set_uniform(program, "u_roughness", float(m.roughness))
                set_uniform(program, "u_metallic", float(m.metallic))
                set_uniform(program, "u_emissive", tuple(m.emissive_color))
                ctx.front_face = "ccw" if det > 0 else "cw"
                gpu.vertex_array(ctx, program).render(moderngl.TRIANGLES, vertices=gpu.count)
        finally:
            ctx.front_face = "ccw"
            ctx.enable_only(moderngl.NOTHING)
        if frame.mesh_keys is not None:
            self.meshes.prune(frame.mesh_keys)

    def release(self) -> None:
        if self._fbo is not None:
            self._fbo.release()
            self._fbo = None
