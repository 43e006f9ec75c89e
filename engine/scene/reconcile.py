"""Hot reload of a scene: re-read the layers that changed on disk and reconcile the World by prim path.

:meth:`SceneReloader.reload` does, for a set of changed files:

1. Parse each changed layer on its own first; one that does not parse leaves the stage and the world
   as they were (the last good scene keeps running) and the error, with file and line, is returned.
2. Reload those layers in the open stage while listening to ``Usd.Notice.ObjectsChanged``: USD says
   which prims were resynced (added, removed, recomposed) and which only changed values.
3. Resynced subtrees are walked again with the loader's own walk (engine/scene/load.py): prims that
   are gone are destroyed (their scripts get on_destroy), new prims are spawned, the others are
   updated. Prims whose values changed are converted again (engine/scene/convert.py) and updated.
4. Updating keeps identity: a component of the same type is updated field by field in place, so
   every component object and script instance that did not change is the same object after the
   reload; a changed transform is written through the entity's Transform handle. Scripts whose
   ``engine:`` parameters changed get the new values in place; scripts added or removed on a prim
   are attached or destroyed.

Changes below a shading prim (a Material's shader input) re-read that material for every mesh
bound to it. A change of a layer's stage metadata (upAxis, metersPerUnit) reloads the whole scene.

A saved MaterialX document (.mtlx, read by engine/scene/materialx.py; LoadedScene.documents) re-reads
the materials made from it, in place (their bakes too), after checking that it still reads (one that
does not keeps the last good materials, as a broken layer keeps the last good scene); gprims that
had fallen back to displayColor because the document did not read are converted again.
"""

from __future__ import annotations

import dataclasses
import logging
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from pxr import Sdf, Tf, Usd, UsdGeom, UsdShade

from engine.components.render import (
    Camera,
    DirectionalLight,
    Environment,
    LocalLight,
    MeshData,
    MeshRenderer,
    PointInstances,
)
from engine.components.scene import ScriptSpec
from engine.components.transform import Transform
from engine.scene import usd_log
from engine.scene.convert import Converter
from engine.scene.layers import LayerError, preflight
from engine.scene.load import LoadedScene, SceneError, _layer_files, _open_error, _Walker
from engine.scene.problems import Problems
from engine.scene.usd_text import safe_text
from engine.scene.xform import decompose, stage_correction
from engine.world import World

log = logging.getLogger(__name__)

#: Component types the loader makes from a prim, besides the settings types of its catalog: a
#: reload may update, add or remove these.
LOADER_TYPES: tuple[type, ...] = (
    MeshRenderer, Camera, DirectionalLight, LocalLight, Environment, PointInstances, ScriptSpec
)


@dataclass(slots=True)
class ReloadResult:
    """What one reload did. error: the message when the new files were refused (nothing changed)."""

    updated: list[str] = field(default_factory=list)
    added: list[str] = field(default_factory=list)
    removed: list[str] = field(default_factory=list)
    materials: list[str] = field(default_factory=list)
    error: str | None = None
    seconds: float = 0.0


class SceneReloader:
    """Keeps `world` in step with the scene files of `loaded` as they change on disk.

    `on_scripts(world, entities)` is called with the entities whose ScriptSpec is new or changed
    ids (after their old script instances were destroyed), so that the caller attaches their
    scripts with its trust decision (engine.scripts.attach_scene_scripts).
    """

    def __init__(self, world: World, loaded: LoadedScene, on_scripts: Any = None) -> None:
        self.world = world
        self.loaded = loaded
        self.on_scripts = on_scripts
        #: Empty layers standing in for assets that are not regular files (layers.preflight).
        self._placeholders: list[Any] = []

    @property
    def files(self) -> list[Path]:
        """The layer files and MaterialX documents the scene is made of now (what a watcher should
        watch)."""
        return list(self.loaded.layers) + [f for f in self.loaded.documents if f not in set(self.loaded.layers)]

    def owns(self, path: Path) -> bool:
        return path in set(self.loaded.layers) or path in self.loaded.documents

    # -- the reload ---------------------------------------------------------------------------

    def reload(self, changed: set[Path]) -> ReloadResult:
        """Re-read the changed layer files and reconcile the world (see the module docstring)."""
        start = time.perf_counter()
        result = ReloadResult()
        documents = [p for p in sorted(changed) if p in self.loaded.documents and p not in set(self.loaded.layers)]
        if documents:
            self._reload_documents(documents, result)
            if result.error is not None:
                return result
        layers = [p for p in sorted(changed) if p in set(self.loaded.layers)]
        if not layers:
            result.seconds = time.perf_counter() - start
            return result
        for file in layers:
            problem = _parse_problem(file)
            if problem is not None:
                result.error = problem
                log.error("scene reload refused, the last good scene keeps running: %s", problem)
                return result
        # The saved files' layer graph, as the load walks it (engine/scene/layers.py): named pipes
        # are left out, and a save that would compose past the prim budget is refused.
        guard_problems = Problems()
        try:
            guard = preflight(self.loaded.root_layer, guard_problems, fresh=frozenset(str(f) for f in layers))
        except LayerError as error:
            result.error = str(error)
            log.error("scene reload refused, the last good scene keeps running: %s", error)
            return result
        self._placeholders.extend(guard.placeholders)  # kept: composition finds them, not the files
        stage = self.loaded.stage
        notices: list[Any] = []

        def listen(notice: Any, _sender: Any) -> None:
            # A prim path listed with no changed field is USD telling instances about their
            # prototype, not a change of that prim: only paths with fields are kept.
            changed_info = [p for p in notice.GetChangedInfoOnlyPaths() if notice.GetChangedFields(p)]
            notices.append((list(notice.GetResyncedPaths()), changed_info))

        listener = Tf.Notice.Register(Usd.Notice.ObjectsChanged, listen, stage)
        try:
            with usd_log.capture():
                for file in layers:
                    layer = Sdf.Layer.Find(str(file))
                    if layer is not None:
                        layer.Reload(force=True)
        except Tf.ErrorException as exc:
            result.error = str(_open_error(layers[0], safe_text(exc)))
            log.error("scene reload failed: %s", result.error)
            return result
        finally:
            listener.Revoke()
        resynced = {p for r, _ in notices for p in r}
        info = {p for _, i in notices for p in i}
        self._apply(resynced, info, result)
        self.loaded.layers = _layer_files(stage)
        self.world.scene_revision += 1  # the AnimationSystem samples the play head again
        result.seconds = time.perf_counter() - start
        log.info(
            "scene reloaded in %.0f ms: %d updated, %d added, %d removed, %d material(s)",
            1e3 * result.seconds, len(result.updated), len(result.added), len(result.removed), len(result.materials),
        )
        return result

    def apply_edit(self, edit: Any, resync: tuple[str, ...] = ()) -> ReloadResult:
        """Run `edit()`, which authors opinions in a layer of the open stage (the inspector's
        session layer, engine/inspector/overrides.py), and reconcile the world with what USD says
        changed, as a reload does. `resync`: prim paths whose subtrees are walked again whatever USD
        says (a visibility edit reaches the children)."""
        start = time.perf_counter()
        result = ReloadResult()
        notices: list[Any] = []

        def listen(notice: Any, _sender: Any) -> None:
            changed_info = [p for p in notice.GetChangedInfoOnlyPaths() if notice.GetChangedFields(p)]
            notices.append((list(notice.GetResyncedPaths()), changed_info))

        listener = Tf.Notice.Register(Usd.Notice.ObjectsChanged, listen, self.loaded.stage)
        try:
            edit()
        finally:
            listener.Revoke()
        resynced = {p for r, _ in notices for p in r}
        # An attribute spec that appears or goes is a "resync" of its property path to USD; to the
        # conversion it is a change of its prim's values (a shader input reaches its material).
        info = {p for _, i in notices for p in i} | {p for p in resynced if p.IsPropertyPath()}
        resynced = {p for p in resynced if not p.IsPropertyPath()} | {Sdf.Path(p) for p in resync}
        self._apply(resynced, info, result)
        self.world.scene_revision += 1
        result.seconds = time.perf_counter() - start
        return result

    # -- reconcile ----------------------------------------------------------------------------

    def _apply(self, resynced: set[Any], info: set[Any], result: ReloadResult) -> None:
        stage, loaded, world = self.loaded.stage, self.loaded, self.world
        up_axis = str(UsdGeom.GetStageUpAxis(stage))
        meters_per_unit = float(UsdGeom.GetStageMetersPerUnit(stage)) or 1.0
        if up_axis != loaded.up_axis or not np.isclose(meters_per_unit, loaded.meters_per_unit):
            loaded.up_axis, loaded.meters_per_unit = up_axis, meters_per_unit
            resynced = {Sdf.Path.absoluteRootPath}
        meshes, materials = dict(world.meshes), dict(world.materials)
        converter = Converter(stage, world, loaded.time_code, up_axis, meters_per_unit, Problems(), loaded.catalog,
                              loaded.subdivision_level, loaded.refiners)
        walker = _Walker(converter)
        roots = _outermost({p.GetPrimPath() for p in resynced})
        in_resync = set()
        for root in roots:
            in_resync |= self._resync(root, walker, result)
        for prim_path in sorted({p.GetPrimPath() for p in info}):
            text = str(prim_path)
            if text in in_resync or any(text.startswith(str(r) + "/") or r == Sdf.Path.absoluteRootPath
                                        for r in roots):
                continue
            prim = stage.GetPrimAtPath(prim_path)
            if not prim:
                continue
            entity = world.entity(text)
            if entity is not None:
                self._update_prim(prim, entity, walker, result)
            else:
                self._update_material(prim, converter, result)
        _keep_identity(world.meshes, meshes)
        changed_materials = _keep_identity(world.materials, materials)
        result.materials = sorted(set(result.materials) & changed_materials | changed_materials)
        self._merge_documents(converter)
        for problem in converter.problems.items:
            loaded.problems.append(problem)
            log.warning("%s", problem.message)

    def _reload_documents(self, files: list[Path], result: ReloadResult) -> None:
        """Re-read the materials made from the saved .mtlx `files` (see the module docstring)."""
        from engine.scene.materialx import parse_problem

        for file in files:
            refused = parse_problem(file)
            if refused is not None:
                result.error = refused
                log.error("material reload refused, the last good materials stay: %s", refused)
                return
        stage, loaded, world = self.loaded.stage, self.loaded, self.world
        converter = Converter(stage, world, loaded.time_code, loaded.up_axis, loaded.meters_per_unit, Problems(),
                              loaded.catalog, loaded.subdivision_level, loaded.refiners)
        walker = _Walker(converter)
        meshes, materials = dict(world.meshes), dict(world.materials)
        for file in files:
            use = loaded.documents[file]
            for key, name in sorted(use.materials.items()):
                info = converter.mtlx.referenced(key, file, name, key)
                if info is not None:
                    world.materials[key] = info.material
                    converter.materials[key] = info
            for path in sorted(use.fallbacks):
                entity, prim = None, stage.GetPrimAtPath(path)
                while prim and not prim.IsPseudoRoot() and entity is None:  # a prototype's mesh: its instancer
                    entity = world.entity(str(prim.GetPath()))
                    if entity is None:
                        prim = prim.GetParent()
                if entity is not None:
                    self._update_prim(prim, entity, walker, result)
            use.fallbacks = set()
        _keep_identity(world.meshes, meshes)
        changed = _keep_identity(world.materials, materials)
        result.materials = sorted(set(result.materials) | changed)
        self._merge_documents(converter)
        for problem in converter.problems.items:
            loaded.problems.append(problem)
            log.warning("%s", problem.message)
        log.info("MaterialX reloaded (%s): %d material(s) changed", ", ".join(f.name for f in files), len(changed))

    def _merge_documents(self, converter: Converter) -> None:
        """Add what `converter` read from .mtlx documents to LoadedScene.documents."""
        for file, use in converter.mtlx.uses.items():
            known = self.loaded.documents.setdefault(file, type(use)())
            known.materials.update(use.materials)
            known.fallbacks |= use.fallbacks

    def _resync(self, root: Any, walker: _Walker, result: ReloadResult) -> set[str]:
        """Walk the subtree at `root` again: destroy what is gone, spawn what is new, update the rest.
        Returns the prim paths it visited."""
        world, stage = self.world, self.loaded.stage
        prefix = str(root)
        existing = {p for p in world.paths() if _under(p, prefix) and not p.startswith("/__speculum")}
        prim = stage.GetPrimAtPath(root)
        records = []
        if prim:
            parent = prim.GetParent()
            if parent and parent.IsA(UsdGeom.Imageable) and not parent.IsPseudoRoot() and \
                    UsdGeom.Imageable(parent).ComputeVisibility(walker.time) == UsdGeom.Tokens.invisible:
                walker._invisible.add(str(parent.GetPath()))
            predicate = Usd.TraverseInstanceProxies(Usd.PrimIsDefined & ~Usd.PrimIsAbstract)
            walk = iter(Usd.PrimRange(prim, predicate)) if not prim.IsPseudoRoot() else \
                iter(Usd.PrimRange.Stage(stage, predicate))
            for p in walk:
                if p.IsPseudoRoot():
                    continue
                if not walker.visit(p):
                    walk.PruneChildren()
            records, walker._records = walker._records, []
        wanted = {r.path for r in records}
        for path in sorted(existing - wanted, key=lambda p: p.count("/")):
            entity = world.entity(path)
            if entity is not None:  # an ancestor's destroy may have taken it already
                world.destroy(entity)
                result.removed.append(path)
        spawned: list[int] = []
        for record in records:  # parents come before children in the walk
            entity = world.entity(record.path)
            trs = self._local_trs(record)
            if entity is None:
                parent = world.entity(record.parent)
                entity = world.spawn(record.path, *record.components, parent=parent, translation=trs.translation,
                                     rotation=trs.rotation, scale=trs.scale, type_name=record.type_name)
                result.added.append(record.path)
                if world.has_component(entity, ScriptSpec):
                    spawned.append(entity)
            else:
                self._update_entity(entity, record.components, trs, result, record.path)
        if spawned and self.on_scripts is not None:
            self.on_scripts(world, spawned)
        self._fix_camera()
        return wanted

    def _update_prim(self, prim: Any, entity: int, walker: _Walker, result: ReloadResult) -> None:
        walker.visit(prim)
        records, walker._records = walker._records, []
        if not records:  # it became inactive, a guide, ...: its subtree goes
            self.world.destroy(entity)
            result.removed.append(str(prim.GetPath()))
            return
        record = records[0]
        self._update_entity(entity, record.components, self._local_trs(record), result, record.path)

    def _update_material(self, prim: Any, converter: Converter, result: ReloadResult) -> None:
        """A shading prim changed: re-read the Material above it, in place."""
        while prim and not prim.IsA(UsdShade.Material):
            prim = prim.GetParent()
        if not prim:
            return
        key = str(prim.GetPath())
        before = self.world.materials.get(key)
        info = converter.material_info(UsdShade.Material(prim))
        if info is not None and (before is None or before is not info.material):
            result.materials.append(key)

    def _local_trs(self, record: Any) -> Any:
        local = record.local
        correction = stage_correction(self.loaded.up_axis, self.loaded.meters_per_unit)
        if record.parent == "/":
            local = correction @ local
        if record.reset:
            target = correction @ record.local
            parent = self.world.entity(record.parent)
            if parent is not None:
                parent_world = self.world.component(parent, Transform).world_matrix
                target = np.linalg.pinv(parent_world) @ target
            local = target
        return decompose(local)

    def _update_entity(self, entity: int, components: list[Any], trs: Any, result: ReloadResult, path: str) -> None:
        world = self.world
        changed = False
        transform = world.component(entity, Transform)
        store, row = world.transforms, transform.row
        new_rotation = np.asarray(trs.rotation, dtype=float)
        new_rotation = new_rotation / np.linalg.norm(new_rotation)
        if not (np.allclose(store.translation[row], trs.translation, atol=1e-6)
                and np.allclose(store.rotation[row], new_rotation, atol=1e-6)
                and np.allclose(store.scale[row], trs.scale, atol=1e-6)):
            transform.set_trs(trs.translation, trs.rotation, trs.scale)
            changed = True
        new_types = {type(c) for c in components}
        scripts_changed = False
        for component in components:
            current = world.try_component(entity, type(component))
            if current is None:
                world.add_component(entity, component)
                changed = True
                scripts_changed |= isinstance(component, ScriptSpec)
            elif isinstance(component, ScriptSpec):
                if current.ids != component.ids:
                    scripts_changed = True
                    _assign(current, component)
                    changed = True
                elif current.params != component.params:
                    _assign(current, component)
                    _update_script_params(world, entity, current)
                    changed = True
            elif _assign(current, component):
                changed = True
        for kind in (*LOADER_TYPES, *self.loaded.catalog):
            if kind not in new_types and world.has_component(entity, kind):
                world.remove_component(entity, kind)
                changed = True
                scripts_changed |= kind is ScriptSpec
        if scripts_changed:
            _destroy_scripts(world, entity)
            if self.on_scripts is not None and world.has_component(entity, ScriptSpec):
                self.on_scripts(world, [entity])
        if changed:
            result.updated.append(path)

    def _fix_camera(self) -> None:
        world = self.world
        camera = world.active_camera
        if camera is not None and camera in world and world.has_component(camera, Camera):
            return
        cameras = sorted(e for e, _ in world.get_component(Camera))
        world.active_camera = cameras[0] if cameras else None


# -- helpers ------------------------------------------------------------------------------------


def _parse_problem(file: Path) -> str | None:
    """None when `file` parses as a USD layer on its own, else the error (file and line)."""
    if not file.exists():
        return f"{file}: the layer file is gone"
    try:
        with usd_log.capture():
            layer = Sdf.Layer.OpenAsAnonymous(str(file))
    except Tf.ErrorException as exc:
        return str(_open_error(file, safe_text(exc)))
    if layer is None:
        return str(SceneError(f"{file}: USD could not read this layer"))
    return None


def _outermost(paths: set[Any]) -> list[Any]:
    """The paths not below another one of them (the pseudo-root covers everything)."""
    ordered = sorted(paths, key=lambda p: p.pathElementCount)
    out: list[Any] = []
    for p in ordered:
        if not any(p == q or p.HasPrefix(q) for q in out):
            out.append(p)
    return out


def _under(path: str, prefix: str) -> bool:
    return prefix == "/" or path == prefix or path.startswith(prefix + "/")


def _same(a: Any, b: Any) -> bool:
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        return isinstance(a, np.ndarray) and isinstance(b, np.ndarray) and a.shape == b.shape and \
            bool(np.array_equal(a, b))
    if isinstance(a, MeshData) or isinstance(b, MeshData) or dataclasses.is_dataclass(a):
        if type(a) is not type(b):
            return False
        return all(_same(getattr(a, f.name), getattr(b, f.name)) for f in dataclasses.fields(a))
    if isinstance(a, list | tuple) and isinstance(b, list | tuple):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b, strict=True))
    try:
        return bool(a == b)
    except Exception:
        return a is b


def _assign(target: Any, source: Any) -> bool:
    """Copy the fields of dataclass `source` into `target` (same type) where they differ; returns
    whether anything changed."""
    changed = False
    for f in dataclasses.fields(target):
        new = getattr(source, f.name)
        if not _same(getattr(target, f.name), new):
            setattr(target, f.name, new)
            changed = True
    return changed


def _keep_identity(assets: dict[str, Any], before: dict[str, Any]) -> set[str]:
    """Put the previous asset objects back where the conversion made new ones: unchanged ones as
    they were (a mesh is not uploaded again), changed materials updated in place. Returns the keys
    whose content changed."""
    changed = set()
    for key, new in list(assets.items()):
        old = before.get(key)
        if old is None or old is new:
            continue
        if isinstance(old, MeshData):
            if _same(old, new):
                assets[key] = old
            else:
                changed.add(key)
        else:
            if _assign(old, new):
                changed.add(key)
            assets[key] = old
    return changed


def _destroy_scripts(world: World, entity: int) -> None:
    """on_destroy for the entity's started scripts (through the world's destroy hooks, where
    ScriptSystem sits), then drop its Scripts component."""
    from engine.scripts import Scripts

    if not world.has_component(entity, Scripts):
        return
    for hook in list(world.destroy_hooks):
        hook(world, entity)
    world.remove_component(entity, Scripts)


def _update_script_params(world: World, entity: int, spec: ScriptSpec) -> None:
    """New ``engine:<id>:<param>`` values reach the live script instances (in place, state kept)
    and the entity's rows of the columnar components the spec names (engine/components/columns.py)."""
    from engine.components.columns import column_fields, existing_columns
    from engine.scripts import Scripts, parameters
    from engine.scripts.params import ParamError

    store = existing_columns(world)
    for cls in list(store.tables) if store is not None else []:
        assert store is not None
        column_id = cls.column_id or cls.__name__
        authored = spec.params.get(column_id)
        if not authored or not store.has(entity, cls):
            continue
        row = store.get(entity, cls)
        assert row is not None  # has() above
        fields = column_fields(cls)
        for name, (attribute, value) in authored.items():
            f = fields.get(name)
            if f is None:
                log.warning("%s: %s: %s has no field %r; ignored", world.path_of(entity), attribute, column_id, name)
                continue
            try:
                setattr(row, name, f.param.coerce(value))
            except ParamError as error:
                log.warning("%s: %s: %s; keeping %r", world.path_of(entity), attribute, error, getattr(row, name))
        store.add(entity, row)
    holder = world.try_component(entity, Scripts)
    if holder is None:
        return
    for script in holder.instances:
        script_id = type(script).script_id or type(script).__name__
        authored = spec.params.get(script_id, {})
        declared = parameters(type(script))
        for name, (attribute, value) in authored.items():
            param = declared.get(name)
            if param is None:
                log.warning("%s: %s: %s declares no parameter %r; ignored", world.path_of(entity), attribute,
                            script_id, name)
                continue
            try:
                setattr(script, name, param.coerce(value))
            except ParamError as error:
                log.warning("%s: %s: %s; keeping %r", world.path_of(entity), attribute, error,
                            getattr(script, name))
