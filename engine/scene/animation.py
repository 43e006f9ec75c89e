"""USD time samples -> components: what is time-varying, found once, sampled at the play head.

USD is a format of time samples; the loader reads every value at one time code (the stage's
``startTimeCode``). :class:`Animator` finds, once per load (and again after a hot reload), the
attributes that may change over time -- ``Usd.Attribute.ValueMightBeTimeVarying`` on the authored
attributes of every prim that made an entity and of every Material it binds -- and then, for each
time code it is asked for, re-reads only those, through ``Usd.AttributeQuery`` (which caches where
the values are resolved). Values between samples come out as the stage interpolates them
(``Usd.Stage.GetInterpolationType``: linear by default, held when set so), past the last sample the
last one holds, as USD says.

What is sampled, by kind:

- ``transform``: an xformOp of any prim, written straight into the TransformStore's rows, marking
  dirty only the rows whose values changed, so TransformSystem recomposes only those subtrees. Two
  vectorised paths: a stack that is a translate, rotations (rotateX/Y/Z, rotateXYZ in any order,
  orient) and a scale -- what DCC tools and XformCommonAPI write without a pivot -- is its TRS
  already: its ops' values are read through one AttributeQuery each, and the rotations multiplied
  as quaternions, per group of prims with the same op types, in numpy; any other stack's local
  matrix (``UsdGeom.Xformable.GetLocalTransformation``) is split into translation, rotation and
  scale in one batched call (engine/scene/xform.py). Prims with ``resetXformStack`` and dome lights (whose pole turn is
  part of their local matrix) take the general path below.
- ``camera``, ``light``, ``mesh`` (a gprim's points, normals, primvars, an implicit surface's
  size), ``instancer`` (PointInstancer arrays) and anything else of a prim's own: the prim is
  converted again at the time code with the loader's own Converter, and its transform and drawn
  components (ANIMATED_TYPES) are updated in place as hot reload does (engine/scene/reconcile.py):
  a mesh whose points moved is a new MeshData (re-uploaded), one that did not is kept as it was.
  The camera's effect settings are not touched, so ``--set`` overrides and scripts' changes stay.
- ``visibility``: when the sampled token changes, the prim's subtree is walked again (its
  descendants' visibility is inherited).
- ``material``: any input of a Shader below a bound Material (colours, roughness, a texture's file):
  the Material is read again and updated in place; textures are decoded once per file.

- ``skeleton``: the SkelAnimations skinned meshes play are counted here, and posed by the
  AnimationSystem's next step (engine/systems/skinning.py).

:attr:`Animator.summary` is what ``speculum check`` reports.
"""

from __future__ import annotations

import logging
import math
from collections import Counter
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
from pxr import Gf, Usd, UsdGeom, UsdLux, UsdShade, Vt

from engine.components.render import Camera, DirectionalLight, Environment, LocalLight, MeshRenderer, PointInstances
from engine.scene.problems import Problems
from engine.scene.xform import decompose_many, from_gf, matrices_to_quats, stage_correction

if TYPE_CHECKING:
    from engine.scene.load import LoadedScene
    from engine.world import World

log = logging.getLogger(__name__)

#: The kinds of time-varying attributes, in the order reports list them.
KINDS = ("transform", "visibility", "camera", "light", "mesh", "instancer", "material", "skeleton", "other")

#: The components a time code may change (a prim's other components, its camera's effect settings
#: and its scripts, are the user's and the scripts' to change while it plays).
ANIMATED_TYPES = (MeshRenderer, Camera, DirectionalLight, LocalLight, Environment, PointInstances)

#: Attribute names a prim's own kind never includes (the transform and visibility kinds have them).
_XFORM_PREFIX = "xformOp"


@dataclass(slots=True)
class AnimationSummary:
    """What a scene animates: time-varying attribute counts by kind (only kinds with some), the
    prims with any, and the stage's range and rate."""

    attributes: dict[str, int] = field(default_factory=dict)
    prims: int = 0
    start: float = 0.0
    end: float = 0.0
    rate: float = 24.0

    @property
    def animated(self) -> bool:
        return bool(self.attributes)

    def text(self) -> str:
        if not self.attributes:
            return "nothing time-varying"
        kinds = ", ".join(f"{self.attributes[k]} {k}" for k in KINDS if k in self.attributes)
        return (f"{sum(self.attributes.values())} time-varying attribute(s) on {self.prims} prim(s) ({kinds}); "
                f"time codes {self.start:g}..{self.end:g} at {self.rate:g} per second")


def stage_range(stage: Any) -> tuple[float, float, float]:
    """(start, end, time codes per second) of `stage`. A bound that is not authored is the first
    (or last) time sample of the stage's layers (0 when there is none); bounds authored the wrong
    way round are swapped; a timeCodesPerSecond that is not positive and finite is 24 (USD's
    fallback)."""
    rate = float(stage.GetTimeCodesPerSecond())
    if not (math.isfinite(rate) and rate > 0):
        rate = 24.0
    times: list[float] = []
    if not (stage.HasAuthoredMetadata("startTimeCode") and stage.HasAuthoredMetadata("endTimeCode")):
        for layer in stage.GetUsedLayers():
            samples = layer.ListAllTimeSamples()
            if samples:
                times += [float(samples[0]), float(samples[-1])]
    start = float(stage.GetStartTimeCode()) if stage.HasAuthoredMetadata("startTimeCode") else \
        (min(times) if times else 0.0)
    end = float(stage.GetEndTimeCode()) if stage.HasAuthoredMetadata("endTimeCode") else \
        (max(times) if times else start)
    if not (math.isfinite(start) and math.isfinite(end)):
        start, end = (min(times), max(times)) if times else (0.0, 0.0)
    return min(start, end), max(start, end), rate


def _has_time_samples(stage: Any) -> bool:
    """Whether any layer of `stage` holds time samples or value clips (else nothing can vary)."""
    for layer in stage.GetUsedLayers():
        if layer.ListAllTimeSamples():
            return True
    return any(Usd.ClipsAPI(prim).GetClipSets() for prim in stage.Traverse() if prim.HasMetadata("clips"))


class Animator:
    """Samples the time-varying attributes of `loaded`'s stage into `world` (see the module
    docstring). Call :meth:`discover` again after the scene was reloaded."""

    def __init__(self, world: World, loaded: LoadedScene) -> None:
        from engine.scene.reconcile import SceneReloader

        self.world = world
        self.loaded = loaded
        self._reloader = SceneReloader(world, loaded)
        self._correction = stage_correction(loaded.up_axis, loaded.meters_per_unit)
        # the correction as a uniform scale and a turn, for the TRS path's root prims
        self._root_scale = float(np.cbrt(np.linalg.det(self._correction[:3, :3])))
        self._root_turn = self._correction[:3, :3] / self._root_scale
        self._root_quat = matrices_to_quats(self._root_turn[None])[0]
        self._said: set[str] = {p.message for p in loaded.problems}  # the load said these already
        self.summary = AnimationSummary()
        # the vectorised transform path: rows, their prims' Xformable, whether each is a root
        self._rows = np.zeros(0, dtype=np.int64)
        #: the TRS path: prims whose ops are translate, rotations, scale, grouped by op types
        self._stacks: list[_Stack] = []
        self._xformables: list[Any] = []
        self._roots = np.zeros(0, dtype=bool)
        #: prim paths converted again at each time code (cameras, lights, meshes, ...)
        self._general: list[str] = []
        #: prim path -> (visibility query, the token last applied)
        self._visibility: dict[str, list[Any]] = {}
        #: material prim paths read again at each time code
        self._materials: list[str] = []
        self.last_time: float | None = None
        self.discover()

    # -- discovery ----------------------------------------------------------------------------

    def discover(self) -> AnimationSummary:
        """Find what is time-varying (see the module docstring); returns the summary."""
        world, stage = self.world, self.loaded.stage
        start, end, rate = stage_range(stage)
        counts: Counter[str] = Counter()
        prims = 0
        rows: list[int] = []
        stacks: dict[tuple[str, ...], _Stack] = {}
        xformables: list[Any] = []
        roots: list[bool] = []
        general: list[str] = []
        visibility: dict[str, list[Any]] = {}
        materials: list[str] = []
        if _has_time_samples(stage):
            for path in world.paths():
                prim = stage.GetPrimAtPath(path) if not path.startswith("/__speculum") else None
                if not prim:
                    continue
                kinds = self._prim_kinds(prim)
                if not kinds:
                    continue
                prims += 1
                counts.update(kinds)
                if "visibility" in kinds:
                    query = Usd.AttributeQuery(prim.GetAttribute("visibility"))
                    visibility[path] = [query, query.Get(self.loaded.time_code)]  # what the load read
                own = [k for k in kinds if k not in ("transform", "visibility")]
                simple = prim.IsA(UsdGeom.Xformable) and not UsdGeom.Xformable(prim).GetResetXformStack() \
                    and not prim.IsA(UsdLux.DomeLight) and not prim.IsA(UsdLux.DomeLight_1)
                if own or ("transform" in kinds and not simple):
                    general.append(path)
                elif "transform" in kinds:
                    entity = world.entity(path)
                    if entity is None:
                        continue
                    from engine.components.transform import Transform

                    row = world.component(entity, Transform).row
                    root = world.entity(path.rsplit("/", 1)[0] or "/") is None
                    xformable = UsdGeom.Xformable(prim)
                    ops = xformable.GetOrderedXformOps()
                    signature = _trs_signature(ops)
                    if signature is None:
                        rows.append(row)
                        xformables.append(xformable)
                        roots.append(root)
                    else:
                        group = stacks.setdefault(signature, _Stack(signature))
                        group.add(row, root, ops)
            for key in world.materials:
                prim = stage.GetPrimAtPath(key) if key.startswith("/") and "." not in key.rsplit("/", 1)[-1] else None
                if not prim or not prim.IsA(UsdShade.Material):
                    continue
                varying = sum(
                    1 for p in Usd.PrimRange(prim) for a in p.GetAuthoredAttributes() if a.ValueMightBeTimeVarying()
                )
                if varying:
                    counts["material"] += varying
                    prims += 1
                    materials.append(key)
            counts["skeleton"] += self._skeleton_attributes()
        self._rows = np.asarray(rows, dtype=np.int64)
        self._stacks = [group.done() for group in stacks.values()]
        self._xformables = xformables
        self._roots = np.asarray(roots, dtype=bool)
        self._general = general
        self._visibility = visibility
        self._materials = materials
        self.last_time = None
        self.summary = AnimationSummary({k: counts[k] for k in KINDS if counts[k]}, prims, start, end, rate)
        return self.summary

    def _skeleton_attributes(self) -> int:
        """Time-varying attributes of the SkelAnimations the scene's skins play (they make no entity;
        engine/systems/skinning.py poses the skins)."""
        from engine.components.render import Skin

        animations = {skin.binding.animation for _, skin in self.world.get_component(Skin)
                      if skin.binding is not None and skin.binding.animation}
        count = 0
        for path in sorted(animations):
            prim = self.loaded.stage.GetPrimAtPath(path)
            if prim:
                count += sum(1 for a in prim.GetAuthoredAttributes() if a.ValueMightBeTimeVarying())
        return count

    @staticmethod
    def _prim_kinds(prim: Any) -> list[str]:
        """One kind per time-varying authored attribute of `prim` (see KINDS)."""
        out: list[str] = []
        own: str | None = None
        for attribute in prim.GetAuthoredAttributes():
            if not attribute.ValueMightBeTimeVarying():
                continue
            name = attribute.GetName()
            if name.startswith(_XFORM_PREFIX):
                out.append("transform")
            elif name == "visibility":
                out.append("visibility")
            else:
                if own is None:
                    own = _own_kind(prim)
                out.append(own)
        return out

    # -- sampling -----------------------------------------------------------------------------

    @property
    def animated(self) -> bool:
        return self.summary.animated

    def apply(self, time: float) -> int:
        """Write the values at time code `time` into the world; returns how many entities and
        materials changed. Nothing is read when `time` is the time last applied."""
        if time == self.last_time or not self.summary.animated:
            self.last_time = time
            return 0
        self.last_time = time
        code = Usd.TimeCode(time)
        changed = self._transforms(code)
        if self._general or self._visibility or self._materials:
            changed += self._convert(code)
        return changed

    def _transforms(self, code: Any) -> int:
        moved = 0
        for group in self._stacks:
            translation, rotation, scale = group.sample(code)
            if group.roots.any():
                translation[group.roots] = self._root_scale * (translation[group.roots] @ self._root_turn.T)
                rotation[group.roots] = quat_multiply(np.broadcast_to(self._root_quat, (int(group.roots.sum()), 4)),
                                                      rotation[group.roots])
                scale[group.roots] *= self._root_scale
            moved += self._write(group.rows, translation, rotation, scale, code)
        rows = self._rows
        if len(rows):
            matrices = np.stack([from_gf(x.GetLocalTransformation(code)) for x in self._xformables])
            if self._roots.any():
                matrices[self._roots] = self._correction @ matrices[self._roots]
            trs = decompose_many(matrices)
            moved += self._write(rows, trs.translation, trs.rotation, trs.scale, code)
        return moved

    def _write(self, rows: np.ndarray, translation: np.ndarray, rotation: np.ndarray, scale: np.ndarray,
               code: Any) -> int:
        """Write TRS arrays into the TransformStore's `rows`, dirtying those whose values changed."""
        finite = np.isfinite(translation).all(axis=1) & np.isfinite(rotation).all(axis=1) & \
            np.isfinite(scale).all(axis=1)
        if not finite.all():
            translation[~finite], rotation[~finite], scale[~finite] = 0.0, (1.0, 0.0, 0.0, 0.0), 1.0
            self._say(f"{int((~finite).sum())} animated transform(s) are not finite at time {code.GetValue():g}; "
                      "using the identity for those")
        norm = np.linalg.norm(rotation, axis=1, keepdims=True)
        rotation = np.where(norm > 0, rotation / np.where(norm > 0, norm, 1.0), (1.0, 0.0, 0.0, 0.0))
        rotation = np.where(rotation[:, :1] < 0, -rotation, rotation)  # w >= 0, as decompose gives
        store = self.world.transforms
        moved = ~(np.isclose(store.translation[rows], translation, atol=1e-7).all(axis=1)
                  & np.isclose(store.rotation[rows], rotation, atol=1e-7).all(axis=1)
                  & np.isclose(store.scale[rows], scale, atol=1e-7).all(axis=1))
        if not moved.any():
            return 0
        hit = rows[moved]
        store.translation[hit] = translation[moved]
        store.rotation[hit] = rotation[moved]
        store.scale[hit] = scale[moved]
        store.dirty[hit] = True
        store.any_dirty = True
        return int(moved.sum())

    def _convert(self, code: Any) -> int:
        """The general path: convert the animated prims, subtrees and materials again at `code`."""
        from engine.scene.convert import Converter
        from engine.scene.load import _Walker
        from engine.scene.reconcile import ReloadResult, _keep_identity

        world, loaded, stage = self.world, self.loaded, self.loaded.stage
        problems = Problems()
        converter = Converter(stage, world, code, loaded.up_axis, loaded.meters_per_unit, problems, loaded.catalog,
                              loaded.subdivision_level, loaded.refiners)
        walker = _Walker(converter)
        result = ReloadResult()
        meshes, materials = dict(world.meshes), dict(world.materials)
        done: set[str] = set()
        for path, state in self._visibility.items():
            token = state[0].Get(code)
            if token == state[1]:
                continue
            state[1] = token
            self._reloader._resync(stage.GetPrimAtPath(path).GetPath(), walker, result)
            done.add(path)
        for path in self._general:
            if path in done:
                continue
            entity = world.entity(path)
            prim = stage.GetPrimAtPath(path)
            if entity is None or not prim:
                continue
            parent = prim.GetParent()
            if parent and not parent.IsPseudoRoot() and parent.IsA(UsdGeom.Imageable) and \
                    UsdGeom.Imageable(parent).ComputeVisibility(code) == UsdGeom.Tokens.invisible:
                walker._invisible.add(str(parent.GetPath()))
            if self._update(prim, entity, walker):
                result.updated.append(path)
        for key in self._materials:
            converter.material_info(UsdShade.Material(stage.GetPrimAtPath(key)))
        _keep_identity(world.meshes, meshes)
        changed = _keep_identity(world.materials, materials)
        for problem in problems.items:
            self._say(problem.message)
        return len(result.updated) + len(result.added) + len(result.removed) + len(changed)

    def _update(self, prim: Any, entity: int, walker: Any) -> bool:
        """Convert `prim` again with `walker` (at the sampled time) and update its entity's
        transform and the components of ANIMATED_TYPES in place; the camera's effect settings and
        the scripts are left as they are (a --set override or a script's change stays). Returns
        whether anything changed."""
        from engine.components.transform import Transform
        from engine.scene.reconcile import _assign

        walker.visit(prim)
        records, walker._records = walker._records, []
        if not records:
            return False
        record, world = records[0], self.world
        trs = self._reloader._local_trs(record)
        transform = world.component(entity, Transform)
        store, row = world.transforms, transform.row
        changed = False
        if not (np.allclose(store.translation[row], trs.translation, atol=1e-7)
                and np.allclose(store.rotation[row], trs.rotation / np.linalg.norm(trs.rotation), atol=1e-7)
                and np.allclose(store.scale[row], trs.scale, atol=1e-7)):
            transform.set_trs(trs.translation, trs.rotation, trs.scale)
            changed = True
        for component in record.components:
            if not isinstance(component, ANIMATED_TYPES):
                continue
            current = world.try_component(entity, type(component))
            if current is None:
                world.add_component(entity, component)
                changed = True
            elif _assign(current, component):
                changed = True
        return changed

    def _say(self, message: str) -> None:
        """Log a sampling problem once (the same one would come every frame)."""
        if message not in self._said:
            self._said.add(message)
            log.warning("%s", message)


def _own_kind(prim: Any) -> str:
    if prim.IsA(UsdGeom.Camera):
        return "camera"
    if prim.HasAPI(UsdLux.LightAPI):
        return "light"
    if prim.IsA(UsdGeom.PointInstancer):
        return "instancer"
    if prim.IsA(UsdGeom.Gprim):
        return "mesh"
    return "other"


# -- the TRS path -------------------------------------------------------------------------------

_AXES = {"X": 1, "Y": 2, "Z": 3}
_SINGLE = {"rotateX": "X", "rotateY": "Y", "rotateZ": "Z"}
_TRIPLE = {"rotate" + order: order for order in ("XYZ", "XZY", "YXZ", "YZX", "ZXY", "ZYX")}


def _trs_signature(ops: list[Any]) -> tuple[str, ...] | None:
    """The op types of a stack that is translation, then rotations, then scale (each op once at
    most, rotations in any number, no inverse or pivot op): such a stack's TRS is read directly.
    None for any other stack (its matrix is decomposed instead)."""
    signature: list[str] = []
    phase = 0  # 0: a translate may come, 1: rotations, 2: after the scale
    for op in ops:
        name = str(op.GetOpName())
        kind = name.split(":")[1] if name.count(":") >= 1 else ""
        if op.IsInverseOp() or name.count(":") > 1:
            return None
        rotates = kind in _SINGLE or kind in _TRIPLE or kind == "orient"
        if (kind == "translate" and phase == 0) or (rotates and phase <= 1):
            phase = 1
        elif kind == "scale" and phase <= 1:
            phase = 2
        else:
            return None
        signature.append(kind)
    return tuple(signature)


class _Stack:
    """Prims whose xformOps have one signature (see _trs_signature): their rows, whether each is
    a root, and an AttributeQuery per op and prim."""

    def __init__(self, signature: tuple[str, ...]) -> None:
        self.signature = signature
        self._rows: list[int] = []
        self._roots: list[bool] = []
        self.queries: list[list[Any]] = [[] for _ in signature]
        self.rows = np.zeros(0, dtype=np.int64)
        self.roots = np.zeros(0, dtype=bool)

    def add(self, row: int, root: bool, ops: list[Any]) -> None:
        self._rows.append(row)
        self._roots.append(root)
        for column, op in zip(self.queries, ops, strict=True):
            column.append(Usd.AttributeQuery(op.GetAttr()))

    def done(self) -> _Stack:
        self.rows = np.asarray(self._rows, dtype=np.int64)
        self.roots = np.asarray(self._roots, dtype=bool)
        return self

    def sample(self, code: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(translation (N, 3), rotation (N, 4) w-first, scale (N, 3)) at `code`; an op with no
        value is the identity."""
        n = len(self.rows)
        translation, scale = np.zeros((n, 3)), np.ones((n, 3))
        rotation = np.tile([1.0, 0.0, 0.0, 0.0], (n, 1))
        for kind, column in zip(self.signature, self.queries, strict=True):
            values = [q.Get(code) for q in column]
            if kind == "orient":
                xyzw = _as_array(values, (0.0, 0.0, 0.0, 1.0), lambda v: (*v.GetImaginary(), v.GetReal()))
                rotation = quat_multiply(rotation, xyzw[:, [3, 0, 1, 2]])
                continue
            if kind in _SINGLE:
                angles = np.array([0.0 if v is None else v for v in values], dtype=np.float64)
                rotation = quat_multiply(rotation, _axis_quats(_SINGLE[kind], angles))
                continue
            default = (1.0, 1.0, 1.0) if kind == "scale" else (0.0, 0.0, 0.0)
            vectors = _as_array(values, default, tuple)
            if kind == "translate":
                translation = vectors
            elif kind == "scale":
                scale = vectors
            else:  # rotateABC: about A first, so q = qC qB qA; the value is (x, y, z) angles in any order
                turn = np.tile([1.0, 0.0, 0.0, 0.0], (n, 1))
                for axis in _TRIPLE[kind]:
                    turn = quat_multiply(_axis_quats(axis, vectors[:, _AXES[axis] - 1]), turn)
                rotation = quat_multiply(rotation, turn)
        return translation, rotation, scale


#: Gf value type -> the Vt array type that turns a list of them into numpy in one C++ call (the
#: quaternions come out (i, j, k, real), as Gf stores them)
_VT_ARRAYS = {Gf.Vec3d: Vt.Vec3dArray, Gf.Vec3f: Vt.Vec3fArray, Gf.Vec3h: Vt.Vec3hArray,
              Gf.Quatd: Vt.QuatdArray, Gf.Quatf: Vt.QuatfArray, Gf.Quath: Vt.QuathArray}


def _as_array(values: list[Any], default: tuple[float, ...], unpack: Any) -> np.ndarray:
    """(N, len(default)) float64 of the Gf vectors or quaternions `values` (None: `default`), in
    one Vt conversion when they are of one type (a tuple of each, through `unpack`, otherwise)."""
    first = next((v for v in values if v is not None), None)
    if first is None:
        return np.tile(np.asarray(default, dtype=np.float64), (len(values), 1))
    maker = _VT_ARRAYS.get(type(first))
    if maker is not None:
        if any(v is None for v in values):
            values = [_like(first, default) if v is None else v for v in values]
        try:
            return np.array(maker(values), dtype=np.float64)
        except TypeError:
            pass  # values of several precisions: one at a time
    return np.array([default if v is None else tuple(unpack(v)) for v in values], dtype=np.float64)


def _like(value: Any, default: tuple[float, ...]) -> Any:
    """A Gf value of `value`'s type holding `default` (i, j, k, real for a quaternion)."""
    if isinstance(value, Gf.Quatd | Gf.Quatf | Gf.Quath):
        return type(value)(default[3], default[0], default[1], default[2])
    return type(value)(*default)


def _axis_quats(axis: str, degrees: np.ndarray) -> np.ndarray:
    half = np.radians(degrees) / 2.0
    q = np.zeros((len(degrees), 4))
    q[:, 0] = np.cos(half)
    q[:, _AXES[axis]] = np.sin(half)
    return q


def quat_multiply(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton products a b of (N, 4) quaternions (w, x, y, z), row by row."""
    aw, ax, ay, az = a[:, 0], a[:, 1], a[:, 2], a[:, 3]
    bw, bx, by, bz = b[:, 0], b[:, 1], b[:, 2], b[:, 3]
    return np.stack([
        aw * bw - ax * bx - ay * by - az * bz,
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
    ], axis=1)
