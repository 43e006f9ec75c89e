"""Transparent pass (raster): the surfaces the G-buffer leaves out, lit forward and blended.

A material is drawn here rather than into the G-buffer when gbuffer.is_transparent says so:
opacity below 1 (or an opacity texture) without an opacity threshold, or transmission. Each such
piece (a draw, or one GeomSubset of it) is rasterised over the lit frame after the sky, tested
against the G-buffer's depth without writing it, and lit in its fragment shader by the same
code as the deferred pixels (shaders/lighting/surface.glsl: the directional lights with their
cascaded shadows, the local lights of its cluster with theirs, the image-based light; not SSAO
or SSR, which see only the G-buffer), with its material read as the G-buffer reads it
(shaders/gbuffer/material.glsl).

* Blended surfaces, ``Transparency.mode = "sorted"``: drawn back to front by the view depth of the
  centre of each piece's world box, each ``opacity * lit + (1 - opacity) * behind`` (the whole
  surface fades, its reflections too: UsdPreviewSurface's opacity is coverage). The copies of an
  instanced draw are drawn in one call, unsorted among themselves.
* ``"weighted"``: weighted blended order-independent transparency (McGuire & Bavoil 2013,
  "Weighted Blended Order-Independent Transparency", JCGT 2(2)): every surface adds its
  premultiplied colour times a weight that falls with depth into an accumulation target, and
  ``log(1 - opacity)`` into a second, so that one additive blend state serves both (the product of
  the ``1 - opacity`` is the exponential of that sum); a compute pass
  (shaders/transparent/composite.comp) then lays ``average colour * (1 - product)`` over the frame.
* Glass, ``transmission > 0`` (after the blended surfaces): the lit frame so far is copied (with
  mips); the surface shows its reflection (its diffuse scaled by ``1 - transmission``) plus
  ``(1 - F) * transmission * transmission_color`` times the copy read where the ray refracted by the surface
  (``ior``) lands after ``Transparency.glass_thickness`` metres (by default the smallest side of
  the piece's box), blurred by the roughness. Glass
  seen through glass shows the first copy (no glass in it).

Skinned pieces (a Draw with a Skin) are posed by the SKINNED variant of gbuffer.vert, as in the
G-buffer. Transparent surfaces cast no shadows (shadows.draw_depth skips them) and write no depth, so SSR
and SSAO do not see them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import moderngl
import numpy as np

from engine.components.effects import Lighting, MaterialOverride, Transparency
from engine.components.render import Material
from engine.render import gbuffer, lighting, shadows
from engine.render.frame import Draw, FrameData
from engine.render.passes import Pass, RenderContext
from engine.render.shaders import DefineValue
from engine.render.uniforms import set_uniform
from engine.settings import defines as settings_defines

VERTEX = "gbuffer/gbuffer.vert"
FRAGMENT = "transparent/transparent.frag"
COMPOSITE = "transparent/composite.comp"


@dataclass(slots=True)
class Piece:
    """One transparent piece to draw: index range `first`, `count` of `draw` with `material`, at
    view depth `depth` (metres in front of the camera); `thickness`: the smallest side of its world
    box, metres."""

    draw: Draw
    first: int
    count: int
    material: Material
    depth: float
    thickness: float = 0.0


class TransparentPass(Pass):
    """Draws the transparent pieces of the frame over the lit HDR frame (see the module docstring)."""

    name = "transparent"
    settings = Transparency
    reads = (gbuffer.DEPTH, *lighting.LIGHT_READS)
    writes = (lighting.HDR,)
    own_bytes_per_pixel = 8 + 2 + 8 * 4 / 3  # accumulation (RGBA16F), revealage (R16F), glass copy with mips

    def __init__(self, gpu: RenderContext) -> None:
        super().__init__(gpu)
        self.binder = gbuffer.MaterialBinder(gpu.textures)
        self._fbo: moderngl.Framebuffer | None = None
        self._oit: tuple[moderngl.Texture, moderngl.Texture, moderngl.Framebuffer] | None = None
        self._background: moderngl.Texture | None = None
        self._background_fbo: moderngl.Framebuffer | None = None
        self._generation = -1
        #: Pieces drawn last frame, in the order drawn (for tests).
        self.drawn: list[Piece] = []
        self._thickness = 0.0

    def pieces(self, frame: FrameData) -> list[Piece]:
        """The frame's transparent pieces, farthest first."""
        out = []
        for draw in frame.draws:
            mesh = self.gpu.meshes.get(draw.mesh_key, draw.mesh)
            ranges = [r for r in gbuffer.group_ranges(mesh, draw) if gbuffer.is_transparent(r[2], draw.mesh)]
            if not ranges:
                continue
            box = shadows.draw_bounds(draw, self.gpu.meshes, self.gpu.instances)
            centre = draw.world[:3, 3] if box is None else box.mean(axis=0)
            depth = -float((frame.view @ np.append(centre, 1.0))[2])
            thickness = 0.0 if box is None else float((box[1] - box[0]).min())
            out += [Piece(draw, first, count, material, depth, thickness) for first, count, material in ranges]
        out.sort(key=lambda piece: -piece.depth)
        return out

    def run(self, frame: FrameData) -> None:
        self.drawn = []
        if not self.gpu.view.history:
            return  # a debug view that does not show the lit frame
        pieces = self.pieces(frame)
        if not pieces:
            return
        settings = self.settings_of(frame)
        light = frame.get(Lighting) or Lighting()
        directional = lighting.directional_lights(frame, light)
        textures, uniforms = lighting.light_bindings(self, frame, light, directional)
        base: dict[str, DefineValue] = {
            **lighting.defines(light, "all", self.input_defines()),
            **settings_defines(settings),
        }
        uniforms.update({
            "u_view_projection": frame.view_projection,
            "u_jitter": gbuffer.jitter_uniform(frame, self.targets.size),  # TAA's, as the G-buffer's
            "u_override": gbuffer.override_vector(frame.get(MaterialOverride)),
            "u_size": tuple(float(v) for v in self.targets.size),
        })
        self._thickness = float(settings.glass_thickness)
        self._allocate()
        blended = [p for p in pieces if float(p.material.transmission) <= 0.0]
        glass = [p for p in pieces if float(p.material.transmission) > 0.0]
        weighted = settings.mode == "weighted"
        if blended and weighted:
            self._weighted(frame, blended, base, textures, uniforms)
        elif blended:
            self._draw_pieces(frame, blended, {**base, "GLASS": False, "WEIGHTED": False}, textures, uniforms,
                              self._hdr_fbo(), blend=(moderngl.SRC_ALPHA, moderngl.ONE_MINUS_SRC_ALPHA))
        if glass:
            assert self._background is not None
            # A blit between framebuffers keeps the half floats (copy_framebuffer into a texture
            # is glCopyTexImage2D with an unsized RGBA format, which stores 8 bits: HDR clamped).
            assert self._background_fbo is not None
            self.ctx.copy_framebuffer(self._background_fbo, self._hdr_fbo())
            self._background.build_mipmaps()
            levels = 1 + int(math.floor(math.log2(max(self.targets.size))))
            uniforms["u_background_lods"] = float(levels - 1)
            self._draw_pieces(frame, glass, {**base, "GLASS": True, "WEIGHTED": False},
                              [*textures, ("u_background", self._background)], uniforms, self._hdr_fbo(), blend=None)

    def _weighted(self, frame: FrameData, pieces: list[Piece], base: dict[str, DefineValue],
                  textures: list[tuple[str, object]], uniforms: dict[str, object]) -> None:
        assert self._oit is not None
        accum, reveal, fbo = self._oit
        fbo.use()
        fbo.clear(0.0, 0.0, 0.0, 0.0)
        self._draw_pieces(frame, pieces, {**base, "GLASS": False, "WEIGHTED": True}, textures, uniforms, fbo,
                          blend=(moderngl.ONE, moderngl.ONE))
        t = self.targets
        self.gpu.dispatch(self.shaders.compute(COMPOSITE), t.size, textures=[("u_accum", accum), ("u_reveal", reveal)],
                          images=[(t[lighting.HDR], True, True, 0)])

    def _draw_pieces(self, frame: FrameData, pieces: list[Piece], defines: dict[str, DefineValue],
                     textures: list[tuple[str, object]], uniforms: dict[str, object], fbo: moderngl.Framebuffer,
                     blend: tuple[int, int] | None) -> None:
        ctx = self.ctx
        fbo.use()
        ctx.viewport = (0, 0, *self.targets.size)
        flags = moderngl.DEPTH_TEST | (moderngl.BLEND if blend is not None else moderngl.NOTHING)
        ctx.enable_only(flags)
        if blend is not None:
            ctx.blend_func = blend
        ctx.depth_func = "<"
        first_unit = len(gbuffer.MAPS)
        try:
            for piece in pieces:
                draw = piece.draw
                mesh = self.gpu.meshes.get(draw.mesh_key, draw.mesh)
                linear = draw.world[:3, :3]
                det = float(np.linalg.det(linear))
                if mesh.count == 0 or not np.isfinite(det) or abs(det) < 1e-30:
                    continue
                bound = self.binder.bind(piece.material, frame)
                instanced = draw.instances is not None
                skin, skinned = gbuffer.bind_skin(self.gpu.meshes, draw)
                program = self.shaders.program(
                    VERTEX, FRAGMENT,
                    {**gbuffer.defines(mesh.has_uvs, mesh.has_tangents, instanced, bound.layout,
                                       vertex_color=bool(piece.material.vertex_color) and mesh.has_colors),
                     **defines, **skinned},
                )
                for i, (name, texture) in enumerate(textures):
                    texture.use(first_unit + i)  # type: ignore[attr-defined]
                    set_uniform(program, name, first_unit + i)
                for name, value in uniforms.items():
                    set_uniform(program, name, value)
                bound.apply(program)
                set_uniform(program, "u_transmission", float(piece.material.transmission))
                set_uniform(program, "u_ior", float(piece.material.ior))
                set_uniform(program, "u_transmission_color", tuple(float(c) for c in piece.material.transmission_color))
                set_uniform(program, "u_glass_thickness", self._thickness or piece.thickness)
                set_uniform(program, "u_model", draw.world)
                set_uniform(program, "u_normal_matrix", np.linalg.inv(linear).T)
                set_uniform(program, "u_handedness", 1.0 if det > 0 else -1.0)
                set_uniform(program, "u_double_sided", bool(draw.double_sided))
                if draw.double_sided:
                    ctx.disable(moderngl.CULL_FACE)
                else:
                    ctx.enable(moderngl.CULL_FACE)
                if draw.instances is None:
                    ctx.front_face = "ccw" if det > 0 else "cw"
                    mesh.vertex_array(ctx, program, skin=skin).render(
                        moderngl.TRIANGLES, vertices=piece.count, first=piece.first)
                else:
                    batch = self.gpu.instances.get(draw.instance_key, draw.instances, draw.instance_version)
                    for buffer, n, sign in ((batch.buffer, batch.positive, 1.0),
                                            (batch.mirrored, batch.count - batch.positive, -1.0)):
                        if buffer is not None and n > 0:
                            ctx.front_face = "ccw" if det * sign > 0 else "cw"
                            mesh.vertex_array(ctx, program, buffer).render(
                                moderngl.TRIANGLES, vertices=piece.count, first=piece.first, instances=n)
                self.drawn.append(piece)
        finally:
            ctx.front_face = "ccw"
            ctx.enable_only(moderngl.NOTHING)
            ctx.blend_func = (moderngl.SRC_ALPHA, moderngl.ONE_MINUS_SRC_ALPHA)  # moderngl's default
            ctx.clear_samplers(0, len(gbuffer.MAPS))

    def _hdr_fbo(self) -> moderngl.Framebuffer:
        assert self._fbo is not None
        return self._fbo

    def _allocate(self) -> None:
        """The framebuffers and targets at the frame's size (rebuilt after a resize)."""
        t = self.targets
        if self._fbo is not None and self._generation == t.generation:
            return
        self._release()
        self._fbo = self.ctx.framebuffer(color_attachments=[t[lighting.HDR]], depth_attachment=t[gbuffer.DEPTH])
        self._fbo.depth_mask = False
        accum = self.ctx.texture(t.size, 4, dtype="f2")
        reveal = self.ctx.texture(t.size, 1, dtype="f2")
        oit = self.ctx.framebuffer(color_attachments=[accum, reveal], depth_attachment=t[gbuffer.DEPTH])
        oit.depth_mask = False
        self._oit = (accum, reveal, oit)
        self._background = self.ctx.texture(t.size, 4, dtype="f2")
        self._background.filter = (moderngl.LINEAR_MIPMAP_LINEAR, moderngl.LINEAR)
        self._background.repeat_x = self._background.repeat_y = False
        self._background_fbo = self.ctx.framebuffer(color_attachments=[self._background])
        self._generation = t.generation

    def _release(self) -> None:
        if self._fbo is not None:
            self._fbo.release()
            self._fbo = None
        if self._oit is not None:
            for obj in self._oit:
                obj.release()
            self._oit = None
        if self._background_fbo is not None:
            self._background_fbo.release()
            self._background_fbo = None
        if self._background is not None:
            self._background.release()
            self._background = None

    def release(self) -> None:
        self._release()
