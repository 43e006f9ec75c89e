"""USD stage -> entities: open a scene file and populate a World from its composed prims.

:func:`load_scene` opens the file with usd-core (references, payloads, variants, sublayers and
instancing composed by USD) and walks the stage, parents before children:

- Every Xformable prim becomes an entity with its local transform; Scope and typeless (``def``)
  prims become entities with the identity transform, so the engine's hierarchy mirrors the stage's.
  Inactive, abstract (``class``) and undefined (``over``) prims are skipped with their children,
  as USD's default predicate does; instance proxies are walked like ordinary prims. Shading prims
  (Material, NodeGraph, Shader) and GeomSubsets are skipped silently; other non-Xformable types
  are skipped with one warning per type.
- Mesh -> :class:`MeshRenderer` (mesh key and mesh-asset key = the prim path; see
  engine/scene/mesh.py), material key = the bound material's prim path, else the path of the
  ``primvars:displayColor`` attribute it was made from, else ``DEFAULT_MATERIAL``.
- Camera -> :class:`Camera` plus the default effect settings (engine.components.effects), which
  the prim may override: ``engine:<effect>:<field> = value``, or ``engine:<effect>:enabled = false``
  to drop one (the same names under ``userProperties:`` are read too, as Blender exports them).
- DistantLight -> :class:`DirectionalLight`. Other light types: one warning per type, no light.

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
- Warnings go to ``logging`` (this module's logger) and to :attr:`LoadedScene.warnings`; each names
  the prim path (and the attribute where there is one).
"""

from __future__ import annotations

import dataclasses
import logging
import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from pxr import Sdf, Tf, Usd, UsdGeom, UsdLux, UsdShade

from engine.components.effects import EFFECTS
from engine.components.render import DEFAULT_MATERIAL, Camera, DirectionalLight, MeshRenderer
from engine.scene.material import bound_material, display_color_material, read_material
from engine.scene.mesh import read_mesh
from engine.scene.xform import compose, decompose, from_gf, stage_correction
from engine.world import World

log = logging.getLogger(__name__)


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
    assets: absolute paths of the other files met (texture files of materials), resolved.
    camera: prim path of the active camera, or None when the scene has no camera.
    entities: prim path -> entity of everything spawned.
    up_axis: the stage's authored or fallback up axis, "Y" or "Z".
    meters_per_unit: the stage's scale to metres (0.01 when unauthored, as USD defines).
    time_code: the Usd.TimeCode values were read at.
    warnings: every warning logged while loading, in order.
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
    warnings: list[str] = field(default_factory=list)


def load_scene(path: str | Path, world: World, camera: str | None = None) -> LoadedScene:
    """Open the USD file at `path` and spawn its prims as entities of `world`.

    `camera`: prim path of the camera to make ``world.active_camera``; None picks the first camera
    in traversal order, and leaves ``world.active_camera`` as it was when the scene has none.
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
    stage = _open_stage(file)

    warnings: list[str] = []

    def warn(message: str) -> None:
        log.warning("%s", message)
        warnings.append(message)

    for error in stage.GetCompositionErrors():
        warn(f"{file}: composition error: {_clean(str(error))}")

    up_axis = str(UsdGeom.GetStageUpAxis(stage))
    meters_per_unit = float(UsdGeom.GetStageMetersPerUnit(stage))
    if not UsdGeom.StageHasAuthoredMetersPerUnit(stage):
        warn(
            f"{file}: metersPerUnit is not authored, so USD's fallback 0.01 (centimetres) applies and "
            "the scene is scaled by 0.01; author `metersPerUnit = 1` in the layer metadata for metres"
        )
    if not meters_per_unit > 0.0:
        warn(f"{file}: metersPerUnit = {meters_per_unit} is not positive; using 1")
        meters_per_unit = 1.0
    if stage.HasAuthoredMetadata("startTimeCode"):
        time_code = Usd.TimeCode(stage.GetStartTimeCode())
    else:
        time_code = Usd.TimeCode.EarliestTime()

    loader = _Loader(stage, world, time_code, up_axis, meters_per_unit, warn)
    loader.run()

    chosen = loader.choose_camera(camera, file)
    if chosen is not None:
        world.active_camera = loader.entities[chosen]

    return LoadedScene(
        stage=stage,
        root_layer=Path(stage.GetRootLayer().realPath or file),
        layers=_layer_files(stage),
        assets=list(dict.fromkeys(loader.assets)),
        camera=chosen,
        entities=loader.entities,
        up_axis=up_axis,
        meters_per_unit=meters_per_unit,
        time_code=time_code,
        warnings=warnings,
    )


# -- opening ------------------------------------------------------------------------------------


def _open_stage(file: Path) -> Any:
    """The composed stage of `file`, reloaded from disk if this process had its layers open."""
    try:
        stage = Usd.Stage.Open(str(file), Usd.Stage.LoadAll)
        if stage is not None:
            stage.Reload()  # a no-op for layers unchanged on disk
    except Tf.ErrorException as exc:
        raise _open_error(file, str(exc)) from None
    if stage is None:
        raise SceneError(f"{file}: USD could not open this file", path=file)
    return stage


_SYNTAX = re.compile(r"'(?P<file>[^'\n]+?):(?P<line>\d+):(?P<column>\d+): (?P<message>[^\n]*)")
_TF_ERROR = re.compile(r"Error in '[^']*' at line \d+ in file [^\n]*? : '(?P<message>.*?)'\s*(?=Error in|$)", re.S)


def _open_error(file: Path, text: str) -> SceneError:
    """SceneError for the Tf error text of a failed Usd.Stage.Open (or Reload) of `file`."""
    syntax = _SYNTAX.search(text)
    if syntax:
        bad_file = Path(syntax["file"])
        line = int(syntax["line"])
        message = _clean(syntax["message"]).rstrip("'").strip()
        where = "" if bad_file == file else f" (in a layer of scene {file})"
        return SceneError(
            f"{bad_file}:{line}:{syntax['column']}: USD syntax error on line {line}: {message}{where}",
            path=bad_file,
            line=line,
        )
    details = [_clean(m["message"]) for m in _TF_ERROR.finditer(text)] or [_clean(text)]
    return SceneError(f"{file}: USD could not open the scene: {'; '.join(details)}", path=file)


def _clean(text: str) -> str:
    """USD's message without C++ namespaces and line breaks."""
    text = re.sub(r"pxrInternal_v\w+?__pxrReserved__::", "", text)
    text = text.replace("Sdf_TextFileFormatParser::", "")
    return " ".join(text.split())


def _layer_files(stage: Any) -> list[Path]:
    """Real paths of the stage's layers: its root layer stack first, then the others, sorted."""
    stack = [layer.realPath for layer in stage.GetLayerStack(includeSessionLayers=False)]
    others = sorted(layer.realPath for layer in stage.GetUsedLayers())
    return [Path(p) for p in dict.fromkeys(stack + others) if p]


# -- the walk -----------------------------------------------------------------------------------


_SILENTLY_SKIPPED = (UsdShade.Material, UsdShade.NodeGraph, UsdShade.Shader, UsdGeom.Subset)


class _Loader:
    """One walk over a stage, spawning into one world."""

    def __init__(self, stage: Any, world: World, time: Any, up_axis: str, meters_per_unit: float, warn: Any) -> None:
        self.stage = stage
        self.world = world
        self.time = time
        self.meters_per_unit = meters_per_unit
        self.correction = stage_correction(up_axis, meters_per_unit)
        self.warn = warn
        self.entities: dict[str, int] = {}
        #: prim path -> (4, 4) world matrix the engine will compute for it (metres, Y-up)
        self.world_matrices: dict[str, np.ndarray] = {}
        self.cameras: list[str] = []
        self.assets: list[Path] = []
        self._materials_read: set[str] = set()
        self._warned: set[tuple[str, str]] = set()

    def warn_once(self, topic: str, type_name: str, message: str) -> None:
        if (topic, type_name) not in self._warned:
            self._warned.add((topic, type_name))
            self.warn(message)

    def run(self) -> None:
        predicate = Usd.TraverseInstanceProxies(Usd.PrimDefaultPredicate)
        walk = iter(Usd.PrimRange.Stage(self.stage, predicate))
        for prim in walk:
            if not self.visit(prim):
                walk.PruneChildren()

    def visit(self, prim: Any) -> bool:
        """Spawn `prim`'s entity; False when it and its subtree are skipped."""
        path = str(prim.GetPath())
        type_name = str(prim.GetTypeName())
        reset = False
        if prim.IsA(UsdGeom.Xformable):
            xformable = UsdGeom.Xformable(prim)
            local = from_gf(xformable.GetLocalTransformation(self.time))
            reset = bool(xformable.GetResetXformStack())
        elif type_name == "" or prim.IsA(UsdGeom.Scope):
            local = np.eye(4)
        elif any(prim.IsA(schema) for schema in _SILENTLY_SKIPPED):
            return False
        else:
            self.warn_once(
                "type",
                type_name,
                f"{path}: prims of type {type_name!r} are not handled; skipped with their children "
                "(this is the first one)",
            )
            return False

        parent_path = str(prim.GetPath().GetParentPath())
        parent = self.entities.get(parent_path)
        parent_world = self.world_matrices.get(parent_path)
        trs_matrix = self._engine_local(path, local, reset, parent_world)
        trs = decompose(trs_matrix)
        if not trs.exact:
            if reset and parent_world is not None:
                self.warn(
                    f"{path}: resetXformStack cannot be honoured exactly: relative to its parent entity "
                    f"the transform has shear (the parent's scale is non-uniform); using the closest "
                    f"translation/rotation/scale (relative error {trs.error:.2g})"
                )
            else:
                order = [str(op.GetOpName()) for op in UsdGeom.Xformable(prim).GetOrderedXformOps()]
                self.warn(
                    f"{path}: xformOpOrder {order} makes a matrix with shear or projection that "
                    f"translation/rotation/scale cannot represent; using the closest one "
                    f"(relative error {trs.error:.2g})"
                )
        base = np.eye(4) if parent_world is None else parent_world
        self.world_matrices[path] = base @ compose(trs.translation, trs.rotation, trs.scale)

        components = self.components(prim, path, type_name)
        try:
            entity = self.world.spawn(
                path,
                *components,
                parent=parent,
                translation=trs.translation,
                rotation=trs.rotation,
                scale=trs.scale,
                type_name=type_name,
            )
        except ValueError as exc:
            raise SceneError(f"{exc}; load a scene into an empty World") from None
        self.entities[path] = entity
        return True

    def _engine_local(self, path: str, local: np.ndarray, reset: bool, parent_world: np.ndarray | None) -> np.ndarray:
        """(4, 4) local matrix of the entity in the engine (stage correction at the roots)."""
        if not reset:
            return local if parent_world is not None else self.correction @ local
        target = self.correction @ local  # resetXformStack: the ops are the prim's whole world transform
        if parent_world is None:
            return target
        try:
            return np.asarray(np.linalg.solve(parent_world, target))
        except np.linalg.LinAlgError:
            self.warn(
                f"{path}: resetXformStack cannot be honoured: its parent's world matrix is singular "
                "(zero scale); using the pseudo-inverse"
            )
            return np.asarray(np.linalg.pinv(parent_world) @ target)

    # -- components -----------------------------------------------------------------------------

    def components(self, prim: Any, path: str, type_name: str) -> list[Any]:
        if prim.IsA(UsdGeom.Mesh):
            return self.mesh(prim, path)
        if prim.IsA(UsdGeom.Camera):
            self.cameras.append(path)
            return [self.camera(prim, path), *self.effects(prim, path)]
        if prim.IsA(UsdLux.DistantLight):
            return self.distant_light(prim, path)
        if prim.HasAPI(UsdLux.LightAPI):
            self.warn_once(
                "light",
                type_name,
                f"{path}: {type_name} lights are not supported yet; no light made for them",
            )
        elif prim.IsA(UsdGeom.Gprim) or prim.IsA(UsdGeom.PointInstancer):
            self.warn_once(
                "gprim",
                type_name,
                f"{path}: {type_name} prims are not drawn yet (only Mesh); entity has no mesh",
            )
        return []

    def mesh(self, prim: Any, path: str) -> list[Any]:
        data = read_mesh(UsdGeom.Mesh(prim), self.time, self.warn)
        if data is None:
            return []
        self.world.meshes[path] = data
        if UsdShade.MaterialBindingAPI(prim).GetMaterialBindSubsets():
            self.warn(
                f"{path}: per-face materials (GeomSubsets bound with material:binding) are not supported "
                "yet; the whole mesh uses the mesh's own material"
            )
        imageable = UsdGeom.Imageable(prim)
        visible = (
            imageable.ComputeVisibility(self.time) != UsdGeom.Tokens.invisible
            and imageable.ComputePurpose() != UsdGeom.Tokens.guide
        )
        return [MeshRenderer(mesh=path, material=self.material_key(prim), visible=visible)]

    def material_key(self, prim: Any) -> str:
        material = bound_material(prim)
        if material is not None:
            key = str(material.GetPath())
            if key not in self._materials_read:
                self._materials_read.add(key)
                self.world.materials[key] = read_material(material, self.time, self.warn, self.assets)
            return key
        from_color = display_color_material(prim, self.time, self.warn)
        if from_color is None:
            return DEFAULT_MATERIAL
        key, value = from_color
        self.world.materials[key] = value
        return key

    def camera(self, prim: Any, path: str) -> Camera:
        """Camera of a UsdGeom.Camera: fov from focal length and aperture, clipping in metres."""
        usd = UsdGeom.Camera(prim)
        t = self.time
        projection = usd.GetProjectionAttr().Get(t)
        if projection != UsdGeom.Tokens.perspective:
            self.warn(f"{path}: projection = {projection!r} is not supported yet; drawing it in perspective")
        focal = float(usd.GetFocalLengthAttr().Get(t))
        h_aperture = float(usd.GetHorizontalApertureAttr().Get(t))
        v_aperture = float(usd.GetVerticalApertureAttr().Get(t))
        result = Camera()
        if focal > 0.0 and v_aperture > 0.0 and h_aperture > 0.0:
            # focalLength and apertures share one unit (tenths of a scene unit), so only ratios matter.
            result.vertical_fov = 2.0 * math.atan(v_aperture / (2.0 * focal))
            result.aspect = h_aperture / v_aperture
        else:
            self.warn(
                f"{path}: focalLength = {focal:g}, horizontalAperture = {h_aperture:g}, "
                f"verticalAperture = {v_aperture:g} must all be positive; using the default field of view"
            )
        near, far = (float(c) * self.meters_per_unit for c in usd.GetClippingRangeAttr().Get(t))
        if 0.0 < near < far:
            result.near, result.far = near, far
        else:
            self.warn(
                f"{path}: clippingRange = ({near:g}, {far:g}) m needs 0 < near < far; "
                f"using ({result.near:g}, {result.far:g})"
            )
        return result

    def effects(self, prim: Any, path: str) -> list[Any]:
        """The default effect settings, with the prim's ``engine:<effect>:<field>`` overrides."""
        out: list[Any] = []
        for name, cls in EFFECTS.items():
            enabled = _engine_value(prim, f"{name}:enabled", self.time)
            if enabled is not None and not enabled:
                continue
            settings = cls()
            for f in dataclasses.fields(settings):
                value = _engine_value(prim, f"{name}:{f.name}", self.time)
                if value is None:
                    continue
                coerced = _coerce(value, getattr(settings, f.name))
                if coerced is None:
                    self.warn(f"{path}: engine:{name}:{f.name} = {value!r} has the wrong type; ignored")
                else:
                    setattr(settings, f.name, coerced)
            out.append(settings)
        for attr in prim.GetAuthoredAttributes():
            parts = str(attr.GetName()).removeprefix("userProperties:").split(":")
            if len(parts) == 3 and parts[0] == "engine" and parts[1] in EFFECTS:
                known = {f.name for f in dataclasses.fields(EFFECTS[parts[1]])} | {"enabled"}
                if parts[2] not in known:
                    self.warn(
                        f"{path}: {attr.GetName()}: {parts[1]} has no setting {parts[2]!r} "
                        f"(settings: {', '.join(sorted(known))}); ignored"
                    )
        return out

    def distant_light(self, prim: Any, path: str) -> list[Any]:
        light = UsdLux.DistantLight(prim)
        t = self.time
        if UsdGeom.Imageable(prim).ComputeVisibility(t) == UsdGeom.Tokens.invisible:
            log.info("%s: DistantLight is invisible; no light made", path)
            return []
        if not light.GetIntensityAttr().HasAuthoredValue():
            self.warn(
                f"{path}: inputs:intensity is not authored; using UsdLux's fallback "
                f"{float(light.GetIntensityAttr().Get(t)):g} (sunlight in lux), which is very bright "
                "until physical camera exposure lands: author an intensity (e.g. 3) or render with "
                "--set tonemap.exposure=-14"
            )
        intensity = float(light.GetIntensityAttr().Get(t))
        exposure = float(light.GetExposureAttr().Get(t))
        color = [float(c) for c in light.GetColorAttr().Get(t)]
        if light.GetEnableColorTemperatureAttr().Get(t):
            tint = UsdLux.BlackbodyTemperatureAsRgb(float(light.GetColorTemperatureAttr().Get(t)))
            color = [c * float(k) for c, k in zip(color, tint, strict=True)]
        return [
            DirectionalLight(
                color=(color[0], color[1], color[2]),
                illuminance=intensity * 2.0**exposure,
                angle=float(light.GetAngleAttr().Get(t)),
            )
        ]

    # -- camera choice --------------------------------------------------------------------------

    def choose_camera(self, camera: str | None, file: Path) -> str | None:
        """Prim path of the camera to activate (see load_scene), or None."""
        if camera is None:
            return self.cameras[0] if self.cameras else None
        if camera in self.cameras:
            return camera
        found = ", ".join(self.cameras) or "none"
        prim = self.stage.GetPrimAtPath(camera) if Sdf.Path.IsValidPathString(camera) else None
        if prim and prim.IsA(UsdGeom.Camera):
            reason = "is not loaded (inactive, or under a skipped prim)"
        elif prim:
            reason = f"is a {prim.GetTypeName() or 'typeless'} prim, not a Camera"
        else:
            reason = "is not a prim of this scene"
        raise SceneError(f"{file}: camera {camera} {reason}; cameras in the scene: {found}", path=file)


def _engine_value(prim: Any, name: str, time: Any) -> Any:
    """Authored value of ``engine:<name>`` (or ``userProperties:engine:<name>``), or None."""
    for prefix in ("engine:", "userProperties:engine:"):
        attr = prim.GetAttribute(prefix + name)
        if attr and attr.HasAuthoredValue():
            return attr.Get(time)
    return None


def _coerce(value: Any, current: Any) -> Any:
    """`value` as the type of the setting's `current` value, or None when it does not fit."""
    if isinstance(current, bool):
        return bool(value) if isinstance(value, bool | int) else None
    if isinstance(current, int | float):
        return type(current)(value) if isinstance(value, int | float) and not isinstance(value, bool) else None
    if isinstance(current, str):
        return str(value) if isinstance(value, str) else None
    if isinstance(current, tuple):
        try:
            items = tuple(float(c) for c in value)
        except TypeError:
            return None
        return items if len(items) == len(current) else None
    return None
