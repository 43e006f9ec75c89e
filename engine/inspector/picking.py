"""Picking and the selection outline: an entity-id pass run at click time, and a silhouette mask.

The frame's draws cannot say which entity a pixel belongs to (still meshes are merged into one per
material, engine/systems/batching.py; instanced groups draw many entities at once), so picking
draws the entities again, at click time only: every visible MeshRenderer, grouped by mesh into one
instanced draw each (the instance matrices are the entities' world matrices; instance i of a group
writes id ``first + i``), and every PointInstancer's batches under its own id, into an R32UI target
with a depth buffer, from the camera of the last frame drawn (``RenderSystem.last_frame``). One
pixel is read back. This is the id-buffer picking of Blender's and Godot's editors; it costs one
draw per distinct mesh, nothing on frames without a click.

The outline: each frame something is selected, its meshes are drawn into an R8 mask at the
frame's size without a depth test (its whole silhouette, as editors outline a selection), and a
full-screen pass blends, over the tone-mapped frame, the outline colour where a pixel is outside
the mask but within :data:`OUTLINE_WIDTH` pixels of it (the mask dilated, minus the mask), and a
faint tint inside (shaders/inspector/outline.frag).

Skinned meshes are picked and outlined in their bind pose.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import moderngl
import numpy as np

from engine.components.render import MeshRenderer, PointInstances, Skin
from engine.components.transform import Transform
from engine.render.uniforms import set_uniform

if TYPE_CHECKING:
    from engine.render.frame import FrameData
    from engine.render.renderer import Renderer
    from engine.world import World

VERTEX = "inspector/pick.vert"
PICK = "inspector/pick.frag"
MASK = "inspector/mask.frag"
OUTLINE_VERTEX = "inspector/outline.vert"
OUTLINE = "inspector/outline.frag"
#: Outline half width in pixels (shaders/inspector/outline.frag's OUTLINE_WIDTH).
OUTLINE_WIDTH = 2
#: Outline colour, sRGB-encoded RGBA (Blender's selected-object orange).
OUTLINE_COLOR = (1.0, 0.55, 0.1, 1.0)
#: Opacity of the tint inside the selection's silhouette.
FILL = 0.12


def _instance_bytes(matrices: np.ndarray) -> bytes:
    """(N, 4, 4) mathematical matrices as N column-major mat4 (what ``in mat4 in_instance`` reads)."""
    return np.ascontiguousarray(np.asarray(matrices, dtype=np.float64).transpose(0, 2, 1), dtype="f4").tobytes()


class Picker:
    """The id pass and the outline (see the module docstring), on `renderer`'s context, meshes
    and shader library."""

    def __init__(self, renderer: Renderer) -> None:
        self.renderer = renderer
        self.ctx: moderngl.Context = renderer.ctx
        self._mask: moderngl.Texture | None = None
        self._mask_fbo: moderngl.Framebuffer | None = None
        self._outline_vao: tuple[moderngl.Program, moderngl.VertexArray] | None = None
        #: Draws of the last pick, for tests: how many instanced draws it made.
        self.draws = 0

    # -- what is drawn ------------------------------------------------------------------------

    def _groups(self, world: World, only: int | None = None) -> list[tuple[str, Any, np.ndarray, list[int]]]:
        """(mesh key, MeshData, (N, 4, 4) world matrices, the N entities) of every visible
        MeshRenderer grouped by mesh, and of each PointInstancer batch; `only`: that entity and its
        descendants alone."""
        keep = None if only is None else {only, *world.descendants(only)}
        by_mesh: dict[str, list[tuple[int, np.ndarray]]] = {}
        store = world.transforms
        skins = dict(world.get_component(Skin))
        for entity, (renderer, transform) in world.get_components(MeshRenderer, Transform):
            if not renderer.visible or (keep is not None and entity not in keep):
                continue
            matrix = store.world_matrix(transform.row)
            skin = skins.get(entity)
            if skin is not None:
                matrix = matrix @ skin.skel_to_mesh
            by_mesh.setdefault(renderer.mesh, []).append((entity, matrix))
        out = []
        for key, members in by_mesh.items():
            mesh = world.meshes.get(key)
            if mesh is not None:
                out.append((key, mesh, np.stack([m for _, m in members]), [e for e, _ in members]))
        for entity, (instancer, transform) in world.get_components(PointInstances, Transform):
            if not instancer.visible or (keep is not None and entity not in keep):
                continue
            matrix = store.world_matrix(transform.row)
            for batch in instancer.batches:
                mesh = world.meshes.get(batch.mesh)
                if mesh is None or len(batch.matrices) == 0:
                    continue
                matrices = matrix[None] @ np.asarray(batch.matrices, dtype=np.float64)
                out.append((batch.mesh, mesh, matrices, [entity] * len(matrices)))
        return out

    def _draw(self, program: moderngl.Program, groups: list[tuple[str, Any, np.ndarray, list[int]]]) -> list[int]:
        """Draw `groups` with `program`; returns the entity of each id (id i+1 is entry i)."""
        ids: list[int] = []
        meshes = self.renderer.meshes
        for key, mesh, matrices, entities in groups:
            gpu = meshes.get(key, mesh)
            if gpu.count == 0:
                continue
            buffer = self.ctx.buffer(_instance_bytes(matrices))
            try:
                set_uniform(program, "u_first_id", len(ids) + 1)
                vao = gpu.vertex_array(self.ctx, program, buffer)
                vao.render(moderngl.TRIANGLES, vertices=gpu.count, instances=len(matrices))
                self.draws += 1
            finally:
                meshes.forget_instances(buffer)
                buffer.release()
            ids.extend(entities)
        return ids

    # -- picking ------------------------------------------------------------------------------

    def pick(self, world: World, frame: FrameData, x: int, y: int) -> int | None:
        """The entity drawn at pixel (x, y) of the frame (pixels from the top-left corner, the
        renderer's output size) seen as `frame` saw it, or None for the background."""
        width, height = self.renderer.size
        if not (0 <= x < width and 0 <= y < height):
            return None
        ctx = self.ctx
        ids_texture = ctx.texture((width, height), 1, dtype="u4")
        depth = ctx.depth_renderbuffer((width, height))
        fbo = ctx.framebuffer(color_attachments=[ids_texture], depth_attachment=depth)
        program = self.renderer.shaders.program(VERTEX, PICK)
        self.draws = 0
        try:
            fbo.use()
            ctx.viewport = (0, 0, width, height)
            fbo.clear(depth=1.0)
            ctx.enable_only(moderngl.DEPTH_TEST)
            ctx.depth_func = "<"
            set_uniform(program, "u_view_projection", frame.view_projection)
            entities = self._draw(program, self._groups(world))
            ctx.enable_only(moderngl.NOTHING)
            data = fbo.read(viewport=(x, height - 1 - y, 1, 1), components=1, dtype="u4")
            picked = int(np.frombuffer(data, dtype=np.uint32)[0])
        finally:
            fbo.release()
            depth.release()
            ids_texture.release()
        if 1 <= picked <= len(entities):
            return entities[picked - 1]
        return None

    # -- outline ------------------------------------------------------------------------------

    def outline(self, world: World, frame: FrameData, entity: int, target: moderngl.Framebuffer) -> int:
        """Blend the outline of `entity` (and its descendants) over `target` (the frame's size);
        returns how many mask pixels it covers (0: nothing of it is drawn)."""
        width, height = self.renderer.size
        ctx = self.ctx
        if self._mask is None or self._mask.size != (width, height):
            for obj in (self._mask_fbo, self._mask):
                if obj is not None:
                    obj.release()
            self._mask = ctx.texture((width, height), 1, dtype="f1")
            self._mask.filter = (moderngl.NEAREST, moderngl.NEAREST)
            self._mask_fbo = ctx.framebuffer(color_attachments=[self._mask])
        assert self._mask_fbo is not None
        program = self.renderer.shaders.program(VERTEX, MASK)
        self._mask_fbo.use()
        ctx.viewport = (0, 0, width, height)
        self._mask_fbo.clear(0.0)
        ctx.enable_only(moderngl.NOTHING)
        set_uniform(program, "u_view_projection", frame.view_projection)
        self._draw(program, self._groups(world, only=entity))
        outline = self.renderer.shaders.program(OUTLINE_VERTEX, OUTLINE, {"OUTLINE_WIDTH": OUTLINE_WIDTH})
        if self._outline_vao is None or self._outline_vao[0] is not outline:
            if self._outline_vao is not None:
                self._outline_vao[1].release()
            self._outline_vao = (outline, ctx.vertex_array(outline, []))
        target.use()
        ctx.viewport = (0, 0, *target.size)
        self._mask.use(0)
        set_uniform(outline, "u_mask", 0)
        set_uniform(outline, "u_color", OUTLINE_COLOR)
        set_uniform(outline, "u_fill", FILL)
        ctx.enable_only(moderngl.BLEND)
        ctx.blend_func = moderngl.SRC_ALPHA, moderngl.ONE_MINUS_SRC_ALPHA
        try:
            self._outline_vao[1].render(moderngl.TRIANGLES, vertices=3)
        finally:
            ctx.enable_only(moderngl.NOTHING)
        return 1

    def mask_pixels(self) -> np.ndarray:
        """(H, W) bool: the last outline's mask, row 0 at the top (for tests)."""
        if self._mask is None:
            return np.zeros((0, 0), bool)
        width, height = self._mask.size
        data = np.frombuffer(self._mask.read(alignment=1), dtype=np.uint8).reshape(height, width)
        return data[::-1] > 127

    def release(self) -> None:
        for obj in (self._mask_fbo, self._mask):
            if obj is not None:
                obj.release()
        if self._outline_vao is not None:
            self._outline_vao[1].release()
        self._mask = self._mask_fbo = None
        self._outline_vao = None
