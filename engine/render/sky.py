"""Sky pass (raster): the environment as the background, where the G-buffer holds nothing.

One screen-covering triangle on the far plane, depth-tested (LEQUAL, no writes) against the
G-buffer's depth, so the fragment shader runs only for the pixels where nothing was drawn (a
compute pass reads the depth of every pixel to find them: 24.5 ms against 16.6 ms on the
shaderballs at 1280x720 on llvmpipe). It reads level ``Sky.blur * (levels - 1)`` of the IBL pass's
prefiltered cube (level 0 is the environment itself, at ``IBL.specular_size`` texels a face),
turned and scaled like the light it gives (EnvironmentData.from_world, radiance), and writes the
lighting pass's HDR target.
Runs while the Sky is on, and only for the views that show the sky (declared with ``sky``);
elsewhere sky pixels stay black.
"""

from __future__ import annotations

import moderngl
import numpy as np

from engine.components.effects import Sky
from engine.render import gbuffer, ibl, lighting
from engine.render.frame import FrameData
from engine.render.passes import Input, Pass, RenderContext
from engine.render.uniforms import set_uniform

VERTEX = "sky/sky.vert"
FRAGMENT = "sky/sky.frag"


class SkyPass(Pass):
    """Writes the environment into the HDR target's sky pixels."""

    name = "sky"
    settings = Sky
    reads = (gbuffer.DEPTH, Input(ibl.ENVIRONMENT, optional=True))
    writes = (lighting.HDR,)

    def __init__(self, gpu: RenderContext) -> None:
        super().__init__(gpu)
        self._fbo: moderngl.Framebuffer | None = None
        self._fbo_generation = -1
        self._vao: moderngl.VertexArray | None = None
        self._vao_program: moderngl.Program | None = None

    def framebuffer(self) -> moderngl.Framebuffer:
        """The HDR target with the G-buffer's depth (rebuilt after a resize)."""
        if self._fbo is None or self._fbo_generation != self.targets.generation:
            if self._fbo is not None:
                self._fbo.release()
            t = self.targets
            self._fbo = self.ctx.framebuffer(color_attachments=[t[lighting.HDR]], depth_attachment=t[gbuffer.DEPTH])
            self._fbo.depth_mask = False  # tests against the G-buffer's depth, never writes it
            self._fbo_generation = t.generation
        return self._fbo

    def run(self, frame: FrameData) -> None:
        settings = self.settings_of(frame)
        env = self.input(ibl.ENVIRONMENT)
        if env is None or not self.gpu.view.sky:
            return
        maps = env.maps
        program = self.shaders.program(VERTEX, FRAGMENT)
        ctx = self.ctx
        fbo = self.framebuffer()
        fbo.use()
        ctx.viewport = (0, 0, *self.targets.size)
        maps.prefiltered.use(0)
        set_uniform(program, "u_prefiltered", 0)
        # Jittered as the G-buffer is (TAA), so the background's samples move with the surfaces'.
        jittered = frame.jittered_view_projection(self.targets.size)
        set_uniform(program, "u_inverse_view_projection", np.linalg.inv(jittered))
        set_uniform(program, "u_camera_position", tuple(float(c) for c in frame.camera_position))
        set_uniform(program, "u_env_from_world", np.asarray(env.from_world, dtype=float))
        set_uniform(program, "u_env_radiance", tuple(float(c) for c in env.radiance))
        set_uniform(program, "u_lod", float(settings.blur) * (maps.levels - 1))
        if self._vao is None or self._vao_program is not program:
            if self._vao is not None:
                self._vao.release()
            self._vao = ctx.vertex_array(program, [])
            self._vao_program = program
        ctx.enable_only(moderngl.DEPTH_TEST)
        ctx.depth_func = "<="
        try:
            self._vao.render(moderngl.TRIANGLES, vertices=3)
        finally:
            ctx.depth_func = "<"
            ctx.enable_only(moderngl.NOTHING)

    def release(self) -> None:
        for obj in (self._vao, self._fbo):
            if obj is not None:
                obj.release()
        self._vao = None
        self._fbo = None
