"""Shadow pass (raster): cascaded shadow maps of the brightest directional light.

With the camera's :class:`~engine.components.effects.Shadows` settings, the brightest
DirectionalLight (Rec. 709 luminance of its radiance) casts shadows. The view frustum from the near
plane to the shadow distance, ``min(max_distance, far, the farthest corner of what is drawn)``, is
split into cascades by the practical split scheme (Zhang et al. 2006, "Parallel-Split Shadow Maps
for Large-scale Virtual Environments": ``lambda * log + (1 - lambda) * uniform``). Each cascade:

* is bounded by the sphere enclosing its slice of the frustum, whose size does not change as the
  camera turns, and whose centre is snapped to whole shadow-map texels in light space, so that the
  shadow's edges do not crawl as the camera moves (Valient 2008, "Stable Rendering of Cascaded
  Shadow Maps", ShaderX6);
* is an orthographic view along the light whose depth range covers everything drawn between the
  light and the far side of the sphere (casters outside the camera's view still cast);
* is rendered, depth only, with every draw whose light-space box meets the tile and reaches the
  slice's receivers (back faces too: a plane casts from either side), into one tile of a 2 x 2
  atlas (one tile for one cascade).

When nothing that shapes the atlas changed since the last frame (the settings, the light, the
cascades' matrices -- which stay put while the camera does, thanks to the snapping --, the
shadow shaders' sources, and every draw's mesh, version, matrices and instances), the atlas is kept
as it is and nothing is drawn (:attr:`ShadowPass.reused`; set :attr:`ShadowPass.cache` False to
redraw every frame). When only
some draws changed (moved, added, removed, edited) and the cascades did not, only the part of each
tile that their old and new boxes cover is redrawn: that rectangle (a texel wider on each side) is
cleared, and every caster that reaches it is drawn again with the scissor on it. The depth test
keeps the nearest depth whatever the order of the draws, so the atlas comes out exactly as a
redraw of everything would make it (:attr:`ShadowPass.updated` lists the rectangles).

The lighting pass reads :attr:`ShadowPass.maps` (shaders/shadows/lookup.glsl): it picks the first
cascade holding the pixel, applies the normal-offset and depth biases, and filters with PCF.
Shadows fade out over the last 10 % of ``max_distance`` when it, not the scene, ends them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import moderngl
import numpy as np

from engine.components.effects import Shadows
from engine.render import gbuffer
from engine.render.frame import Draw, FrameData, LightData
from engine.render.meshes import InstanceCache, MeshCache
from engine.render.passes import Pass, RenderContext
from engine.render.shaders import DefineValue
from engine.render.uniforms import set_uniform
from engine.settings import defines as settings_defines

VERTEX = "shadows/shadow.vert"
FRAGMENT = "shadows/shadow.frag"
#: Published when the frame's shadowed light has maps (:class:`ShadowMaps`), with their defines.
MAPS = "shadows.maps"
#: The lookup's defines when nothing is shadowed (shaders/shadows/lookup.glsl not included).
NO_SHADOWS: dict[str, DefineValue] = {"SHADOW_CASCADES": 0, "SHADOW_TILES": 1, "FILTER_SIZE": 1}
#: Fraction of max_distance over which shadows fade out at its end.
FADE = 0.1
#: A view distance beyond any scene: "no fade" (finite, so that the shader's arithmetic stays finite).
NO_FADE = 1e30
# Rec. 709 luminance weights (ITU-R BT.709), to pick the brightest light.
_LUMA = np.array([0.2126, 0.7152, 0.0722])


def tiles(cascades: int) -> int:
    """Tiles per side of the atlas of `cascades` cascades."""
    return 1 if cascades == 1 else 2


def defines(settings: Shadows | None) -> dict[str, DefineValue]:
    """The #defines shaders/shadows/lookup.glsl is compiled with (SHADOW_CASCADES 0: no shadows)."""
    if settings is None:
        return dict(NO_SHADOWS)
    return {**settings_defines(settings), "SHADOW_TILES": tiles(settings.cascades)}


def margin_texels(settings: Shadows) -> float:
    """Texels kept free around a cascade's bounding sphere: what the normal offset and the filter
    reach beyond the point (shaders/shadows/lookup.glsl), plus one for the texel snapping."""
    return float(settings.normal_bias) + float(settings.depth_bias) + settings.filter_size + 2.0


def caster(lights: list[LightData]) -> int | None:
    """Index in `lights` of the light that casts shadows (the brightest; the first of equals), or None."""
    if not lights:
        return None
    luminance = [float(_LUMA @ np.asarray(light.radiance, dtype=float)) for light in lights]
    return int(np.argmax(luminance))


def split_distances(near: float, far: float, cascades: int, blend: float) -> np.ndarray:
    """(cascades + 1,) view distances bounding the cascades, from `near` to `far` (Zhang 2006)."""
    i = np.arange(cascades + 1) / cascades
    log = near * (far / near) ** i
    uniform = near + (far - near) * i
    out = blend * log + (1.0 - blend) * uniform
    out[0], out[-1] = near, far
    return out


def slice_sphere(d0: float, d1: float, tan_x: float, tan_y: float) -> tuple[float, float]:
    """(distance of the centre along the view axis, radius) of the smallest sphere holding the
    frustum slice between view distances d0 and d1 (half-angle tangents tan_x, tan_y).

    The centre is where the near and far corners are equally far: with k2 = tan_x^2 + tan_y^2,
    z = (d0 + d1)(1 + k2) / 2, kept within [d0, d1]. It depends only on the slice's shape, so the
    sphere neither grows nor shrinks as the camera turns."""
    k2 = tan_x * tan_x + tan_y * tan_y
    z = min(max(0.5 * (d0 + d1) * (1.0 + k2), d0), d1)
    radius = math.sqrt(max((d1 - z) ** 2 + d1 * d1 * k2, (z - d0) ** 2 + d0 * d0 * k2))
    return z, radius


def light_basis(direction: np.ndarray) -> np.ndarray:
    """(3, 3) rows x, y, z of the light's frame: z toward the light, x and y across it."""
    z = np.asarray(direction, dtype=float)
    z = z / np.linalg.norm(z)
    up = np.array([0.0, 1.0, 0.0]) if abs(z[1]) < 0.99 else np.array([1.0, 0.0, 0.0])
    x = np.cross(up, z)
    x /= np.linalg.norm(x)
    return np.stack([x, np.cross(z, x), z])


@dataclass(slots=True)
class Cascade:
    """One cascade. to_tile: (4, 4) world -> tile coordinates [0, 1]^3 (depth 0 at the light side).
    texel: metres per texel. depth_range: metres between depth 0 and 1. center, radius: the
    bounding sphere in world space (metres). far: view distance where it ends."""

    to_tile: np.ndarray
    texel: float
    depth_range: float
    center: np.ndarray
    radius: float
    far: float


@dataclass(slots=True, eq=False)
class ShadowMaps:
    """What the lighting pass reads. light: index in FrameData.lights of the shadowed light.
    atlas: the depth atlas (compare mode on). fade: (start, end) view distances of the fade out."""

    light: int
    atlas: moderngl.Texture
    settings: Shadows
    cascades: list[Cascade] = field(default_factory=list)
    fade: tuple[float, float] = (NO_FADE, NO_FADE)

    def uniforms(self) -> dict[str, object]:
        """The lookup's uniforms (shaders/shadows/lookup.glsl), by name, for the reader's program."""
        count = self.settings.cascades
        matrices = np.tile(np.eye(4), (count, 1, 1))
        splits = np.full(count, -1.0)  # a cascade that was not fitted (nothing drawn) holds nothing
        texels = np.ones(count)
        for i, c in enumerate(self.cascades[:count]):
            matrices[i] = c.to_tile
            splits[i] = c.far
            texels[i] = c.texel
        return {
            "u_shadow_matrix": matrices.transpose(0, 2, 1),  # (C, 4, 4): GL's column-major
            "u_shadow_split": splits,
            "u_shadow_texel": texels,
            "u_shadow_texels": float(self.settings.resolution),
            "u_shadow_depth_bias": float(self.settings.depth_bias),
            "u_shadow_normal_bias": float(self.settings.normal_bias),
            "u_shadow_fade": tuple(float(f) for f in self.fade),
        }


def scene_bounds(draws: list[Draw], meshes: MeshCache, instances: InstanceCache) -> np.ndarray | None:
    """(2, 3) world box of everything drawn, or None when nothing is."""
    return union(draws_bounds(draws, meshes, instances))


def draws_bounds(draws: list[Draw], meshes: MeshCache, instances: InstanceCache) -> list[np.ndarray | None]:
    """draw_bounds of every draw, the plain ones (one copy, not skinned) in one vectorised pass."""
    out: list[np.ndarray | None] = [None] * len(draws)
    plain: list[int] = []
    local: list[Any] = []
    for i, draw in enumerate(draws):
        if draw.instances is not None or draw.skin is not None:
            out[i] = draw_bounds(draw, meshes, instances)
            continue
        gpu = meshes.get(draw.mesh_key, draw.mesh)
        if gpu.count:
            plain.append(i)
            local.append(gpu.bounds)
    if plain:
        boxes = np.asarray(local, dtype=np.float64)  # (N, 2, 3) object space
        corners = boxes[:, _CORNER_PICK, np.arange(3)]  # (N, 8, 3)
        worlds = np.stack([draws[i].world for i in plain])
        world = np.einsum("nij,nkj->nki", worlds[:, :3, :3], corners) + worlds[:, None, :3, 3]
        lo, hi = world.min(axis=1), world.max(axis=1)
        for k, i in enumerate(plain):
            out[i] = np.stack([lo[k], hi[k]])
    return out


def union(boxes: list[np.ndarray | None]) -> np.ndarray | None:
    """(2, 3) world box holding every box of `boxes` (None: an empty one), or None when all are."""
    kept = [box for box in boxes if box is not None]
    if not kept:
        return None
    stack = np.stack(kept)
    return np.stack([stack[:, 0].min(axis=0), stack[:, 1].max(axis=0)])


def draw_bounds(draw: Draw, meshes: MeshCache, instances: InstanceCache) -> np.ndarray | None:
    """(2, 3) world box of one draw (a conservative one for instances), or None when empty."""
    gpu = meshes.get(draw.mesh_key, draw.mesh)
    if gpu.count == 0:
        return None
    lo, hi = gpu.bounds
    if draw.skin is not None and draw.instances is None:
        lo, hi = np.asarray(draw.skin.bounds, dtype=np.float64)  # the posed mesh, in skeleton space
    if draw.instances is None:
        corners = np.array([[x, y, z, 1.0] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
        world = corners @ draw.world.T
        return np.stack([world[:, :3].min(axis=0), world[:, :3].max(axis=0)])
    batch = instances.get(draw.instance_key, draw.instances, draw.instance_version)
    if batch.count == 0:
        return None
    reach = batch.max_scale * float(np.abs(np.stack([lo, hi])).max()) * math.sqrt(3.0)
    origins = np.concatenate([batch.origins, np.ones((batch.count, 1))], axis=1) @ draw.world.T
    scale = float(np.sqrt((draw.world[:3, :3] ** 2).sum(axis=0)).max())
    return np.stack([origins[:, :3].min(axis=0) - reach * scale, origins[:, :3].max(axis=0) + reach * scale])


#: The 8 corners of a box as picks of its (2, 3) rows: corner c takes box[_CORNER_PICK[c, k], k].
_CORNER_PICK = np.array([[x, y, z] for x in (0, 1) for y in (0, 1) for z in (0, 1)])


def tile_extents(boxes: np.ndarray, to_tile: np.ndarray) -> np.ndarray:
    """(N, 2, 3) boxes in tile coordinates of the world boxes `boxes` (N, 2, 3), all at once (what
    tile_extent does for one)."""
    corners = boxes[:, _CORNER_PICK, np.arange(3)]  # (N, 8, 3)
    tile = corners @ to_tile[:3, :3].T + to_tile[:3, 3]
    return np.stack([tile.min(axis=1), tile.max(axis=1)], axis=1)


def tile_extent(box: np.ndarray, to_tile: np.ndarray) -> np.ndarray:
    """(2, 3) box in tile coordinates of world box `box` (2, 3): its corners through `to_tile`."""
    corners = np.array([[x, y, z, 1.0] for x in box[:, 0] for y in box[:, 1] for z in box[:, 2]])
    tile = corners @ to_tile.T
    return np.stack([tile[:, :3].min(axis=0), tile[:, :3].max(axis=0)])


def casts_into(box: np.ndarray, to_tile: np.ndarray) -> bool:
    """Whether a draw with world box `box` (2, 3) can cast into the tile of `to_tile`: its box, in
    tile coordinates, overlaps the tile across the light and reaches depths <= 1 (not wholly beyond
    the farthest receiver). Depths < 0 (between the light and the tile's nearest caster) cannot
    happen: depth 0 is set by the scene's box."""
    lo, hi = tile_extent(box, to_tile)
    return bool(hi[0] >= 0.0 and lo[0] <= 1.0 and hi[1] >= 0.0 and lo[1] <= 1.0 and lo[2] <= 1.0)


def dirty_rect(boxes: list[np.ndarray], to_tile: np.ndarray, res: int) -> tuple[int, int, int, int] | None:
    """(x, y, width, height) in texels of one `res`-texel tile covering the world boxes `boxes` that
    cast into it, a texel wider on each side (rasterisation reaches a pixel whose centre a triangle
    covers), or None when none does."""
    lo, hi = np.full(2, np.inf), np.full(2, -np.inf)
    for box in boxes:
        if casts_into(box, to_tile):
            extent = tile_extent(box, to_tile)
            lo, hi = np.minimum(lo, extent[0, :2]), np.maximum(hi, extent[1, :2])
    if not np.all(np.isfinite(lo)):
        return None
    x0, y0 = (max(0, math.floor(v * res) - 1) for v in lo)
    x1, y1 = (min(res, math.ceil(v * res) + 1) for v in hi)
    if x1 <= x0 or y1 <= y0:
        return None
    return x0, y0, x1 - x0, y1 - y0


def _changed(drawn: dict[bytes, list[np.ndarray | None]], signatures: list[bytes],
             boxes: list[np.ndarray | None]) -> list[np.ndarray | None]:
    """The world boxes of the draws new this frame (`signatures`, `boxes`) and of those of the last
    (`drawn`: signature -> boxes) gone since: a moved draw is both, its old box and its new one."""
    gone = {signature: list(old) for signature, old in drawn.items()}
    new: list[np.ndarray | None] = []
    for signature, box in zip(signatures, boxes, strict=True):
        if gone.get(signature):
            gone[signature].pop()  # the same draw as last frame's
        else:
            new.append(box)
    return new + [box for old in gone.values() for box in old]


class ShadowPass(Pass):
    """Renders the shadow atlas of the frame's shadowed light (nothing with shadows off)."""

    name = "shadows"
    settings = Shadows
    writes = (MAPS,)

    def __init__(self, gpu: RenderContext) -> None:
        super().__init__(gpu)
        self.meshes = gpu.meshes
        self.instances = gpu.instances
        self.binder = gbuffer.MaterialBinder(gpu.textures)
        #: This frame's shadow maps, or None when nothing casts shadows.
        self.maps: ShadowMaps | None = None
        #: Keep the atlas of the last frame when nothing that shapes it changed.
        self.cache = True
        #: Whether this frame kept the last frame's atlas.
        self.reused = False
        #: The atlas rectangles this frame redrew, (x, y, width, height) in atlas texels (the whole
        #: atlas when everything was redrawn; empty when it was kept).
        self.updated: list[tuple[int, int, int, int]] = []
        self._atlas: moderngl.Texture | None = None
        self._fbo: moderngl.Framebuffer | None = None
        #: What the atlas was last drawn from: the part of the signature that is not the draws, and
        #: each draw's signature with its world box.
        self._frame_key: bytes | None = None
        self._drawn: dict[bytes, list[np.ndarray | None]] = {}

    def skip(self, frame: FrameData) -> None:
        self.maps = None
        self.reused = False
        self.updated = []
        self._frame_key = None

    def run(self, frame: FrameData) -> None:
        self.maps = None
        self.reused = False
        self.updated = []
        settings = self.settings_of(frame)
        index = caster(frame.lights)
        if index is None:
            self._frame_key = None
            return
        boxes = draws_bounds(frame.draws, self.meshes, self.instances)
        bounds = union(boxes)
        atlas = self._atlas_for(settings)
        maps = ShadowMaps(index, atlas, settings)
        self.maps = maps
        self.publish(MAPS, maps, **defines(settings))
        if bounds is not None:
            maps.cascades, maps.fade = self.fit(frame, frame.lights[index], settings, bounds)
        frame_key = self._frame_key_of(maps) + self.shaders.digest(self._sources()).encode()
        signatures = [self._draw_signature(draw) for draw in frame.draws]
        drawn = self._drawn
        self._drawn = {}
        for signature, box in zip(signatures, boxes, strict=True):
            self._drawn.setdefault(signature, []).append(box)
        changed = _changed(drawn, signatures, boxes) if self.cache and frame_key == self._frame_key else None
        if changed is not None and not changed:
            self.reused = True
            return
        self._fbo_use()
        assert self._fbo is not None
        if changed is not None:
            if maps.cascades:
                self._render(frame, maps, boxes, changed)
            return
        self._frame_key = frame_key
        self._fbo.clear(depth=1.0)
        self.updated = [(0, 0, *self._fbo.size)]
        if maps.cascades:
            self._render(frame, maps, boxes, None)

    @staticmethod
    def _frame_key_of(maps: ShadowMaps) -> bytes:
        """Bytes that change whenever the whole atlas must be redrawn: settings, atlas, cascades."""
        parts: list[bytes] = [repr((maps.settings, maps.atlas.glo)).encode()]
        parts += [np.ascontiguousarray(c.to_tile).tobytes() for c in maps.cascades]
        return b"|".join(parts)

    @staticmethod
    def _sources() -> list[tuple[str, dict[str, DefineValue]]]:
        return depth_sources()

    @staticmethod
    def _draw_signature(draw: Draw) -> bytes:
        return draw_signature(draw)

    def fit(
        self, frame: FrameData, light: LightData, settings: Shadows, bounds: np.ndarray
    ) -> tuple[list[Cascade], tuple[float, float]]:
        """The cascades of `light` for the frame's camera, and the fade range (view distances)."""
        corners = np.array([[x, y, z] for x in bounds[:, 0] for y in bounds[:, 1] for z in bounds[:, 2]])
        view_depth = -(np.concatenate([corners, np.ones((8, 1))], axis=1) @ frame.view.T)[:, 2]
        near = float(frame.near)
        # The receivers' view depths come back from the 24-bit depth buffer, a little off: a floor
        # seen straight down lies at the box's farthest corner, and about half of its pixels came
        # back beyond the last cascade, unshadowed. Padded by a thousandth and four depth steps.
        deepest = float(view_depth.max())
        scene_far = deepest * (1.0 + 1e-3) + deepest * deepest / max(near, 1e-9) * 2.0**-22
        far = min(float(settings.max_distance), float(frame.far), scene_far)
        fade = (NO_FADE, NO_FADE)
        if float(settings.max_distance) < min(float(frame.far), scene_far):
            fade = (far * (1.0 - FADE), far)
        if far <= near:
            return [], fade
        basis = light_basis(light.direction)
        in_light = corners @ basis.T  # (8, 3) scene corners in light space
        tan_x, tan_y = 1.0 / frame.projection[0, 0], 1.0 / frame.projection[1, 1]
        camera = np.linalg.inv(frame.view)
        forward = -camera[:3, 2] / np.linalg.norm(camera[:3, 2])
        eye = camera[:3, 3]
        splits = split_distances(near, far, settings.cascades, float(settings.split_lambda))
        res = int(settings.resolution)
        margin = min(margin_texels(settings), res / 4.0)
        out = []
        for i in range(settings.cascades):
            z, sphere = slice_sphere(float(splits[i]), float(splits[i + 1]), tan_x, tan_y)
            sphere = math.ceil(sphere * 16.0) / 16.0  # quantised: the texel size stays put as the camera moves
            radius = sphere / (1.0 - 2.0 * margin / res)  # the tile's half edge: the sphere and the margin
            center = eye + forward * z
            texel = 2.0 * radius / res
            c = basis @ center
            c[:2] = np.floor(c[:2] / texel) * texel  # snap to whole texels in light space
            # Depth 0: the drawn point nearest the light (every caster); 1: the farthest receiver.
            top = float(in_light[:, 2].max()) + texel
            bottom = min(max(float(in_light[:, 2].min()), c[2] - radius) - texel, top - texel)
            depth_range = top - bottom
            to_tile = np.eye(4)
            to_tile[0, :3] = basis[0] / (2.0 * radius)
            to_tile[0, 3] = 0.5 - c[0] / (2.0 * radius)
            to_tile[1, :3] = basis[1] / (2.0 * radius)
            to_tile[1, 3] = 0.5 - c[1] / (2.0 * radius)
            to_tile[2, :3] = -basis[2] / depth_range
            to_tile[2, 3] = top / depth_range
            world_center = basis.T @ c
            out.append(Cascade(to_tile, texel, depth_range, world_center, radius, float(splits[i + 1])))
        return out, fade

    def _atlas_for(self, settings: Shadows) -> moderngl.Texture:
        edge = settings.resolution * tiles(settings.cascades)
        if self._atlas is None or self._atlas.size != (edge, edge):
            self._release_atlas()
            self._atlas, self._fbo = depth_atlas(self.ctx, edge)
        return self._atlas

    def _fbo_use(self) -> None:
        assert self._fbo is not None
        self._fbo.use()
        self.ctx.viewport = (0, 0, *self._fbo.size)

    def _render(self, frame: FrameData, maps: ShadowMaps, boxes: list[np.ndarray | None],
                changed: list[np.ndarray | None] | None) -> None:
        """Draw the casters (world boxes `boxes`, one per draw) of every tile (`changed` None: the
        atlas was cleared), or only of the rectangles of each tile that the world boxes `changed`
        cover, cleared first."""
        ctx = self.ctx
        assert self._fbo is not None
        settings = maps.settings
        res = settings.resolution
        n = tiles(settings.cascades)
        to_clip = np.diag([2.0, 2.0, 2.0, 1.0])
        to_clip[:3, 3] = -1.0
        dirty = [b for b in changed if b is not None] if changed is not None else []
        present = [i for i, box in enumerate(boxes) if box is not None]
        stacked = np.stack([boxes[i] for i in present]) if present else np.zeros((0, 2, 3))  # type: ignore[misc]
        ctx.enable_only(moderngl.DEPTH_TEST)
        ctx.depth_func = "<="
        try:
            for i, cascade in enumerate(maps.cascades):
                origin = ((i % n) * res, (i // n) * res)
                ctx.viewport = (*origin, res, res)
                reach = None  # the whole tile
                if changed is not None:
                    rect = dirty_rect(dirty, cascade.to_tile, res)
                    if rect is None:
                        continue  # nothing that changed casts into this tile
                    x, y, w, h = rect
                    self._fbo.scissor = (origin[0] + x, origin[1] + y, w, h)
                    self._fbo.clear(depth=1.0)
                    self.updated.append((origin[0] + x, origin[1] + y, w, h))
                    reach = np.array([[x / res, y / res], [(x + w) / res, (y + h) / res]])
                projection = to_clip @ cascade.to_tile
                if not present:
                    continue
                lo, hi = np.moveaxis(tile_extents(stacked, cascade.to_tile), 1, 0)
                # casts_into, for every draw at once: overlaps the tile across the light, reaches depth <= 1
                casts = (hi[:, 0] >= 0.0) & (lo[:, 0] <= 1.0) & (hi[:, 1] >= 0.0) & (lo[:, 1] <= 1.0) & \
                    (lo[:, 2] <= 1.0)
                if reach is not None:  # casts into the tile, but into the rectangle redrawn?
                    casts &= ~((hi[:, :2] < reach[0]).any(axis=1) | (lo[:, :2] > reach[1]).any(axis=1))
                for k in np.flatnonzero(casts):
                    draw = frame.draws[present[k]]
                    self._draw(frame, draw, projection)
        finally:
            self._fbo.scissor = None  # type: ignore[assignment]  # None: scissor test off (moderngl)
            ctx.enable_only(moderngl.NOTHING)
            ctx.depth_func = "<"

    def _draw(self, frame: FrameData, draw: Draw, projection: np.ndarray) -> None:
        draw_depth(self.gpu, self.binder, frame, draw, projection)

    def _release_atlas(self) -> None:
        if self._fbo is not None:
            self._fbo.release()
            self._fbo = None
        if self._atlas is not None:
            self._atlas.release()
            self._atlas = None

    def release(self) -> None:
        self._release_atlas()
        self.maps = None


def draw_depth(gpu: RenderContext, binder: gbuffer.MaterialBinder, frame: FrameData, draw: Draw,
               projection: np.ndarray) -> None:
    """Draw the depth of `draw` through world -> clip `projection` (4, 4) into the bound
    framebuffer (shaders/shadows/shadow.vert); the local lights' shadows draw with it too. Each
    piece (GeomSubset) by its material: a transparent one casts nothing (gbuffer.is_transparent),
    a cut-out one is alpha-tested against its opacity (through `binder`), the rest are opaque.

    The binder binds a sampler object (mipmapped, repeating) with each opacity map, on the map's
    unit; it is unbound before returning, as the G-buffer pass does after its draws: left bound, it
    overrides the sampling state of whatever texture a later pass puts on that unit (the lighting
    pass's DFG table, which has no mipmaps, then reads as incomplete: 0, and the multi-scatter
    compensation 1 + f0 (1 / (scale + bias) - 1) made the direct specular lobe of every dielectric
    about 400 times too bright whenever a textured cut-out cast a shadow)."""
    gpu_mesh = gpu.meshes.get(draw.mesh_key, draw.mesh)
    if gpu_mesh.count == 0 or abs(float(np.linalg.det(draw.world[:3, :3]))) < 1e-30:
        return
    instanced = draw.instances is not None
    batch = None
    if instanced:
        assert draw.instances is not None
        batch = gpu.instances.get(draw.instance_key, draw.instances, draw.instance_version)
    skin, skinned = gbuffer.bind_skin(gpu.meshes, draw)
    cut_out = False
    try:
        for first, count, material in gbuffer.group_ranges(gpu_mesh, draw):
            if gbuffer.is_transparent(material, draw.mesh):
                continue
            defines: dict[str, DefineValue] = {"INSTANCED": instanced, **skinned}
            bound = None
            if float(material.opacity_threshold) > 0.0:
                cut_out = True
                bound = binder.bind(material, frame, ("opacity",))
                defines = {**gbuffer.defines(gpu_mesh.has_uvs, False, instanced, bound.layout, True), **defines}
            program = gpu.shaders.program(VERTEX, FRAGMENT, defines)
            set_uniform(program, "u_light_projection", projection)
            set_uniform(program, "u_model", draw.world)
            if bound is not None:
                bound.apply_opacity(program)
            if batch is None:
                vao = gpu_mesh.vertex_array(gpu.ctx, program, skin=skin)
                vao.render(moderngl.TRIANGLES, vertices=count, first=first)
                continue
            for buffer, n in ((batch.buffer, batch.positive), (batch.mirrored, batch.count - batch.positive)):
                if buffer is not None and n > 0:
                    vao = gpu_mesh.vertex_array(gpu.ctx, program, buffer)
                    vao.render(moderngl.TRIANGLES, vertices=count, first=first, instances=n)
    finally:
        if cut_out:  # the materials' sampler objects off their units (see above)
            gpu.ctx.clear_samplers(0, len(gbuffer.MAPS))


def depth_sources() -> list[tuple[str, dict[str, DefineValue]]]:
    """The stage files of the programs draw_depth draws with: a save of one redraws the maps (the
    skinned variant names shaders/common/skinning.glsl, which the others do not include)."""
    out: list[tuple[str, dict[str, DefineValue]]] = [
        (name, {"INSTANCED": instanced}) for instanced in (False, True) for name in (VERTEX, FRAGMENT)]
    return out + [(VERTEX, {"INSTANCED": False, "SKINNED": True, "SKIN_DUAL_QUATERNION": False})]


def draw_signature(draw: Draw) -> bytes:
    """Bytes that change whenever what `draw` casts would: its mesh (and version), instances,
    world matrix, its skin's pose (Skin.version: a skeleton that moved is a moved caster), and what
    of its materials decides where it casts (opacity, its threshold and texture, transmission)."""
    materials = [draw.material, *(draw.materials or [])]
    cut = [(m.opacity, m.opacity_threshold, m.transmission, m.textures.get("opacity")) for m in materials]
    skin = None if draw.skin is None else (draw.skin.key, id(draw.skin), draw.skin.version)
    key = repr((draw.mesh_key, id(draw.mesh), draw.mesh.version, draw.instance_key, id(draw.instances),
                draw.instance_version, cut, *(() if skin is None else (skin,)))).encode()
    return key + b"|" + np.ascontiguousarray(draw.world).tobytes()


def depth_atlas(ctx: moderngl.Context, edge: int) -> tuple[moderngl.Texture, moderngl.Framebuffer]:
    """A square depth texture of `edge` texels read with comparison (GL_LEQUAL) and bilinear
    filtering, as the PCF of shaders/shadows/pcf.glsl wants, and a framebuffer drawing into it."""
    atlas = ctx.depth_texture((edge, edge))
    atlas.compare_func = "<="
    atlas.filter = (moderngl.LINEAR, moderngl.LINEAR)
    atlas.repeat_x = False
    atlas.repeat_y = False
    return atlas, ctx.framebuffer(depth_attachment=atlas)
