"""RenderSystem: extracts a FrameData from the World and hands it to the Renderer.

Runs last in the frame, after TransformSystem has written the world matrices (it reads
``world.transforms.world_matrix(row)`` as current). The extraction is the only place the renderer's
view of the World is decided (Bevy's extract step):

* camera: ``world.active_camera``, else the first entity with a Camera; with none, nothing is drawn
  and the frame is the ambient sky of default Lighting settings;
* view = inverse of the camera's world matrix with its scale taken out (a centimetre scene's camera
  carries a 0.01 scale), so view space is in metres; projection from Camera with the output's
  aspect, the vertical field of view widened where needed so the camera's whole film aperture fits
  the output (USD's CameraUtilFit conform policy; Camera.aspect None: no widening);
* lights: every DirectionalLight, shining along its world -Z (so toward-light is its world +Z);
* draws: every visible MeshRenderer with a mesh in ``world.meshes`` (a missing key is skipped, with
  one warning per key; one with a Skin is a draw of its own carrying it, placed by its world matrix
  times ``Skin.skel_to_mesh``; entities sharing a mesh and materials are one instanced draw; still
  entities of one material that would each be a draw of their own are merged into one mesh in world
  space, engine/systems/batching.py), material ``world.materials[key]`` or the default material, and per-group
  materials (``MeshRenderer.materials``; a group without one, or with an unknown key, takes
  ``material``); every batch of every visible PointInstances, as one instanced draw;
* environment: the first (lowest entity id) Environment, its radiance color * intensity, turned by
  its entity's world rotation; with none, the camera's Lighting ambient is a uniform environment;
* settings: the camera's component of every settings type of the renderer's catalog
  (engine/settings.py), generically: an Effect that is absent or not enabled stays out of the frame
  (its pass does not run), an always-on type that is absent is there with its defaults. Each is
  checked against the schema first: a field that breaks its rule (a script may set anything) is
  drawn at its default, with one warning per field and value. Without a camera, the frame holds
  every type's defaults;
* history: the previous frame's view-projection when the last process() drew the same camera of
  the same World at the same size (else None: a camera cut or a resize, and SSR falls back to the
  environment for a frame). ``FrameData.cut`` is set when there is none, after :meth:`RenderSystem.cut`
  and when a script set ``Camera.cut`` (a teleport; the flag is cleared once drawn): TAA then starts
  again and the motion vectors are 0;
* motion: each draw's ``previous_world``, its entity's world matrix as the last process() drew it
  (from a copy of the TransformStore's matrices, taken when they changed; None for a row that
  another entity held then); instanced and skinned poses are kept by the renderer's caches;
* jitter: with TAA on (and not a raw view), the sub-pixel offset of the frame's index since the
  cut in TAA's sequence (engine/render/taa.py), index 0 unjittered.
"""

from __future__ import annotations

import dataclasses
import logging
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from engine.components.effects import TAA
from engine.components.render import (
    DEFAULT_MATERIAL,
    DRAW_EDITS,
    Camera,
    DirectionalLight,
    Environment,
    LocalLight,
    Material,
    MeshData,
    MeshRenderer,
    PointInstances,
    Skin,
)
from engine.components.transform import Transform, TransformStore
from engine.render import gbuffer, taa
from engine.render.frame import Draw, EnvironmentData, FrameData, LightData, LocalLightData, perspective
from engine.render.renderer import Renderer
from engine.settings import Effect, field_values
from engine.systems.batching import Candidate, StaticBatcher
from engine.world import World

log = logging.getLogger(__name__)

#: Entities sharing a mesh and its materials are drawn as one instanced draw from this many on.
BATCH_MIN = 2


@dataclass(slots=True)
class _Group:
    """Entities (their transform rows) drawing one mesh with the same materials (see _make_plan)."""

    key: str
    rows: np.ndarray
    mesh_key: str
    mesh: MeshData
    material: Material
    materials: list[Material] | None
    double_sided: bool


class RenderSystem:
    """Draws `world` with `renderer` once per process() call."""

    def __init__(self, renderer: Renderer) -> None:
        self.renderer = renderer
        self._warned_meshes: set[str] = set()
        #: batch key -> (instance matrices, version) of the automatic instanced draws
        self._batches: dict[str, tuple[np.ndarray, int]] = {}
        self._warned_textures: set[str] = set()
        self._warned_settings: set[tuple[str, str]] = set()
        #: id of a settings component -> (its field values when last checked, what is drawn for them)
        self._checked: dict[int, tuple[tuple[Any, ...], Any]] = {}
        #: The FrameData of the last process() call (for tools and tests).
        self.last_frame: FrameData | None = None
        # (id of the World, camera entity, output size, view-projection) of the last frame drawn.
        self._previous: tuple[int, int, tuple[int, int], np.ndarray] | None = None
        #: Merge the meshes of still entities that share a material (engine/systems/batching.py).
        self.static_batching = True
        self._batcher = StaticBatcher()
        self._batcher_world: int | None = None
        #: ((id of the World, DRAW_EDITS when made), instanced groups, skinned, candidates): _make_plan
        self._plan: tuple[Any, list[_Group], list[Any], list[Candidate]] | None = None
        self._plans = 0
        self._keys: tuple[Any, frozenset[str]] | None = None
        #: Frames drawn with TAA since the last cut (the next frame's index in the jitter sequence).
        self._taa_frames = 0
        # (id of the store, its version and row count when copied, affine (N, 12), entity (N,)): the
        # world matrices the last frame drew, for Draw.previous_world.
        self._drawn_rows: tuple[int, int, int, np.ndarray, np.ndarray] | None = None

    def process(self, world: World, dt: float) -> None:
        """Extract this frame from `world` and render it; `dt` (seconds) becomes FrameData.dt."""
        frame = self.extract(world)
        frame.dt = float(dt)
        self.last_frame = frame
        self.renderer.render(frame)
        camera_entity = self._camera(world)
        self._previous = (
            None if camera_entity is None else (id(world), camera_entity, self.renderer.size, frame.view_projection)
        )
        if camera_entity is not None:
            world.component(camera_entity, Camera).cut = False  # the cut is drawn
        self._taa_frames = (0 if frame.cut else self._taa_frames) + 1 if self._taa_active(frame) else 0
        store = world.transforms
        last = self._drawn_rows
        if last is None or last[:3] != (id(store), store.version, store.count):
            n = store.count
            self._drawn_rows = (id(store), store.version, n, store.affine[:n].copy(), store.entity[:n].copy())

    def _taa_active(self, frame: FrameData) -> bool:
        """Whether `frame` is resolved by TAA (on, and not a raw view)."""
        return frame.get(TAA) is not None and not self.renderer.view_of(frame).raw

    def _jitter(self, frame: FrameData) -> tuple[float, float]:
        """`frame`'s sub-pixel jitter (see the module docstring)."""
        settings = frame.get(TAA)
        if settings is None or not settings.jitter or not self._taa_active(frame):
            return (0.0, 0.0)
        return taa.jitter_offset(0 if frame.cut else self._taa_frames)

    def _previous_world(self, store: TransformStore, row: int) -> np.ndarray | None:
        """(4, 4) world matrix of `row` as the last frame drew it, or None when unknown (the row
        was another entity's, or did not exist)."""
        last = self._drawn_rows
        if last is None or last[0] != id(store) or row >= last[2] or last[4][row] != store.entity[row]:
            return None
        m = np.eye(4)
        m[:3, :] = last[3][row].reshape(3, 4)
        return m

    def cut(self) -> None:
        """A camera cut: the next frame uses no history of this one (SSR's reprojected frame, TAA's
        resolve, the motion vectors), as after a resize (a script sets ``Camera.cut`` instead). A
        sequence's frames are cut so that each is what a render of its time code alone gives,
        whichever process renders it."""
        self._previous = None

    def extract(self, world: World) -> FrameData:
        """The FrameData for `world` as it stands."""
        camera_entity = self._camera(world)
        if camera_entity is None:
            return FrameData(
                settings={type(s): s for s in self.renderer.catalog.defaults()},
                environment=self._environment(world),
                textures=world.textures,
                mesh_keys=frozenset(world.meshes),
            )
        component = world.component(camera_entity, Camera)
        camera = self._checked_camera(world, camera_entity, component)
        cam_world = rigid(world.transforms.world_matrix(world.component(camera_entity, Transform).row))
        width, height = self.renderer.size
        aspect = width / height
        # A cut (Camera.cut, a teleport) is a frame without a previous one, for every temporal pass.
        previous = None if component.cut else self._previous_view_projection(world, camera_entity)
        frame = FrameData(
            view=np.linalg.inv(cam_world),
            projection=perspective(fit_vertical_fov(camera, aspect), aspect, camera.near, camera.far),
            camera_position=cam_world[:3, 3].copy(),
            near=camera.near,
            far=camera.far,
            camera=camera,
            settings=self._settings(world, camera_entity),
            previous_view_projection=previous,
            lights=self._lights(world),
            local_lights=local_lights(world),
            draws=self._draws(world),
            environment=self._environment(world),
            textures=world.textures,
            mesh_keys=self._mesh_keys(world),
            cut=previous is None,
        )
        frame.jitter = self._jitter(frame)
        return frame

    def _checked_camera(self, world: World, camera_entity: int, camera: Camera) -> Camera:
        """`camera`, or a copy with the fields a projection or an exposure cannot use (a script may
        set anything) at their defaults, with one warning per field and value."""
        bad = [name for name, ok in camera_rules(camera) if not ok]
        if not bad:
            return camera
        defaults = Camera()
        if "near" in bad or "far" in bad:
            bad = sorted({*bad, "near", "far"})
        for name in bad:
            key = (f"Camera.{name}", repr(getattr(camera, name)))
            if key not in self._warned_settings:
                self._warned_settings.add(key)
                log.warning("%s: Camera.%s = %r cannot be drawn with; using %r", world.path_of(camera_entity), name,
                            getattr(camera, name), getattr(defaults, name))
        return dataclasses.replace(camera, **{name: getattr(defaults, name) for name in bad})

    def _settings(self, world: World, camera_entity: int) -> dict[type, Any]:
        """The camera's settings of every type the renderer's passes read (see the module docstring)."""
        out: dict[type, Any] = {}
        catalog = self.renderer.catalog
        previous, self._checked = self._checked, {}  # what this camera holds now, only
        for cls in catalog:
            found = world.try_component(camera_entity, cls)
            if found is None:
                if not issubclass(cls, Effect):
                    out[cls] = cls()
                continue
            if isinstance(found, Effect) and not found.enabled:
                continue
            out[cls] = self._checked_settings(world, camera_entity, found, previous)
        return out

    def _checked_settings(
        self, world: World, camera_entity: int, settings: Any, previous: dict[int, tuple[tuple[Any, ...], Any]]
    ) -> Any:
        """`settings`, or a copy with the fields that break their rule at their defaults (one
        warning per field and value); checked again only when a field changed since `previous`."""
        snapshot = field_values(settings)
        memo = previous.get(id(settings))
        if memo is not None and memo[0] == snapshot:
            self._checked[id(settings)] = memo
            return memo[1]
        checked, problems = self.renderer.catalog.repaired(settings)
        for problem in problems:
            key = (problem.field.label, repr(problem.value))
            if key not in self._warned_settings:
                self._warned_settings.add(key)
                log.warning("%s: %s; drawn with the default", world.path_of(camera_entity), problem.message)
        self._checked[id(settings)] = (snapshot, checked)
        return checked

    def _previous_view_projection(self, world: World, camera_entity: int) -> np.ndarray | None:
        """Last frame's (4, 4) world-to-clip if it drew this camera of `world` at this size, else None."""
        previous = self._previous
        if previous is None or previous[:3] != (id(world), camera_entity, self.renderer.size):
            return None
        return previous[3]

    @staticmethod
    def _camera(world: World) -> int | None:
        active = world.active_camera
        if active is not None and active in world and world.has_component(active, Camera):
            return active
        if active is not None:
            log.warning("world.active_camera %s is not a camera entity; using the first camera", active)
        cameras = [e for e, (_c, _t) in world.get_components(Camera, Transform)]
        return min(cameras) if cameras else None

    @staticmethod
    def _lights(world: World) -> list[LightData]:
        out = []
        for _entity, (light, transform) in world.get_components(DirectionalLight, Transform):
            z = world.transforms.world_matrix(transform.row)[:3, 2]
            length = float(np.linalg.norm(z))
            if length == 0.0 or not np.isfinite(length):
                continue
            radiance = np.asarray(light.color, dtype=float) * float(light.illuminance)
            out.append(LightData(direction=z / length, radiance=radiance, angle=float(light.angle)))
        return out

    def _environment(self, world: World) -> EnvironmentData | None:
        found = world.get_components(Environment, Transform)
        if not found:
            return None
        _entity, (env, transform) = min(found, key=lambda item: item[0])
        radiance = np.asarray(env.color, dtype=float) * float(env.intensity)
        rotation = rigid(world.transforms.world_matrix(transform.row))[:3, :3]
        texture = None
        if env.texture is not None:
            texture = world.textures.get(env.texture)
            if texture is None and env.texture not in self._warned_textures:
                log.warning("no texture %r in world %s: the environment is uniform", env.texture, world.name)
                self._warned_textures.add(env.texture)
        key = env.texture if texture is not None else None
        return EnvironmentData(key=key, texture=texture, radiance=radiance, from_world=rotation.T.copy())

    def _batch_version(self, key: str, matrices: np.ndarray) -> int:
        """A version for the instance matrices of batch `key`, bumped when they change (the GPU
        copy is re-uploaded only then)."""
        previous = self._batches.get(key)
        if previous is not None and previous[0].shape == matrices.shape and np.array_equal(previous[0], matrices):
            return previous[1]
        version = previous[1] + 1 if previous is not None else 0
        self._batches[key] = (matrices, version)
        return version

    def _mesh(self, world: World, key: str, users: str) -> MeshData | None:
        """World.meshes[key], or None with one warning per missing key."""
        mesh = world.meshes.get(key)
        if mesh is None and key not in self._warned_meshes:
            log.warning("no mesh %r in world %s: %s are not drawn", key, world.name, users)
            self._warned_meshes.add(key)
        return mesh

    def _draws(self, world: World) -> list[Draw]:
        plan = self._plan if self._plan is not None and self._plan[0] == (id(world), DRAW_EDITS[0]) else None
        if plan is None:
            plan = self._make_plan(world)
        _, groups, skinned, candidates = plan
        out = []
        default = world.materials.get(DEFAULT_MATERIAL) or Material()
        for _entity, renderer, transform, skin in skinned:
            out += self._skinned(world, renderer, transform, skin, default)
        store = world.transforms
        for group in groups:
            matrices = store.world_matrices(group.rows)
            # One draw call has one winding: mirrored copies (negative determinant) are drawn apart.
            mirrored = np.linalg.det(matrices[:, :3, :3]) < 0.0
            if len(group.rows) < BATCH_MIN or mirrored.any():
                singles = range(len(group.rows)) if len(group.rows) < BATCH_MIN else np.flatnonzero(mirrored)
                for i in singles:
                    out.append(Draw(mesh_key=group.mesh_key, mesh=group.mesh, world=matrices[i].astype(np.float64),
                                    material=group.material, materials=group.materials,
                                    double_sided=group.double_sided,
                                    previous_world=self._previous_world(store, int(group.rows[i]))))
                matrices = matrices[~mirrored] if len(group.rows) >= BATCH_MIN else matrices[:0]
            if len(matrices):
                out.append(Draw(mesh_key=group.mesh_key, mesh=group.mesh, world=np.eye(4), material=group.material,
                                materials=group.materials, double_sided=group.double_sided, instances=matrices,
                                instance_key=group.key,
                                instance_version=self._batch_version(group.key, matrices)))
        out += self._static_draws(world, candidates, self._plans)
        # What this frame made (merged meshes) is part of the plan, not a change of it.
        self._plan = ((id(world), DRAW_EDITS[0]), groups, skinned, candidates)
        for entity, (instancer, transform) in world.get_components(PointInstances, Transform):
            if not instancer.visible:
                continue
            matrix = world.transforms.world_matrix(transform.row)
            for index, batch in enumerate(instancer.batches):
                mesh = self._mesh(world, batch.mesh, "instances of it")
                if mesh is None:
                    continue
                material = world.materials.get(batch.material, default)
                out.append(
                    Draw(
                        mesh_key=batch.mesh,
                        mesh=mesh,
                        world=matrix,
                        material=material,
                        materials=self._group_materials(world, batch.materials, mesh.groups, material),
                        double_sided=batch.double_sided,
                        instances=batch.matrices,
                        instance_key=f"{entity}:{index}",
                        instance_version=batch.version,
                        previous_world=self._previous_world(world.transforms, transform.row),
                    )
                )
        return out

    def _make_plan(self, world: World) -> tuple[Any, list[_Group], list[Any], list[Candidate]]:
        """What the draws are made of, read from every visible MeshRenderer (the only per-entity
        pass; a frame in which nothing of DRAW_EDITS moved reuses it): entities sharing a mesh and
        its materials, drawn instanced (USD's instanceable prims share a mesh key, so 494 teapots
        are one draw, not 494), or one by one when they are fewer than BATCH_MIN or need several
        materials or blending; those that would each be a draw of their own, for static batching;
        and the skinned ones."""
        default = world.materials.get(DEFAULT_MATERIAL) or Material()
        by_key: dict[tuple[str, str, tuple[str, ...], bool], list[int]] = {}
        skins = dict(world.get_component(Skin))
        skinned = []
        for entity, (renderer, transform) in world.get_components(MeshRenderer, Transform):
            if not renderer.visible:
                continue
            skin = skins.get(entity) if skins else None
            if skin is not None:  # skinned: a draw of its own, placed in its skeleton's space
                skinned.append((entity, renderer, transform, skin))
                continue
            key = (renderer.mesh, renderer.material, tuple(renderer.materials or ()), renderer.double_sided)
            by_key.setdefault(key, []).append(transform.row)
        groups: list[_Group] = []
        candidates: list[Candidate] = []
        for (mesh_key, material_key, group_keys, double_sided), rows in by_key.items():
            mesh = self._mesh(world, mesh_key, "entities using it")
            if mesh is None:
                continue
            material = world.materials.get(material_key, default)
            if len(rows) < BATCH_MIN and not group_keys and mesh.groups is None and \
                    not gbuffer.is_transparent(material, mesh):
                layout = (mesh.uvs is not None, mesh.tangents is not None, mesh.colors is not None)
                group = (material_key, double_sided, layout)
                candidates += [Candidate(row, mesh_key, mesh, group, material) for row in rows]
                continue
            materials = self._group_materials(world, list(group_keys) or None, mesh.groups, material)
            groups.append(_Group(f"auto:{mesh_key}:{material_key}:{','.join(group_keys)}:{double_sided}",
                                 np.asarray(rows, dtype=np.int64), mesh_key, mesh, material, materials, double_sided))
        self._plans += 1  # the batcher regroups for a new plan only
        return (id(world), DRAW_EDITS[0]), groups, skinned, candidates

    def _static_draws(self, world: World, candidates: list[Candidate], plan: Any) -> list[Draw]:
        """The draws of the entities that would each be a draw of their own: the merged meshes of
        the still ones (engine/systems/batching.py), then the rest one by one."""
        if self._batcher_world != id(world):
            self._batcher, self._batcher_world = StaticBatcher(), id(world)
        store = world.transforms
        singles = self._batcher.update(candidates, (plan,), store.affine) if self.static_batching else candidates
        out = []
        if self.static_batching:
            for group in self._batcher.groups.values():
                out.append(Draw(mesh_key=group.mesh_key, mesh=group.mesh, world=np.eye(4), material=group.material,
                                double_sided=group.double_sided))
        for c in singles:
            out.append(Draw(mesh_key=c.mesh_key, mesh=c.mesh, world=store.world_matrix(c.row), material=c.material,
                            double_sided=bool(c.group[1]), previous_world=self._previous_world(store, c.row)))
        return out

    def _mesh_keys(self, world: World) -> frozenset[str]:
        """Every key of World.meshes and of the merged meshes drawn now: the GPU keeps those
        (remade only when DRAW_EDITS moved, after the draws)."""
        stamp = (id(world), DRAW_EDITS[0])
        if self._keys is None or self._keys[0] != stamp:
            self._keys = (stamp, frozenset(world.meshes) | {g.mesh_key for g in self._batcher.groups.values()})
        return self._keys[1]

    def _skinned(self, world: World, renderer: MeshRenderer, transform: Transform, skin: Skin,
                 default: Material) -> list[Draw]:
        """The draw of one skinned entity (none when its mesh is missing)."""
        mesh = self._mesh(world, renderer.mesh, "entities using it")
        if mesh is None:
            return []
        material = world.materials.get(renderer.material, default)
        matrix = world.transforms.world_matrix(transform.row) @ skin.skel_to_mesh
        previous = self._previous_world(world.transforms, transform.row)
        return [Draw(mesh_key=renderer.mesh, mesh=mesh, world=matrix, material=material,
                     materials=self._group_materials(world, renderer.materials, mesh.groups, material),
                     double_sided=renderer.double_sided, skin=skin,
                     previous_world=previous @ skin.skel_to_mesh if previous is not None else None)]

    @staticmethod
    def _group_materials(
        world: World, keys: list[str] | None, groups: list[tuple[int, int]] | None, fallback: Material
    ) -> list[Material] | None:
        """One material per mesh group: `keys[i]` when given and known, else `fallback`."""
        if groups is None:
            return None
        keys = keys or []
        return [world.materials.get(keys[i], fallback) if i < len(keys) else fallback for i in range(len(groups))]


def local_lights(world: World) -> list[LocalLightData]:
    """Every LocalLight of `world` in world space (see LocalLightData), the brightest first."""
    out: list[tuple[float, LocalLightData]] = []
    for entity, (light, transform) in world.get_components(LocalLight, Transform):
        data = local_light_data(light, world.transforms.world_matrix(transform.row), world.path_of(entity))
        if data is not None:
            out.append((float(_LUMA @ data.radiance) * _projected_area(data), data))
    out.sort(key=lambda item: -item[0])
    return [data for _, data in out]


#: Rec. 709 luminance weights (ITU-R BT.709), to rank lights by brightness.
_LUMA = np.array([0.2126, 0.7152, 0.0722])


def _projected_area(light: LocalLightData) -> float:
    """The largest area the light shows to a point, m^2 (1 for a point: its radiance is an intensity)."""
    a, b, _c = (float(v) for v in light.size)
    return {"point": 1.0, "sphere": math.pi * a * a, "rect": 4.0 * a * b, "disk": math.pi * a * a,
            "cylinder": 4.0 * a * b}[light.shape]


def local_light_data(light: LocalLight, matrix: np.ndarray, key: str = "") -> LocalLightData | None:
    """The LocalLightData of `light` placed by world `matrix` (4, 4); None when it emits nothing
    (no power, no size, a degenerate frame)."""
    columns = matrix[:3, :3]
    scales = np.linalg.norm(columns, axis=0)
    if not np.isfinite(matrix).all() or (scales < 1e-12).any():
        return None
    axes = columns / scales
    sx, sy, sz = (float(s) for s in scales)
    color = np.asarray(light.color, dtype=np.float64) * float(light.intensity)
    shape, size = light.shape, np.zeros(3)
    if shape == "sphere":
        radius = light.radius * max(sx, sy, sz)
        area = 4.0 * math.pi * radius * radius
        if light.point or radius <= 0.0:  # treatAsPoint: the intensity a sphere of that radius has
            shape = "point"
            color = color / 4.0 if light.normalize else color * math.pi * radius * radius
            area = 0.0
        size[0] = radius
    elif shape == "rect":
        size[:2] = 0.5 * light.width * sx, 0.5 * light.height * sy
        area = 4.0 * size[0] * size[1]
    elif shape == "disk":
        size[0] = light.radius * max(sx, sy)
        area = math.pi * size[0] * size[0]
    else:  # cylinder, along x
        size[:2] = 0.5 * light.length * sx, light.radius * max(sy, sz)
        area = 2.0 * math.pi * size[1] * 2.0 * size[0]
    if light.normalize and area > 0.0:
        color = color / area
    if shape != "point" and area <= 0.0:
        return None
    if not np.isfinite(color).all() or float(color.max()) <= 0.0:
        return None
    cone = None
    if light.shaping:
        cut = math.radians(min(max(light.cone_angle, 0.0), 180.0))
        start = cut * (1.0 - min(max(light.cone_softness, 0.0), 1.0))  # UsdLux: lerp(softness, cut, 0)
        cone = (math.cos(cut), math.cos(start), max(light.focus, 0.0))
    return LocalLightData(
        shape=shape, position=matrix[:3, 3].astype(np.float64), axes=axes, size=size, radiance=color,
        range=light.range if light.range is not None else 0.0, cone=cone, focus_tint=light.focus_tint,
        ies=light.ies, diffuse=light.diffuse, specular=light.specular, shadows=light.shadows, key=key,
    )


def camera_rules(camera: Camera) -> list[tuple[str, bool]]:
    """(field, whether its value can be drawn with) for the Camera fields the projection and the
    exposure use: a field of vertical_fov in (0, pi), 0 < near < far (finite), aspect None or
    finite > 0, finite exposure attributes with fStop > 0 and the others >= 0."""

    def finite(x: object) -> bool:
        return isinstance(x, int | float) and math.isfinite(x)

    near, far = camera.near, camera.far
    clipping = finite(near) and finite(far) and 0.0 < near < far
    return [
        ("vertical_fov", finite(camera.vertical_fov) and 0.0 < camera.vertical_fov < math.pi),
        ("near", clipping),
        ("far", clipping),
        ("aspect", camera.aspect is None or (finite(camera.aspect) and camera.aspect > 0.0)),
        ("exposure", finite(camera.exposure) and abs(camera.exposure) <= 64.0),
        ("exposure_iso", finite(camera.exposure_iso) and camera.exposure_iso >= 0.0),
        ("exposure_time", finite(camera.exposure_time) and camera.exposure_time >= 0.0),
        ("exposure_f_stop", finite(camera.exposure_f_stop) and camera.exposure_f_stop > 0.0),
        ("exposure_responsivity", finite(camera.exposure_responsivity) and camera.exposure_responsivity >= 0.0),
    ]


def rigid(m: np.ndarray) -> np.ndarray:
    """(4, 4) `m` with the scale (and any shear) taken out of its 3x3 part: an orthonormal rotation
    (Gram-Schmidt from the -Z viewing axis, then +Y up) and the same translation."""
    out = np.eye(4)
    if not np.isfinite(m).all():
        return out
    forward = _unit(m[:3, 2], np.array([0.0, 0.0, 1.0]))
    up = _unit(m[:3, 1] - forward * float(forward @ m[:3, 1]), np.array([0.0, 1.0, 0.0]))
    if abs(float(up @ forward)) > 1e-6:  # a degenerate frame (scaled to nothing): any up across it
        up = _unit(np.cross(forward, [1.0, 0.0, 0.0]), np.array([0.0, 0.0, 1.0]))
    out[:3, 0] = np.cross(up, forward)
    out[:3, 1] = up
    out[:3, 2] = forward
    out[:3, 3] = m[:3, 3]
    return out


def _unit(v: np.ndarray, fallback: np.ndarray) -> np.ndarray:
    length = float(np.linalg.norm(v))
    return v / length if length > 1e-12 and math.isfinite(length) else fallback


def fit_vertical_fov(camera: Camera, output_aspect: float) -> float:
    """Vertical field of view (radians) that shows the camera's whole film aperture in an output of
    `output_aspect` (width / height): the film's own when the output is at least as wide as it,
    wider when the output is narrower (so the horizontal aperture still fits)."""
    if camera.aspect is None or output_aspect >= camera.aspect:
        return camera.vertical_fov
    return 2.0 * math.atan(math.tan(camera.vertical_fov / 2.0) * camera.aspect / output_aspect)
