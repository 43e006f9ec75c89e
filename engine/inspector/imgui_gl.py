"""Dear ImGui's draw lists drawn with moderngl: the renderer backend of the inspector's overlay.

A port of Dear ImGui's own OpenGL 3 backend (``imgui_impl_opengl3.cpp``: one program, an
orthographic projection of the display rectangle, alpha blending, a scissor per command) and of the
texture protocol of Dear ImGui 1.92 (``ImGuiBackendFlags_RendererHasTextures``: the backend creates,
updates and destroys the textures ImGui lists in ``PlatformIO.textures``), as imgui-bundle's pure
Python backend does it with PyOpenGL (``imgui_bundle/python_backends/opengl_backend_programmable.py``
and ``opengl_base_backend.py``). Here every GL call goes through the engine's moderngl context, so
no second GL binding (PyOpenGL) is loaded and no GL state is left behind that moderngl does not know.

Vertices are ImGui's ``ImDrawVert`` (pos: 2 floats, uv: 2 floats, col: 4 normalised bytes), 20 bytes
(``imgui.VERTEX_SIZE``); indices are ``imgui.INDEX_SIZE`` bytes (2 by default). The display is in
pixels, y down; the framebuffer drawn into has the display's size.
"""

from __future__ import annotations

import ctypes
from typing import Any

import moderngl
import numpy as np
from imgui_bundle import imgui

from engine.render.uniforms import set_uniform

VERTEX = """
#version 330
uniform mat4 u_projection;
in vec2 in_position;
in vec2 in_uv;
in vec4 in_color;
out vec2 v_uv;
out vec4 v_color;
void main() {
    v_uv = in_uv;
    v_color = in_color;
    gl_Position = u_projection * vec4(in_position, 0.0, 1.0);
}
"""

FRAGMENT = """
#version 330
uniform sampler2D u_texture;
in vec2 v_uv;
in vec4 v_color;
out vec4 out_color;
void main() {
    out_color = v_color * texture(u_texture, v_uv);
}
"""


class ImGuiRenderer:
    """Draws ``imgui.get_draw_data()`` into a moderngl framebuffer; owns ImGui's textures (the font atlas)."""

    def __init__(self, ctx: moderngl.Context) -> None:
        self.ctx = ctx
        self.program = ctx.program(vertex_shader=VERTEX, fragment_shader=FRAGMENT)
        self.vbo = ctx.buffer(reserve=1 << 16, dynamic=True)
        self.ibo = ctx.buffer(reserve=1 << 16, dynamic=True)
        self.vao = ctx.vertex_array(
            self.program, [(self.vbo, "2f 2f 4f1", "in_position", "in_uv", "in_color")],
            index_buffer=self.ibo, index_element_size=imgui.INDEX_SIZE,
        )
        #: ImTextureID -> the texture (ids are the textures' GL names).
        self.textures: dict[int, moderngl.Texture] = {}
        io = imgui.get_io()
        io.backend_flags |= imgui.BackendFlags_.renderer_has_textures.value
        limit = int(ctx.info.get("GL_MAX_TEXTURE_SIZE", 4096))
        platform = imgui.get_platform_io()
        platform.renderer_texture_max_width = platform.renderer_texture_max_height = limit

    # -- textures (Dear ImGui 1.92's protocol) --------------------------------------------------

    def update_textures(self) -> None:
        for tex in imgui.get_platform_io().textures:
            if tex.status != imgui.ImTextureStatus.ok:
                self._update(tex)

    def _update(self, tex: Any) -> None:
        status = tex.status
        if status == imgui.ImTextureStatus.want_create:
            components = 4 if tex.format == imgui.ImTextureFormat.rgba32 else 1
            texture = self.ctx.texture((tex.width, tex.height), components,
                                       np.ascontiguousarray(tex.get_pixels_array()).tobytes())
            texture.filter = (moderngl.LINEAR, moderngl.LINEAR)
            texture.repeat_x = texture.repeat_y = False
            if components == 1:
                texture.swizzle = "111R"  # alpha-only atlas: white, with the coverage as alpha
            self.textures[texture.glo] = texture
            tex.set_tex_id(texture.glo)
            tex.set_status(imgui.ImTextureStatus.ok)
        elif status == imgui.ImTextureStatus.want_updates:
            texture = self.textures[int(tex.tex_id)]
            pixels = np.asarray(tex.get_pixels_array()).reshape(tex.height, tex.width, -1)
            for r in tex.updates:
                block = np.ascontiguousarray(pixels[r.y:r.y + r.h, r.x:r.x + r.w])
                texture.write(block.tobytes(), viewport=(r.x, r.y, r.w, r.h))
            tex.set_status(imgui.ImTextureStatus.ok)
        elif status == imgui.ImTextureStatus.want_destroy:
            gone = self.textures.pop(int(tex.tex_id), None)
            if gone is not None:
                gone.release()
            tex.set_tex_id(0)
            tex.set_status(imgui.ImTextureStatus.destroyed)

    # -- drawing --------------------------------------------------------------------------------

    def render(self, draw_data: Any, framebuffer: moderngl.Framebuffer) -> None:
        """Draw `draw_data` (``imgui.get_draw_data()``) over what `framebuffer` holds."""
        self.update_textures()
        width, height = framebuffer.size
        display_w, display_h = draw_data.display_size.x, draw_data.display_size.y
        if width <= 0 or height <= 0 or display_w <= 0 or display_h <= 0:
            return
        ox, oy = draw_data.display_pos.x, draw_data.display_pos.y
        # Display pixels (y down) to clip space (y up), as imgui_impl_opengl3 sets it up.
        projection = np.array([
            [2.0 / display_w, 0.0, 0.0, -(2.0 * ox + display_w) / display_w],
            [0.0, -2.0 / display_h, 0.0, (2.0 * oy + display_h) / display_h],
            [0.0, 0.0, -1.0, 0.0],
            [0.0, 0.0, 0.0, 1.0],
        ])
        set_uniform(self.program, "u_projection", projection)
        set_uniform(self.program, "u_texture", 0)
        sx, sy = width / display_w, height / display_h
        ctx = self.ctx
        framebuffer.use()
        ctx.viewport = (0, 0, width, height)
        ctx.enable_only(moderngl.BLEND)
        # Colour: source over; alpha: accumulated coverage (imgui_impl_opengl3's glBlendFuncSeparate).
        ctx.blend_func = (moderngl.SRC_ALPHA, moderngl.ONE_MINUS_SRC_ALPHA,  # type: ignore[assignment]
                          moderngl.ONE, moderngl.ONE_MINUS_SRC_ALPHA)
        ctx.blend_equation = moderngl.FUNC_ADD  # type: ignore[assignment]
        index_type_size = imgui.INDEX_SIZE
        try:
            for commands in draw_data.cmd_lists:
                vertices = commands.vtx_buffer.size() * imgui.VERTEX_SIZE
                indices = commands.idx_buffer.size() * index_type_size
                _upload(self.vbo, commands.vtx_buffer.data_address(), vertices)
                _upload(self.ibo, commands.idx_buffer.data_address(), indices)
                for command in commands.cmd_buffer:
                    clip = command.clip_rect
                    x0, y0 = (clip.x - ox) * sx, (clip.y - oy) * sy
                    x1, y1 = (clip.z - ox) * sx, (clip.w - oy) * sy
                    if x1 <= x0 or y1 <= y0:
                        continue
                    texture = self.textures.get(int(command.tex_ref.get_tex_id()))
                    if texture is None:
                        continue
                    texture.use(0)
                    ctx.scissor = (int(x0), int(height - y1), int(x1 - x0), int(y1 - y0))
                    self.vao.render(moderngl.TRIANGLES, vertices=command.elem_count, first=command.idx_offset)
        finally:
            ctx.scissor = None
            ctx.enable_only(moderngl.NOTHING)

    def release(self) -> None:
        for texture in self.textures.values():
            texture.release()
        self.textures.clear()
        self.vao.release()
        self.vbo.release()
        self.ibo.release()
        self.program.release()


def _upload(buffer: moderngl.Buffer, address: int, size: int) -> None:
    """Copy `size` bytes at `address` (an ImVector's data) into `buffer`, growing it when needed."""
    if size > buffer.size:
        buffer.orphan(max(size, 2 * buffer.size))
    if size:
        buffer.write(ctypes.string_at(address, size))
