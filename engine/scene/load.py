"""USD stage -> entities: open a scene file and populate a World from its composed prims.

:func:`load_scene` opens the file with usd-core, as USD composes it (sublayers, references,
payloads, which are all loaded, variant selections, inherits and specializes), and walks the
stage, parents before children:

- Every Xformable prim becomes an entity with its local transform; Scope and typeless (``def``)
  prims become entities with the identity transform, so the engine's hierarchy mirrors the stage's.
  Abstract (``class``) and undefined (``over``) prims are skipped with their children, as USD's
  default predicate does; inactive prims (``active = false``) too, listed in
  :attr:`LoadedScene.skipped`. Instance proxies (the prims inside instanceable prims) are walked
  like ordinary prims; their meshes are shared (engine/scene/convert.py).
- ``purpose = "guide"`` and ``"proxy"`` prims are skipped with their subtree (the purpose is
  inherited, so their children are guides or proxies too; a child that authors ``render`` or
  ``default`` under a skipped ancestor is skipped with it, a documented limitation); ``render`` and
  ``default`` prims are drawn. Visibility is inherited: below an ``invisible`` prim, meshes get
  ``MeshRenderer.visible = False`` and lights are not made.
- What each prim becomes is :meth:`Converter.components` (engine/scene/convert.py): meshes,
  implicit surfaces, cameras, lights, point instancers, engine data. Shading prims (Material,
  NodeGraph, Shader) and GeomSubsets are skipped silently; other non-Xformable types are skipped
  with one warning per type.
- The walk batches what can be batched (issue 18: 10,000 distinct meshes in about 2 s): each
  prim's authored property names are read once, and attributes it does not author take their
  schema fallbacks without being read; material bindings are computed for every gprim in one
  UsdShade call; plain polygon meshes (no subdivision, authored normals, UVs, holes or subsets)
  are triangulated, given normals and welded all together after the walk (mesh.read_polygons,
  bit for bit what read_mesh makes of each); implicit prims of equal shapes share one mesh; and
  the entities are spawned in one World.spawn_many. Warnings come in the same order as prim by
  prim, since everything that can warn is still read during the walk.
- The active camera: `camera` when given, else the first camera in traversal order, else a camera
  entity ``/__speculum_default_camera__`` framing the bounds of everything drawn (engine/scene/camera.py).

Conventions:

- Transforms: USD's row-vector matrices are transposed to the engine's column vectors and split
  into T, R, S (engine/scene/xform.py). Shear that TRS cannot hold gives one warning per prim.
  ``resetXformStack`` is honoured at load: the entity stays its parent's child (the hierarchy
  keeps the prim tree) with the local transform that puts it where USD does; a warning says when
  that needs shear. It then follows its parent if that moves at runtime.
- Units and axes: the engine is Y-up, in metres. A Z-up stage is turned by -90 degrees about X,
  and the whole stage is scaled by its ``metersPerUnit``, both on the root entities only (so
  local transforms and mesh points stay in stage units and the world matrices are in metres).
  An unauthored ``metersPerUnit`` means what USD says it means, 0.01 (centimetres), with a
  warning that suggests authoring it. Camera clipping distances are converted to metres.
- Time: values are read at the stage's ``startTimeCode`` when authored, else at the earliest
  time sample (``Usd.TimeCode.EarliestTime()``, which is the default value when nothing is animated).
  Animation playback is a later step: :attr:`LoadedScene.time_code` says where the values came from.
- Problems go to ``logging`` and to :attr:`LoadedScene.problems` (engine/scene/problems.py); each
  names the prim path (and the attribute where there is one). USD's own diagnostics, which it would
  print to stderr, are routed there too, one line per distinct message (engine/scene/usd_log.py).
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from pxr import Sdf, Tf, Usd, UsdGeom, UsdShade, UsdSkel

from engine import progress
from engine.components.render import MeshRenderer, PointInstances
from engine.components.scene import Prim
from engine.scene import read, usd_log
from engine.scene.camera import framing_camera
from engine.scene.convert import Converter, rename_meshes
from engine.scene.layers import LayerError, open_error, preflight
from engine.scene.lights import dome_pole_rotation, is_dome
from engine.scene.materialx import DocumentUse
from engine.scene.problems import Problem, Problems
from engine.scene.subdiv import MANY_SURFACES, SCENE_FACE_BUDGET, RefinerCache, scene_level_cap
from engine.scene.usd_text import safe_text
from engine.scene.xform import compose, compose_many, decompose, decompose_many, stage_correction
from engine.settings import Catalog, default_catalog
from engine.world import World

log = logging.getLogger(__name__)

#: Prim path of the camera made when a scene has none.
DEFAULT_CAMERA = "/__speculum_default_camera__"


class SceneError(Exception):
    """A scene that cannot be loaded: missing file, syntax error, bad camera choice...

    path: the file at fault, when there is one. line: the line USD reported, for syntax errors.
    """

    def __init__(self, message: str, path: Path | None = None, line: int | None = None) -> None:
        super().__init__(message)
        self.path = path
        self.line = line


@dataclass(slots=True, eq=False)
class LoadedScene:
    """What :func:`load_scene` opened and made.

    stage: the composed Usd.Stage (kept open: the reconcile step diffs against it).
    root_layer: absolute path of the root layer file.
    layers: absolute paths of every layer file the stage uses (root layer stack first, then
    referenced and payload layers), for hot reload to watch.
    assets: absolute paths of the other files the scene names (texture files), found or not.
    camera: prim path of the active camera (DEFAULT_CAMERA when the scene has none and one was made).
    entities: prim path -> entity of everything spawned.
    up_axis: the stage's authored or fallback up axis, "Y" or "Z".
    meters_per_unit: the stage's scale to metres (0.01 when unauthored, as USD defines).
    time_code: the Usd.TimeCode values were read at.
    problems: every warning and error met while loading, in order (USD's own included).
    skipped: (prim path, why) of the prims that made no entity or no drawable, in order.
    failed_textures: the texture files drawn as a checker because they are missing or unreadable.
    documents: the MaterialX documents (.mtlx) materials were read from -> what was read from each
    (engine/scene/materialx.py), for hot reload to watch and re-read.
    catalog: the settings schema camera settings were read with (reused by hot reload).
    subdivision_level: load_scene's global subdivision level (None: per prim), for hot reload to reuse;
    subdivided: mesh key -> (scheme, level) of every subdivision surface read (level 0: its cage);
    refiners: the refinement topology the load built (engine/scene/subdiv.py; trimmed to its
    keep_bytes), for hot reload and animation to re-place points without refining again.
    """

    stage: Any
    root_layer: Path
    layers: list[Path]
    assets: list[Path]
    camera: str | None
    entities: dict[str, int]
    up_axis: str
    meters_per_unit: float
    time_code: Any
    problems: list[Problem] = field(default_factory=list)
    skipped: list[tuple[str, str]] = field(default_factory=list)
    failed_textures: list[Path] = field(default_factory=list)
    documents: dict[Path, DocumentUse] = field(default_factory=dict)
    catalog: Catalog = field(default_factory=default_catalog)
    subdivision_level: int | None = None
    subdivided: dict[str, tuple[str, int]] = field(default_factory=dict)
    refiners: RefinerCache = field(default_factory=RefinerCache)

    @property
    def warnings(self) -> list[str]:
        """The messages of every warning, in order."""
        return [p.message for p in self.problems if p.severity == "warning"]

    @property
    def errors(self) -> list[str]:
        """The messages of every error (unreadable files, USD errors), in order."""
        return [p.message for p in self.problems if p.severity == "error"]


#: metersPerUnit accepted: from a nanometre to a light-year a unit (beyond, scene lengths overflow).
METERS_PER_UNIT = (1e-9, 1e16)


def load_scene(
    path: str | Path,
    world: World,
    camera: str | None = None,
    catalog: Catalog | None = None,
    subdivision_level: int | None = None,
) -> LoadedScene:
    """Open the USD file at `path` and spawn its prims as entities of `world`.

    `camera`: prim path of the camera to make ``world.active_camera``; None picks the first camera
    in traversal order, or makes one framing the scene (DEFAULT_CAMERA) when it has none.
    `catalog`: the settings types cameras get and ``engine:<key>:<field>`` addresses (default: the
    built-in pipeline's, engine.settings.default_catalog).
    `subdivision_level`: the level every subdivision surface is refined to (0 draws the cages),
    overriding the prims' ``engine:subdivision:level`` and the default rule (engine/scene/subdiv.py).
    The file is read as it is on disk now, even when this process has it open already (its layers
    are reloaded, which also refreshes other stages sharing them).
    Raises SceneError for a missing or unreadable file, a syntax error (message
    ``FILE:LINE:COLUMN: USD syntax error on line LINE: ...``), a `camera` that is not a loaded
    Camera prim, or prim paths that `world` already holds.
    """
    file = Path(path).expanduser().resolve()
    if not file.exists():
        raise SceneError(f"{file}: no such scene file", path=file)
    if not file.is_file():
        raise SceneError(f"{file}: not a file", path=file)
    problems = Problems()
    try:
        graph = preflight(file, problems)  # guards and the prim budget, before USD composes
    except LayerError as error:
        raise SceneError(str(error), path=error.path, line=error.line) from None
    with usd_log.capture() as opening:
        stage = _open_stage(file)
        _sublayer_overrides(stage, file, problems)
    del graph  # the stage holds the layers it uses now
    composition = {usd_log.clean(str(error)) for error in stage.GetCompositionErrors()}
    composition = {text for text in composition if not _mtlx_format_error(text)}
    for problem in opening.problems(composition):
        if _mtlx_format_error(problem.message):
            continue  # usd-core cannot compose a .mtlx reference; engine/scene/materialx.py reads it
        problems.add(problem)
    if not opening.by_message:  # USD reported them some other way: list them ourselves
        for text in sorted(composition):
            problems.warn(f"{file}: USD composition error: {text}")

    up_axis = str(UsdGeom.GetStageUpAxis(stage))
    meters_per_unit = float(UsdGeom.GetStageMetersPerUnit(stage))
    if not UsdGeom.StageHasAuthoredMetersPerUnit(stage):
        problems.warn(
            f"{file}: metersPerUnit is not authored, so USD's fallback 0.01 (centimetres) applies and "
            "the scene is scaled by 0.01; author `metersPerUnit = 1` in the layer metadata for metres"
        )
    if not (math.isfinite(meters_per_unit) and METERS_PER_UNIT[0] <= meters_per_unit <= METERS_PER_UNIT[1]):
        problems.warn(f"{file}: metersPerUnit = {meters_per_unit:g} is not a finite number in "
                      f"[{METERS_PER_UNIT[0]:g}, {METERS_PER_UNIT[1]:g}]; using 1")
        meters_per_unit = 1.0
    if stage.HasAuthoredMetadata("startTimeCode"):
        time_code = Usd.TimeCode(stage.GetStartTimeCode())
    else:
        time_code = Usd.TimeCode.EarliestTime()

    catalog = catalog if catalog is not None else default_catalog()
    converter = Converter(stage, world, time_code, up_axis, meters_per_unit, problems, catalog, subdivision_level)
    if subdivision_level is None:
        converter.refiners.level_cap = scene_level_cap(stage, time_code)
        if converter.refiners.level_cap == 0:
            log.info("%s: %d or more subdivision surfaces: drawn as their cages by default (--subdivision or "
                     "engine:subdivision:level refines them)", file.name, MANY_SURFACES)
        elif converter.refiners.level_cap is not None:
            log.info("%s: the subdivision surfaces' default levels are kept at most %d, so that together they "
                     "make at most about %s faces (--subdivision or engine:subdivision:level asks for more)",
                     file.name, converter.refiners.level_cap, f"{SCENE_FACE_BUDGET:,}")
    walker = _Walker(converter)
    if usd_log.HAVE_TRAP:
        with usd_log.capture() as walking:
            walker.run()
        for problem in walking.problems():
            problems.add(problem)
    else:
        walker.run()

    chosen = walker.choose_camera(camera, file)
    if chosen is None:
        chosen = walker.default_camera()
    world.active_camera = walker.entities[chosen]

    return LoadedScene(
        stage=stage,
        root_layer=Path(stage.GetRootLayer().realPath or file),
        layers=_layer_files(stage),
        assets=list(dict.fromkeys(converter.textures.files)),
        camera=chosen,
        entities=walker.entities,
        up_axis=up_axis,
        meters_per_unit=meters_per_unit,
        time_code=time_code,
        problems=problems.items,
        skipped=problems.skipped,
        failed_textures=converter.textures.failed_files,
        documents=converter.mtlx.uses,
        catalog=catalog,
        subdivision_level=subdivision_level,
        subdivided={key: (read.scheme, read.level) for key, read in converter.meshes.items()
                    if read is not None and read.scheme != "none"},
        refiners=converter.refiners.trim(),
    )


# -- opening ------------------------------------------------------------------------------------


def _mtlx_format_error(text: str) -> bool:
    """Whether a USD diagnostic is its failure to open a .mtlx reference (usd-core has no MaterialX
    file format): not a problem of the scene, since the loader reads the document itself."""
    return "Cannot determine file format" in text and ".mtlx" in text.lower()


def _open_stage(file: Path) -> Any:
    """The composed stage of `file`, reloaded from disk if this process had its layers open."""
    try:
        stage = Usd.Stage.Open(str(file), Usd.Stage.LoadAll)
        if stage is not None:
            stage.Reload()  # a no-op for layers unchanged on disk
    except Tf.ErrorException as exc:
        raise _open_error(file, safe_text(exc)) from None
    if stage is None:
        raise SceneError(f"{file}: USD could not open this file", path=file)
    return stage


def _sublayer_overrides(stage: Any, file: Path, problems: Problems) -> None:
    """Sublayer the inspector's saved overrides (``<scene>.overrides.usda`` next to the root layer,
    engine/inspector/overrides.py) into the stage's session layer, so they are the strongest
    opinions and the scene's own files stay as they are. One that does not read is a warning."""
    from engine.inspector.overrides import overrides_path

    path = overrides_path(file)
    if not path.is_file():
        return
    try:
        layer = Sdf.Layer.Find(str(path))
        if layer is not None:
            layer.Reload()  # Stage.Reload leaves the session layer's sublayers as they were
        else:
            layer = Sdf.Layer.FindOrOpen(str(path))
    except Tf.ErrorException as exc:
        message, _where, _line = open_error(path, safe_text(exc))
        problems.warn(f"{message}; the scene opens without its saved overrides")
        return
    if layer is not None:
        stage.GetSessionLayer().subLayerPaths.append(layer.identifier)
        log.info("%s: saved overrides %s applied", file.name, path.name)


def _open_error(file: Path, text: str) -> SceneError:
    """SceneError for the Tf error text of a failed Usd.Stage.Open (or Reload) of `file`."""
    message, path, line = open_error(file, text)
    return SceneError(message, path=path, line=line)


def _layer_files(stage: Any) -> list[Path]:
    """Real paths of the stage's layers: its root layer stack first, then the others, sorted."""
    stack = [layer.realPath for layer in stage.GetLayerStack(includeSessionLayers=False)]
    others = sorted(layer.realPath for layer in stage.GetUsedLayers())
    return [Path(p) for p in dict.fromkeys(stack + others) if p]


# -- the walk -----------------------------------------------------------------------------------


#: Prims that make no entity and need no word: shading networks, subsets, and the UsdSkel prims a
#: skinned mesh reads through its binding (engine/scene/skel.py).
_SILENTLY_SKIPPED = (UsdShade.Material, UsdShade.NodeGraph, UsdShade.Shader, UsdGeom.Subset, UsdSkel.Animation,
                     UsdSkel.BlendShape)
_HIDDEN_PURPOSES = ("guide", "proxy")


def _kind(prim: Any) -> str:
    """What the walk does with prims of `prim`'s type (IsA depends on the type only, so the walk
    asks once per type name): ``xformable`` (an entity with its transform; ``dome`` for a
    DomeLight, whose transform turns its pole onto the stage's up axis), ``group`` (typeless or
    Scope: the identity), ``shading`` (skipped silently with its subtree) or ``other`` (skipped
    with a warning)."""
    if prim.IsA(UsdGeom.Xformable):
        return "dome" if is_dome(prim) else "xformable"
    if str(prim.GetTypeName()) == "" or prim.IsA(UsdGeom.Scope):
        return "group"
    if any(prim.IsA(schema) for schema in _SILENTLY_SKIPPED):
        return "shading"
    return "other"
_IDENTITY = np.eye(4)


@dataclass(slots=True)
class _Record:
    """One prim met by the walk, waiting to be spawned: its local matrix (engine convention, stage
    units; stage correction not applied) and its components."""

    path: str
    parent: str
    type_name: str
    local: np.ndarray
    reset: bool
    components: list[Any]
    prim: Any


class _Walker:
    """One walk over a stage: transforms and entities; the components come from the Converter.

    The walk first collects every prim's local matrix and components, then splits all matrices
    into translation/rotation/scale in one vectorised pass (engine/scene/xform.py) and spawns the
    entities parents first: per-prim numpy calls cost more than the whole batch on large scenes.
    """

    def __init__(self, converter: Converter) -> None:
        self.converter = converter
        self.stage = converter.stage
        self.world = converter.world
        self.time = converter.time
        self.problems = converter.problems
        self.correction = stage_correction(converter.up_axis, converter.meters_per_unit)
        self.entities: dict[str, int] = {}
        #: prim path -> (4, 4) world matrix the engine will compute for it (metres, Y-up)
        self.world_matrices: dict[str, np.ndarray] = {}
        self._records: list[_Record] = []
        #: prim paths below an invisible prim (or invisible themselves)
        self._invisible: set[str] = set()
        #: type name -> what the walk does with its prims (_kind)
        self._kinds: dict[str, str] = {}

    def run(self) -> None:
        predicate = Usd.TraverseInstanceProxies(Usd.PrimIsDefined & ~Usd.PrimIsAbstract)
        walk = iter(Usd.PrimRange.Stage(self.stage, predicate))
        name = Path(self.stage.GetRootLayer().realPath or "scene").name
        task = progress.Task(f"loading {name}", None, "prims")  # shown only when the load takes a while
        counts = lambda: f"{len(self.converter.meshes)} meshes, {len(self.world.textures)} textures"  # noqa: E731
        self.converter.batch = True  # meshes read together and implicit shapes shared: Converter.flush
        try:
            for prim in walk:
                try:
                    walked = self.visit(prim)
                except (Tf.ErrorException, UnicodeDecodeError) as error:  # a value of a corrupt file
                    path = str(prim.GetPath())
                    self.problems.error(f"{path}: USD could not read it ({usd_log.clean(safe_text(error))}); "
                                        "it is left out with its children", path)
                    self.problems.skip(path, "unreadable")
                    walked = False
                if not walked:
                    walk.PruneChildren()
                task.advance(note=counts)
            self.converter.batch = False
            renames = self.converter.flush()
            if renames:
                for record in self._records:
                    rename_meshes(record.components, renames)
            self.spawn()
        finally:
            self.converter.batch = False
            task.finish()

    def visit(self, prim: Any) -> bool:
        """Record `prim`'s entity-to-be; False when its subtree is not walked."""
        path = str(prim.GetPath())
        if not prim.IsActive():
            self.problems.skip(path, "inactive (active = false)")
            return False
        type_name = str(prim.GetTypeName())
        reset = False
        parent_path = path.rsplit("/", 1)[0] or "/"
        kind = self._kinds.get(type_name)
        if kind is None:
            kind = self._kinds[type_name] = _kind(prim)
        names = prim.GetAuthoredPropertyNames()  # unauthored attributes need no reading: their fallbacks
        if kind in ("xformable", "dome"):
            purpose = "default"
            if "purpose" in names:
                purpose = read.token(prim.GetAttribute("purpose"), self.time, self.problems, "default")
            if purpose in _HIDDEN_PURPOSES:
                self.problems.skip(path, f"purpose = {purpose}")
                return False
            local, reset = read.local_transform(prim, self.time, self.problems)
        elif kind == "group":
            local = _IDENTITY
        elif kind == "shading":
            return False
        else:
            self.problems.once(
                ("type", type_name),
                f"{path}: prims of type {type_name!r} are not handled; skipped with their children "
                "(this is the first one)",
                path,
                f"{type_name} prims",
            )
            self.problems.skip(path, f"type {type_name} not handled")
            return False
        visible = parent_path not in self._invisible
        if visible and "visibility" in names and prim.IsA(UsdGeom.Imageable):
            visible = prim.GetAttribute("visibility").Get(self.time) != UsdGeom.Tokens.invisible
        if not visible:
            self._invisible.add(path)
        if prim.IsModel():
            draw_mode = prim.GetAttribute("model:drawMode")
            if draw_mode.HasAuthoredValue() and str(draw_mode.Get()) not in ("default", "inherited"):
                self.problems.once(
                    ("drawMode",),
                    f"{path}.model:drawMode = {draw_mode.Get()!r}: draw modes are not supported; drawing the "
                    "full geometry (this is the first such model)",
                    path,
                    "model:drawMode",
                )
        if kind == "dome":
            turn = dome_pole_rotation(prim, self.converter.up_axis, self.time)
            if turn is not None:
                local = local @ turn
        result = self.converter.components(prim, visible, names)
        self._records.append(_Record(path, parent_path, type_name, local, reset, result.components, prim))
        return not result.prune

    def spawn(self) -> None:
        """Decompose every recorded local matrix, then spawn the entities parents first (in one
        World.spawn_many)."""
        records = self._records
        if not records:
            return
        index = {r.path: i for i, r in enumerate(records)}
        parents = np.array([index.get(r.parent, -1) for r in records])
        locals_ = np.stack([r.local for r in records])
        roots = parents < 0
        locals_[roots] = self.correction @ locals_[roots]
        trs = decompose_many(locals_)
        worlds = compose_many(trs.translation, trs.rotation, trs.scale)
        for i, record in enumerate(records):
            if parents[i] >= 0:
                worlds[i] = worlds[parents[i]] @ worlds[i]
            if record.reset:
                self._reset(i, record, parents[i], trs, worlds)
            elif not trs.exact[i]:
                order = [str(op.GetOpName()) for op in UsdGeom.Xformable(record.prim).GetOrderedXformOps()]
                self.problems.warn(
                    f"{record.path}.xformOpOrder {order} makes a matrix with shear or projection that "
                    f"translation/rotation/scale cannot represent; using the closest one "
                    f"(relative error {trs.error[i]:.2g})",
                    record.path,
                )
        paths = [record.path for record in records]
        for path, matrix in zip(paths, worlds, strict=True):
            self.world_matrices[path] = matrix
        try:
            entities = self.world.spawn_many(paths, [record.components for record in records], parents,
                                             trs.translation, trs.rotation, trs.scale,
                                             [record.type_name for record in records])
        except ValueError as exc:
            raise SceneError(f"{exc}; load a scene into an empty World") from None
        self.entities.update(zip(paths, entities, strict=True))
        self._records = []

    def _reset(self, i: int, record: _Record, parent: int, trs: Any, worlds: np.ndarray) -> None:
        """Row `i` of `trs` and `worlds` for a prim with resetXformStack: its ops are its whole world
        transform, so its local one is what puts it there under its parent entity."""
        target = self.correction @ record.local
        if parent >= 0:
            parent_world = worlds[parent]
            try:
                target = np.asarray(np.linalg.solve(parent_world, target))
            except np.linalg.LinAlgError:
                self.problems.warn(
                    f"{record.path}: resetXformStack cannot be honoured: its parent's world matrix is singular "
                    "(zero scale); using the pseudo-inverse",
                    record.path,
                )
                target = np.asarray(np.linalg.pinv(parent_world) @ target)
        one = decompose(target)
        trs.translation[i], trs.rotation[i], trs.scale[i] = one.translation, one.rotation, one.scale
        local = compose(one.translation, one.rotation, one.scale)
        worlds[i] = local if parent < 0 else worlds[parent] @ local
        if not one.exact and parent >= 0:
            self.problems.warn(
                f"{record.path}: resetXformStack cannot be honoured exactly: relative to its parent entity "
                f"the transform has shear (the parent's scale is non-uniform); using the closest "
                f"translation/rotation/scale (relative error {one.error:.2g})",
                record.path,
            )

    # -- camera choice --------------------------------------------------------------------------

    def choose_camera(self, camera: str | None, file: Path) -> str | None:
        """Prim path of the camera to activate (see load_scene), or None when the scene has none."""
        cameras = self.converter.cameras
        if camera is None:
            return cameras[0] if cameras else None
        if camera in cameras:
            return camera
        found = ", ".join(cameras) or "none"
        prim = self.stage.GetPrimAtPath(camera) if Sdf.Path.IsValidPathString(camera) else None
        if prim and prim.IsA(UsdGeom.Camera):
            reason = "is not loaded (inactive, or under a skipped prim)"
        elif prim:
            reason = f"is a {prim.GetTypeName() or 'typeless'} prim, not a Camera"
        else:
            reason = "is not a prim of this scene"
        raise SceneError(f"{file}: camera {camera} {reason}; cameras in the scene: {found}", path=file)

    def default_camera(self) -> str:
        """Spawn DEFAULT_CAMERA framing what is drawn; its path."""
        lower, upper = self.bounds()
        camera, position, rotation = framing_camera(lower, upper)
        self.entities[DEFAULT_CAMERA] = self.world.spawn(
            DEFAULT_CAMERA, camera, *self.converter.catalog.defaults(), translation=position, rotation=rotation,
            type_name="Camera",
        )
        layer = self.stage.GetRootLayer().identifier
        log.info("%s: the scene has no camera; made %s framing it", layer, DEFAULT_CAMERA)
        return DEFAULT_CAMERA

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """(lower, upper) world-space corners (metres) of every drawn mesh; a unit box when none."""
        corners: list[np.ndarray] = []
        boxes: dict[str, np.ndarray | None] = {}

        def box(key: str) -> np.ndarray | None:
            if key not in boxes:
                mesh = self.world.meshes.get(key)
                boxes[key] = None if mesh is None or not len(mesh.positions) else _box_corners(mesh.positions)
            return boxes[key]

        for _, (renderer, prim) in self.world.get_components(MeshRenderer, Prim):
            corners_of = box(renderer.mesh)
            if corners_of is not None and renderer.visible:
                corners.append((self.world_matrices[prim.path] @ corners_of.T).T[:, :3])
        for _, (instances, prim) in self.world.get_components(PointInstances, Prim):
            for batch in instances.batches:
                corners_of = box(batch.mesh)
                if corners_of is None or not len(batch.matrices) or not instances.visible:
                    continue
                placed = np.einsum("ij,njk,mk->nmi", self.world_matrices[prim.path], batch.matrices, corners_of)
                corners.append(placed.reshape(-1, 4)[:, :3])
        if not corners:
            return np.full(3, -0.5), np.full(3, 0.5)
        points = np.concatenate(corners)
        points = points[np.isfinite(points).all(axis=1)]
        if not len(points):
            return np.full(3, -0.5), np.full(3, 0.5)
        return points.min(axis=0), points.max(axis=0)


_UNIT_BOX = np.array([[x, y, z, 1.0] for x in (0, 1) for y in (0, 1) for z in (0, 1)])


def _box_corners(positions: np.ndarray) -> np.ndarray:
    """(8, 4) homogeneous corners of the bounding box of (N, 3) `positions`."""
    lo, hi = positions.min(axis=0).astype(np.float64), positions.max(axis=0).astype(np.float64)
    box = _UNIT_BOX.copy()
    box[:, :3] = lo + _UNIT_BOX[:, :3] * (hi - lo)
    return box
