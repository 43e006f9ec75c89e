"""Local shadows pass (raster): depth maps of the local lights that cast shadows, in one atlas.

Each frame the pass picks at most ``Lights.shadows`` of FrameData.local_lights (:func:`shadowed`):
those with ``engine:light:shadows = true`` first, none with ``false``, the rest by how bright they
are where the camera is (their luminous intensity over the squared distance to the camera). A spot
(a shaped light whose cone is at most :data:`SPOT_MAX_ANGLE`) gets one perspective map looking down
its axis over its cone; any other light a cube of six perspective maps along the world axes
(+X, -X, +Y, -Y, +Z, -Z), each a little wider than 90 degrees so that the filter's taps near a
face's edge stay inside its tile. The maps are tiles of ``Lights.shadow_resolution`` texels in one
depth atlas; their near plane is the light's own size (what is inside the light does not shadow
it) and their far plane its reach. Each tile is drawn, depth only, with the draws whose world box
meets the light's reach (shadows.draw_depth, back faces too).

A light's tiles are kept from the last frame while nothing they see has changed: the light's
matrices, the tile size, the shadow shaders, and the draws (mesh, version, matrices, instances)
whose boxes meet its reach (:attr:`LocalShadowPass.redrawn` lists the lights redrawn this frame).
A light keeps its tiles as long as it stays shadowed.

The pass publishes :data:`LOCAL_SHADOWS` (:class:`LocalShadowMaps`): the atlas, a storage buffer of
one world -> clip matrix and its (tan of the half field of view, near, far) per tile, and each
shadowed light's first tile and tile count, which the lights pass writes into the packed light
(shaders/lights/lights.glsl) and the lighting pass reads through shaders/lights/shadow.glsl.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field

import moderngl
import numpy as np

from engine.components.effects import Lights
from engine.render import gbuffer, shadows
from engine.render.frame import Draw, FrameData, LocalLightData, perspective
from engine.render.passes import Pass, RenderContext

log = logging.getLogger(__name__)

#: Published when some local light casts shadows (:class:`LocalShadowMaps`).
LOCAL_SHADOWS = "lights.shadows"
#: Largest cone half-angle (degrees) drawn as one perspective map; wider: a cube.
SPOT_MAX_ANGLE = 60.0
#: Largest atlas edge, texels: beyond, the tiles shrink to fit (a warning says so).
MAX_ATLAS = 8192
#: The cube faces: (direction looked along, up).
CUBE_FACES = (
    ((1.0, 0.0, 0.0), (0.0, -1.0, 0.0)), ((-1.0, 0.0, 0.0), (0.0, -1.0, 0.0)),
    ((0.0, 1.0, 0.0), (0.0, 0.0, 1.0)), ((0.0, -1.0, 0.0), (0.0, 0.0, -1.0)),
    ((0.0, 0.0, 1.0), (0.0, -1.0, 0.0)), ((0.0, 0.0, -1.0), (0.0, -1.0, 0.0)),
)
# Rec. 709 luminance weights (ITU-R BT.709).
_LUMA = np.array([0.2126, 0.7152, 0.0722])


@dataclass(slots=True)
class Face:
    """One map: world -> clip `matrix` (4, 4), the tan of its half field of view, near and far (m)."""

    matrix: np.ndarray
    tan_half: float
    near: float
    far: float


@dataclass(slots=True, eq=False)
class LocalShadowMaps:
    """What the lights and lighting passes read (see the module docstring). tiles: index in
    FrameData.local_lights -> (first tile, tile count). grid: tiles per atlas side; resolution:
    texels per tile edge. buffer: per tile, a mat4 and a vec4 (tan_half, near, far, 0), std430."""

    atlas: moderngl.Texture
    buffer: moderngl.Buffer
    grid: int
    resolution: int
    bias: float
    tiles: dict[int, tuple[int, int]] = field(default_factory=dict)

    def bind(self) -> None:
        self.buffer.bind_to_storage_buffer(7)

    def uniforms(self) -> dict[str, object]:
        return {"u_local_shadow_grid": (float(self.grid), float(self.resolution)), "u_local_shadow_bias": self.bias}


def light_radius(light: LocalLightData) -> float:
    """Metres from the light's centre to the farthest point of its emitter."""
    a, b, _c = (float(v) for v in light.size)
    return {"point": 0.0, "sphere": a, "rect": math.hypot(a, b), "disk": a, "cylinder": math.hypot(a, b)}[light.shape]


def is_spot(light: LocalLightData) -> bool:
    return light.cone is not None and light.cone[0] >= math.cos(math.radians(SPOT_MAX_ANGLE))


def shadowed(lights: list[LocalLightData], camera: np.ndarray, budget: int) -> list[int]:
    """Indices into `lights` of those that cast shadows (see the module docstring), at most `budget`."""
    if budget <= 0:
        return []
    forced = [i for i, light in enumerate(lights) if light.shadows is True]
    scored = []
    for i, light in enumerate(lights):
        if light.shadows is None:
            a, b, _c = (float(v) for v in light.size)
            area = {"point": 1.0, "sphere": math.pi * a * a, "rect": 4.0 * a * b, "disk": math.pi * a * a,
                    "cylinder": 4.0 * a * b}[light.shape]
            distance = max(float(np.linalg.norm(np.asarray(light.position) - camera)) - light_radius(light), 0.1)
            scored.append((-float(_LUMA @ np.asarray(light.radiance)) * area / (distance * distance), i))
    scored.sort()
    return (forced + [i for _, i in scored])[:budget]


def look(eye: np.ndarray, forward: np.ndarray, up: np.ndarray) -> np.ndarray:
    """(4, 4) world -> view of a camera at `eye` looking along `forward` (it looks down its -Z)."""
    f = forward / np.linalg.norm(forward)
    x = np.cross(f, up)
    if float(np.linalg.norm(x)) < 1e-6:
        x = np.cross(f, np.array([1.0, 0.0, 0.0]) if abs(f[0]) < 0.9 else np.array([0.0, 0.0, 1.0]))
    x /= np.linalg.norm(x)
    y = np.cross(x, f)
    view = np.eye(4)
    view[0, :3], view[1, :3], view[2, :3] = x, y, -f
    view[:3, 3] = -view[:3, :3] @ eye
    return view


def faces(light: LocalLightData, reach: float, resolution: int, margin: float) -> list[Face]:
    """The maps of `light`: one for a spot, six for the rest, each wider than its cone or its 90
    degrees by `margin` texels on every side."""
    near = max(light_radius(light), reach * 1e-4, 1e-3)
    far = max(reach, near * 2.0)
    eye = np.asarray(light.position, dtype=np.float64)
    widen = 1.0 / (1.0 - 2.0 * margin / resolution)
    if is_spot(light):
        assert light.cone is not None
        tan_half = math.tan(math.acos(min(max(light.cone[0], -1.0), 1.0))) * widen
        axes = np.asarray(light.axes, dtype=np.float64)
        views = [look(eye, -axes[:, 2], axes[:, 1])]
    else:
        tan_half = widen
        views = [look(eye, np.array(f), np.array(u)) for f, u in CUBE_FACES]
    projection = perspective(2.0 * math.atan(tan_half), 1.0, near, far)
    return [Face(projection @ view, tan_half, near, far) for view in views]


def meets_sphere(box: np.ndarray, center: np.ndarray, radius: float) -> bool:
    """Whether world box `box` (2, 3) meets the sphere."""
    closest = np.clip(center, box[0], box[1])
    return float(np.sum((center - closest) ** 2)) <= radius * radius


class LocalShadowPass(Pass):
    """Draws the local lights' shadow maps (see the module docstring)."""

    name = "local_shadows"
    settings = Lights
    writes = (LOCAL_SHADOWS,)

    def __init__(self, gpu: RenderContext) -> None:
        super().__init__(gpu)
        self.meshes = gpu.meshes
        self.instances = gpu.instances
        self.binder = gbuffer.MaterialBinder(gpu.textures)
        #: This frame's maps, or None when no local light casts shadows.
        self.maps: LocalShadowMaps | None = None
        #: Keep a light's tiles while nothing it sees changed.
        self.cache = True
        #: The keys (LocalLightData.key, or index) of the lights whose tiles this frame drew.
        self.redrawn: list[str] = []
        self._atlas: moderngl.Texture | None = None
        self._fbo: moderngl.Framebuffer | None = None
        self._buffer: moderngl.Buffer | None = None
        #: light key -> (first tile, count, what its tiles were drawn from)
        self._slots: dict[str, tuple[int, int, bytes]] = {}
        self._warned_size = False

    def run(self, frame: FrameData) -> None:
        from engine.render.lights import reach

        self.maps = None
        self.redrawn = []
        settings = self.settings_of(frame)
        camera = np.asarray(frame.camera_position, dtype=np.float64)
        chosen = shadowed(frame.local_lights, camera, int(settings.shadows))
        if not chosen:
            self._slots.clear()
            return
        grid = math.ceil(math.sqrt(6 * int(settings.shadows)))
        resolution = int(settings.shadow_resolution)
        if grid * resolution > MAX_ATLAS:
            resolution = MAX_ATLAS // grid
            if not self._warned_size:
                log.warning("local shadow atlas: %d lights x 6 maps of %d texels exceed %d texels a side; maps of "
                            "%d texels instead", settings.shadows, settings.shadow_resolution, MAX_ATLAS, resolution)
                self._warned_size = True
        atlas = self._atlas_for(grid * resolution)
        margin = float(settings.shadow_bias) + 0.5 * (int(settings.shadow_filter) + 1) + 2.0
        boxes = shadows.draws_bounds(frame.draws, self.meshes, self.instances)
        signatures = [shadows.draw_signature(draw) for draw in frame.draws]
        shader_key = self.shaders.digest(shadows.depth_sources()).encode()

        plans: list[tuple[int, str, list[Face], float]] = []
        for index in chosen:
            light = frame.local_lights[index]
            r = reach(light, float(settings.threshold))
            plans.append((index, light.key or f"#{index}", faces(light, r, resolution, margin), r))
        # Tiles: a light keeps its own while it stays shadowed with as many faces.
        wanted = {key: len(light_faces) for _, key, light_faces, _ in plans}
        self._slots = {k: v for k, v in self._slots.items() if wanted.get(k) == v[1] and v[0] + v[1] <= grid * grid}
        used = {t for first, count, _ in self._slots.values() for t in range(first, first + count)}
        tiles: dict[int, tuple[int, int]] = {}
        matrices = np.zeros((grid * grid, 20), dtype=np.float32)
        assert self._fbo is not None
        self._fbo.use()
        for index, key, light_faces, r in plans:
            found = self._slots.get(key)
            if found is None:
                first = _free_run(used, len(light_faces), grid * grid)
                if first is None:
                    continue
                used.update(range(first, first + len(light_faces)))
                drawn_from = b""
            else:
                first, _count, drawn_from = found
            center = np.asarray(frame.local_lights[index].position, dtype=np.float64)
            seen = [i for i, box in enumerate(boxes) if box is not None and meets_sphere(box, center, r)]
            key_bytes = b"|".join([repr((resolution, grid, shader_key)).encode()]
                                  + [f.matrix.astype(np.float64).tobytes() for f in light_faces]
                                  + sorted(signatures[i] for i in seen))
            for k, face in enumerate(light_faces):
                matrices[first + k, :16] = face.matrix.T.reshape(-1)  # column-major for GLSL
                matrices[first + k, 16:19] = (face.tan_half, face.near, face.far)
            tiles[index] = (first, len(light_faces))
            if self.cache and key_bytes == drawn_from:
                self._slots[key] = (first, len(light_faces), drawn_from)
                continue
            self._draw_light(frame, light_faces, first, grid, resolution, [frame.draws[i] for i in seen])
            self._slots[key] = (first, len(light_faces), key_bytes)
            self.redrawn.append(key)
        buffer = self._buffer_for(matrices.nbytes)
        buffer.write(matrices.tobytes())
        self.maps = LocalShadowMaps(atlas, buffer, grid, resolution, float(settings.shadow_bias), tiles)
        self.publish(LOCAL_SHADOWS, self.maps)

    def _draw_light(self, frame: FrameData, light_faces: list[Face], first: int, grid: int, resolution: int,
                    draws: list[Draw]) -> None:
        ctx = self.ctx
        assert self._fbo is not None
        ctx.enable_only(moderngl.DEPTH_TEST)
        ctx.depth_func = "<="
        try:
            for k, face in enumerate(light_faces):
                tile = first + k
                origin = ((tile % grid) * resolution, (tile // grid) * resolution)
                ctx.viewport = (*origin, resolution, resolution)
                self._fbo.scissor = (*origin, resolution, resolution)
                self._fbo.clear(depth=1.0)
                for draw in draws:
                    shadows.draw_depth(self.gpu, self.binder, frame, draw, face.matrix)
        finally:
            self._fbo.scissor = None  # type: ignore[assignment]  # None: scissor test off (moderngl)
            ctx.enable_only(moderngl.NOTHING)
            ctx.depth_func = "<"

    def _atlas_for(self, edge: int) -> moderngl.Texture:
        if self._atlas is None or self._atlas.size != (edge, edge):
            self._release_atlas()
            self._atlas, self._fbo = shadows.depth_atlas(self.ctx, edge)
            self._slots.clear()  # a new atlas holds nothing yet
        return self._atlas

    def _buffer_for(self, size: int) -> moderngl.Buffer:
        if self._buffer is None or self._buffer.size < size:
            if self._buffer is not None:
                self._buffer.release()
            self._buffer = self.ctx.buffer(reserve=max(size, 80))
        return self._buffer

    def _release_atlas(self) -> None:
        if self._fbo is not None:
            self._fbo.release()
            self._fbo = None
        if self._atlas is not None:
            self._atlas.release()
            self._atlas = None

    def release(self) -> None:
        self._release_atlas()
        if self._buffer is not None:
            self._buffer.release()
            self._buffer = None
        self._slots.clear()
        self.maps = None


def _free_run(used: set[int], count: int, total: int) -> int | None:
    """The first tile of `count` free consecutive tiles, or None."""
    run = 0
    for tile in range(total):
        run = 0 if tile in used else run + 1
        if run == count:
            return tile - count + 1
    return None
