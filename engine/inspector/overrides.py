"""The inspector's edits as USD: opinions in the stage's session layer, undo, and saved overrides.

Every edit the inspector makes is an attribute value authored in the open stage's *session layer*
(``Usd.Stage.GetSessionLayer``, the strongest layer, never written to the scene's files). The world
follows through the hot-reload reconciliation (:meth:`engine.scene.reconcile.SceneReloader.apply_edit`):
USD says which prims changed and those are converted again, so the components are always what the
composed stage says -- one source of truth, and a hot reload of the scene's files keeps the edits
(the session layer is not reloaded, and stays strongest).

``Save overrides`` (:meth:`Overrides.save`) copies the session layer's values into
``<scene>.overrides.usda`` next to the root layer (:func:`overrides_path`): a plain layer of ``over``
prims that any USD tool reads, which the loader sublayers into the session layer the next time the
scene opens (engine/scene/load.py), so the saved values are there again and the scene's own files
are untouched. To see them in another tool, open a stage whose session layer or top sublayer is
that file (``usdview`` has no flag for it; ``usdcat --flatten`` of a layer sublayering both works).

Undo (:meth:`Overrides.undo`) restores the session layer as it was before the last edit (a drag of
a slider is one edit: ``coalesce``), and puts back the value the stage had then if a weaker
opinion (the saved overrides) would otherwise show through.

What the inspector authors, by what it edits:

- a Transform: ``xformOp:translate:inspector`` (double3), ``xformOp:orient:inspector`` (quatf),
  ``xformOp:scale:inspector`` (float3) and ``xformOpOrder`` naming those three (the prim's own ops
  stay authored, unused): the local matrix the entity's TRS gives, in the prim's own units and axes;
- a camera's effect setting: ``engine:<key>:<field>`` (float, int, bool, string or float3), checked
  against the settings schema first -- a value that breaks the field's rule is refused with it;
- visibility: ``visibility`` (``invisible`` / ``inherited``);
- a light's or a material's value: the ``inputs:`` attribute of the light or of the material's
  surface shader, with the attribute's own type;
- a script parameter: ``engine:<script id>:<parameter>``.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from pxr import Gf, Sdf, Tf, UsdGeom

from engine import settings as schema
from engine.settings import Catalog, SettingError

if TYPE_CHECKING:
    from engine.scene.load import LoadedScene
    from engine.scene.reconcile import ReloadResult, SceneReloader
    from engine.world import World

log = logging.getLogger(__name__)

#: The overrides file of ``scene.usda`` is ``scene.overrides.usda``, in the same folder.
SUFFIX = ".overrides.usda"
#: The suffix of the xform ops the inspector authors.
OP_SUFFIX = "inspector"
TRANSLATE = f"xformOp:translate:{OP_SUFFIX}"
ORIENT = f"xformOp:orient:{OP_SUFFIX}"
SCALE = f"xformOp:scale:{OP_SUFFIX}"
XFORM_ATTRIBUTES = (TRANSLATE, ORIENT, SCALE, "xformOpOrder")
#: Settings kind (engine/settings.py) -> the USD type ``engine:<key>:<field>`` is authored with.
SETTING_TYPES = {
    "float": Sdf.ValueTypeNames.Float,
    "int": Sdf.ValueTypeNames.Int,
    "bool": Sdf.ValueTypeNames.Bool,
    "string": Sdf.ValueTypeNames.String,
    "float3": Sdf.ValueTypeNames.Float3,
}
#: Script parameter kind (engine/scripts/params.py) -> USD type of ``engine:<id>:<param>``.
PARAM_TYPES = {
    **SETTING_TYPES,
    "vec2": Sdf.ValueTypeNames.Float2, "vec3": Sdf.ValueTypeNames.Float3, "vec4": Sdf.ValueTypeNames.Float4,
    "dvec2": Sdf.ValueTypeNames.Double2, "dvec3": Sdf.ValueTypeNames.Double3, "dvec4": Sdf.ValueTypeNames.Double4,
    "ivec2": Sdf.ValueTypeNames.Int2, "ivec3": Sdf.ValueTypeNames.Int3, "ivec4": Sdf.ValueTypeNames.Int4,
}


def overrides_path(scene: Path) -> Path:
    """``<folder>/<stem>.overrides.usda`` for the scene file `scene`."""
    return scene.with_name(scene.stem + SUFFIX)


class OverridesError(Exception):
    """An edit or a save that cannot be done; the message names the file or the prim."""


@dataclass(slots=True)
class _Before:
    """One attribute of the session layer before an edit: whether it had a spec, that spec's type,
    variability and default value (None: none), and the composed value (None: none)."""

    name: str
    had_spec: bool
    type_name: Any = None
    variability: Any = None
    default: Any = None
    composed: Any = None


@dataclass(slots=True)
class Edit:
    """One undoable edit: the attributes of one prim it authored, as they were before."""

    path: str
    before: list[_Before]
    label: str
    resync: bool = False

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(b.name for b in self.before)


@dataclass(slots=True)
class Overrides:
    """The inspector's edits of one open scene (see the module docstring).

    `reloader` reconciles the world after each edit; `catalog` checks effect settings.
    """

    loaded: LoadedScene
    reloader: SceneReloader
    catalog: Catalog
    #: The edits, oldest first, for :meth:`undo`.
    history: list[Edit] = field(default_factory=list)
    #: Edits since the last save (or since the scene opened).
    unsaved: int = 0
    #: How many edits to keep for undo.
    depth: int = 100

    @property
    def stage(self) -> Any:
        return self.loaded.stage

    @property
    def layer(self) -> Any:
        """The session layer the edits go to."""
        return self.loaded.stage.GetSessionLayer()

    @property
    def path(self) -> Path:
        """Where :meth:`save` writes."""
        return overrides_path(Path(self.loaded.root_layer))

    @property
    def world(self) -> World:
        return self.reloader.world

    # -- authoring ----------------------------------------------------------------------------

    def author(self, path: str, values: Mapping[str, tuple[Any, Any]], label: str = "", *,
               coalesce: bool = False, resync: bool = False, keep_transforms: bool = True) -> ReloadResult:
        """Author `values` (attribute name -> (value, Sdf value type)) on prim `path` in the session
        layer and reconcile the world; returns what the reconciliation did.

        An attribute the stage already has keeps its own type (the value is converted to it).
        `coalesce`: part of the same gesture as the previous edit of the same attributes (a
        slider being dragged): one undo step for both. `resync`: walk the prim's subtree again
        (what a visibility edit needs). `keep_transforms`: the entities of the edited subtree keep
        the transforms they have now (a flown camera stays where it is when one of its settings
        changes) unless the edit is of the transform itself.
        """
        prim = self.stage.GetPrimAtPath(path)
        if not prim:
            raise OverridesError(f"{path}: no such prim in the stage")
        typed = {}
        for name, (value, type_name) in values.items():
            attribute = prim.GetAttribute(name)
            if attribute and attribute.GetTypeName() and attribute.GetTypeName() != type_name:
                type_name = attribute.GetTypeName()
            typed[name] = (_usd_value(value, type_name), type_name)
        top = self.history[-1] if self.history else None
        if coalesce and top is not None and top.path == path and top.names == tuple(typed):
            pass  # the previous edit's "before" stays the one to go back to
        else:
            self.history.append(Edit(path, [self._before(path, name) for name in typed], label or path, resync))
            del self.history[:-self.depth]
        kept = self._transforms(path) if keep_transforms and not set(typed) & set(XFORM_ATTRIBUTES) else {}
        layer = self.layer

        def write() -> None:
            with Sdf.ChangeBlock():
                spec = Sdf.CreatePrimInLayer(layer, path)
                for name, (value, type_name) in typed.items():
                    attr = layer.GetAttributeAtPath(Sdf.Path(path).AppendProperty(name))
                    if attr is not None and attr.typeName != type_name:
                        spec.RemoveProperty(attr)
                        attr = None
                    if attr is None:
                        variability = Sdf.VariabilityUniform if name == "xformOpOrder" else Sdf.VariabilityVarying
                        attr = Sdf.AttributeSpec(spec, name, type_name, variability)
                    attr.default = value

        result = self._reconcile(write, (path,) if resync else ())
        self._restore(kept)
        self.unsaved += 1
        return result

    def undo(self) -> str | None:
        """Undo the last edit; returns its label, or None when there is nothing to undo."""
        if not self.history:
            return None
        edit = self.history.pop()
        layer = self.layer

        def write() -> None:
            with Sdf.ChangeBlock():
                spec = layer.GetPrimAtPath(edit.path)
                for before in edit.before:
                    attr = layer.GetAttributeAtPath(Sdf.Path(edit.path).AppendProperty(before.name))
                    if not before.had_spec:
                        if attr is not None and spec is not None:
                            spec.RemoveProperty(attr)
                        continue
                    if attr is None or attr.typeName != before.type_name:
                        if attr is not None and spec is not None:
                            spec.RemoveProperty(attr)
                        spec = Sdf.CreatePrimInLayer(layer, edit.path)
                        attr = Sdf.AttributeSpec(spec, before.name, before.type_name, before.variability)
                    if before.default is None:
                        attr.ClearDefaultValue()
                    else:
                        attr.default = before.default

        kept = self._transforms(edit.path) if not set(edit.names) & set(XFORM_ATTRIBUTES) else {}
        self._reconcile(write, (edit.path,) if edit.resync else ())
        # A weaker opinion (the saved overrides) may show through where the session had none: put
        # back the value the stage had.
        again = {b.name: b for b in edit.before if b.composed is not None and
                 _differs(self._composed(edit.path, b.name), b.composed)}
        if again:
            def put_back() -> None:
                with Sdf.ChangeBlock():
                    spec = Sdf.CreatePrimInLayer(layer, edit.path)
                    for name, before in again.items():
                        attr = layer.GetAttributeAtPath(Sdf.Path(edit.path).AppendProperty(name))
                        if attr is None:
                            attribute = self.stage.GetPrimAtPath(edit.path).GetAttribute(name)
                            attr = Sdf.AttributeSpec(spec, name, attribute.GetTypeName(), attribute.GetVariability())
                        attr.default = before.composed

            self._reconcile(put_back, (edit.path,) if edit.resync else ())
        self._restore(kept)
        self.unsaved = max(0, self.unsaved - 1)
        log.info("undone: %s", edit.label)
        return edit.label

    def _before(self, path: str, name: str) -> _Before:
        attr = self.layer.GetAttributeAtPath(Sdf.Path(path).AppendProperty(name))
        composed = self._composed(path, name)
        if attr is None:
            return _Before(name, False, composed=composed)
        default = attr.default if attr.HasDefaultValue() else None
        return _Before(name, True, attr.typeName, attr.variability, default, composed)

    def _composed(self, path: str, name: str) -> Any:
        attribute = self.stage.GetPrimAtPath(path).GetAttribute(name)
        return attribute.Get() if attribute and attribute.HasAuthoredValue() else None

    def _reconcile(self, write: Any, resync: tuple[str, ...]) -> ReloadResult:
        try:
            return self.reloader.apply_edit(write, resync)
        except Tf.ErrorException as error:
            raise OverridesError(f"USD refused the edit: {error}") from None

    def _transforms(self, path: str) -> dict[int, tuple[Any, Any, Any]]:
        """The TRS of the entity at `path` and its descendants, to put back after a reconcile."""
        from engine.components.transform import Transform

        world = self.world
        entity = world.entity(path)
        if entity is None:
            return {}
        out = {}
        for e in [entity, *world.descendants(entity)]:
            t = world.try_component(e, Transform)
            if t is not None:
                out[e] = (t.translation, t.rotation, t.scale)
        return out

    def _restore(self, kept: dict[int, tuple[Any, Any, Any]]) -> None:
        from engine.components.transform import Transform

        for entity, (translation, rotation, scale) in kept.items():
            t = self.world.try_component(entity, Transform) if entity in self.world else None
            if t is not None and (t.translation != translation or t.rotation != rotation or t.scale != scale):
                t.set_trs(translation, rotation, scale)

    # -- what the inspector edits -------------------------------------------------------------

    def set_transform(self, path: str, translation: Iterable[float], rotation: Iterable[float],
                      scale: Iterable[float], *, coalesce: bool = False) -> ReloadResult:
        """Give the entity at `path` the local `translation` (3,), `rotation` quaternion
        (w, x, y, z) and `scale` (3,) -- the engine's values (Y-up, metres at the roots), as its
        Transform holds them -- by authoring the prim's xform ops."""
        from engine.scene.xform import compose, decompose, stage_correction

        prim = self.stage.GetPrimAtPath(path)
        if not prim or not prim.IsA(UsdGeom.Xformable):
            raise OverridesError(f"{path}: not a transformable prim")
        local = compose(tuple(translation), tuple(rotation), tuple(scale))
        if prim.GetParent().IsPseudoRoot():  # the loader corrects roots for upAxis and metersPerUnit
            local = np.linalg.inv(stage_correction(self.loaded.up_axis, self.loaded.meters_per_unit)) @ local
        trs = decompose(local)
        w, x, y, z = trs.rotation
        order = Sdf.ValueTypeNames.TokenArray
        return self.author(path, {
            TRANSLATE: (Gf.Vec3d(*trs.translation), Sdf.ValueTypeNames.Double3),
            ORIENT: (Gf.Quatf(float(w), Gf.Vec3f(float(x), float(y), float(z))), Sdf.ValueTypeNames.Quatf),
            SCALE: (Gf.Vec3f(*trs.scale), Sdf.ValueTypeNames.Float3),
            "xformOpOrder": ([TRANSLATE, ORIENT, SCALE], order),
        }, f"{path} transform", coalesce=coalesce)

    def check_setting(self, settings: Any, name: str, value: Any) -> None:
        """SettingError with the field's rule when `value` is not valid for field `name` of the
        settings object `settings` (checked on a copy with the value set, so bounds that name other
        fields are checked too)."""
        import copy

        f = schema.field(type(settings), name)
        trial = copy.copy(settings)
        setattr(trial, name, value)
        rule = schema.breaks(f, value, trial, self.catalog)
        if rule is not None:
            raise SettingError(schema.Problem(f, value, rule).message)

    def set_setting(self, camera_path: str, settings: Any, name: str, value: Any, *,
                    coalesce: bool = False) -> ReloadResult:
        """Author field `name` of the camera's settings `settings` (a component of the camera at
        `camera_path`) as ``engine:<key>:<name>``; SettingError (nothing authored) when the value
        breaks the field's rule, with the rule."""
        self.check_setting(settings, name, value)
        f = schema.field(type(settings), name)
        key = type(settings).key
        return self.author(camera_path, {f"engine:{key}:{name}": (value, SETTING_TYPES[f.kind])},
                           f"{key}.{name} = {value!r}", coalesce=coalesce)

    def set_visible(self, path: str, visible: bool) -> ReloadResult:
        """Show or hide the prim at `path` (and what is below it)."""
        token = UsdGeom.Tokens.inherited if visible else UsdGeom.Tokens.invisible
        return self.author(path, {"visibility": (token, Sdf.ValueTypeNames.Token)},
                           f"{path} {'shown' if visible else 'hidden'}", resync=True)

    def set_input(self, path: str, name: str, value: Any, *, coalesce: bool = False) -> ReloadResult:
        """Author attribute `name` (``inputs:intensity``, ``inputs:diffuseColor``...) of the prim at
        `path` (a light, a shader) with the attribute's own type."""
        attribute = self.stage.GetPrimAtPath(path).GetAttribute(name)
        if not attribute:
            raise OverridesError(f"{path}.{name}: no such attribute")
        return self.author(path, {name: (value, attribute.GetTypeName())}, f"{path}.{name}", coalesce=coalesce)

    def set_script_param(self, path: str, script_id: str, name: str, kind: str, value: Any, *,
                         coalesce: bool = False) -> ReloadResult:
        """Author parameter `name` (of kind `kind`, engine/scripts/params.py) of script `script_id`
        on the prim at `path` as ``engine:<script id>:<name>``."""
        type_name = PARAM_TYPES.get(kind)
        if type_name is None:
            raise OverridesError(f"{path}: {script_id}.{name} is a {kind}, which cannot be set from USD")
        return self.author(path, {f"engine:{script_id}:{name}": (value, type_name)}, f"{script_id}.{name}",
                           coalesce=coalesce)

    # -- saving -------------------------------------------------------------------------------

    def edits(self) -> list[tuple[str, str, Any]]:
        """(prim path, attribute, value) of every value the session layer holds, in path order."""
        out: list[tuple[str, str, Any]] = []

        def visit(path: Any) -> None:
            if path.IsPropertyPath():
                attr = self.layer.GetAttributeAtPath(path)
                if attr is not None and attr.HasDefaultValue():
                    out.append((str(path.GetPrimPath()), path.name, attr.default))

        self.layer.Traverse(Sdf.Path.absoluteRootPath, visit)
        return sorted(out, key=lambda e: (e[0], e[1]))

    def save(self) -> Path:
        """Write the session layer's values into the overrides file (added to what it holds);
        returns its path. OverridesError naming the file when it cannot be written."""
        target_path = self.path
        edits = self.edits()
        try:
            target = Sdf.Layer.FindOrOpen(str(target_path)) if target_path.exists() else None
            if target is None:
                target = Sdf.Layer.CreateNew(str(target_path))
            if target is None:
                raise OverridesError(f"{target_path}: cannot create the overrides file")
            with Sdf.ChangeBlock():
                for path, name, value in edits:
                    source = self.layer.GetAttributeAtPath(Sdf.Path(path).AppendProperty(name))
                    spec = Sdf.CreatePrimInLayer(target, path)
                    attr = target.GetAttributeAtPath(Sdf.Path(path).AppendProperty(name))
                    if attr is not None and attr.typeName != source.typeName:
                        spec.RemoveProperty(attr)
                        attr = None
                    if attr is None:
                        attr = Sdf.AttributeSpec(spec, name, source.typeName, source.variability)
                    attr.default = value
                target.documentation = (f"Overrides of {Path(self.loaded.root_layer).name}, saved by the Speculum "
                                        "inspector; sublayered into the scene's session layer when it opens.")
            if not target.Save():
                raise OverridesError(f"{target_path}: USD could not write the overrides file")
        except Tf.ErrorException as error:
            raise OverridesError(f"{target_path}: cannot write the overrides: {_first_line(error)}") from None
        except OSError as error:
            raise OverridesError(f"{target_path}: cannot write the overrides: {error.strerror}") from None
        self.unsaved = 0
        log.info("overrides saved: %s (%d value(s))", target_path, len(edits))
        return target_path


def _usd_value(value: Any, type_name: Any) -> Any:
    """`value` as the Python type USD takes for `type_name` (tuples and glm vectors to Gf)."""
    if isinstance(value, Gf.Quatf | Gf.Quatd | Gf.Quath):
        return value
    python = type_name.type.pythonClass
    if python is None or isinstance(value, python):
        return value
    if type_name in (Sdf.ValueTypeNames.Token, Sdf.ValueTypeNames.String):
        return str(value)
    if type_name == Sdf.ValueTypeNames.TokenArray:
        return list(value)
    try:
        if hasattr(value, "__len__") and not isinstance(value, str):
            return python(*[float(c) if not isinstance(c, int | np.integer) else c for c in value])
        return python(value)
    except (TypeError, Tf.ErrorException):
        return value


def _differs(a: Any, b: Any) -> bool:
    if a is None or b is None:
        return a is not b
    try:
        if isinstance(a, float) and isinstance(b, float):
            return not math.isclose(a, b, rel_tol=1e-6, abs_tol=1e-9)
        return bool(a != b)
    except Exception:
        return True


def _first_line(error: Exception) -> str:
    text = str(error).strip().splitlines()
    return text[0] if text else type(error).__name__


__all__ = ["Edit", "Overrides", "OverridesError", "overrides_path"]
