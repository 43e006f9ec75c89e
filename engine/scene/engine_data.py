"""Engine data authored in USD: typed attributes in the ``engine:`` namespace -> components.

Two spellings are read, the first winning when both are authored (docs/usd.md has an example):

- ``engine:...`` — what a USD tool (usdview, Houdini, a script) writes;
- ``userProperties:engine:...`` — what Blender's USD exporter writes for an object's custom
  property named ``engine:...`` (Blender puts custom properties under ``userProperties:``).

Names under the namespace:

- ``engine:scripts``: the ids of the scripts on the prim, in order, as ``string[]`` (a ``string``
  holding ids separated by commas or spaces is accepted too: Blender has no string-array property).
  Becomes a :class:`ScriptSpec`; the scripts are resolved and made later (engine/scripts/).
- ``engine:<id>:<param>``: a parameter of the prim's script ``<id>``, kept with its attribute name
  and value as USD gives it (a relationship gives its target paths as strings) in
  ``ScriptSpec.params``; the script registry checks names and types against the script's class.
- ``engine:subdivision:level`` (int) on a Mesh: the level its subdivision surface is refined to
  (engine/scene/subdiv.py; 0 draws the cage).
- ``engine:light:shadows`` (bool) and ``engine:light:range`` (metres) on a light: whether it casts
  shadows (otherwise the renderer's budget decides) and how far it reaches (otherwise its
  intensity decides); read by engine/scene/lights.py.
- ``engine:<key>:<field>`` on a Camera: a field of the camera's settings of that key (``engine:
  tonemap:exposure = 1.5``; ``engine:ssr:enabled = false`` turns SSR off), converted and checked by
  the settings schema (engine/settings.py): a value of the wrong kind or out of its range is a
  warning naming the prim, the attribute, the value and the valid range, and the default is used.
- Anything else under ``engine:`` (an unknown name, an effect setting on a non-camera prim, a
  parameter of a script the prim does not list, a value of the wrong type) is a warning naming the
  prim and the attribute, and is ignored.
"""

from __future__ import annotations

import re
from typing import Any

from pxr import Usd, UsdGeom, UsdLux

from engine.components.scene import ScriptSpec
from engine.scene import read
from engine.scene.problems import Problems
from engine.settings import Catalog, fields

PREFIXES = ("engine:", "userProperties:engine:")
#: ``engine:light:<name>`` a light prim may carry (engine/scene/lights.py reads them).
LIGHT_DATA = ("shadows", "range")


def engine_properties(prim: Any, names: list[str] | None = None) -> dict[str, Any]:
    """Name after ``engine:`` -> the authored property (attribute or relationship), ``engine:``
    spelling first, then Blender's ``userProperties:engine:`` for names not already there.
    `names`: the prim's authored property names (Usd.Prim.GetAuthoredPropertyNames, sorted as USD
    sorts them), when the caller has them; most prims have none in the namespace, and cost one
    scan of that list."""
    if names is None:
        names = prim.GetAuthoredPropertyNames()
    found: dict[str, Any] = {}
    for prefix in PREFIXES:
        for name in names:
            short = name[len(prefix):]
            if name.startswith(prefix) and short not in found:
                attribute = prim.GetAttribute(name)
                found[short] = attribute if attribute else prim.GetRelationship(name)
    return found


def read_engine_data(
    prim: Any, time: Any, is_camera: bool, problems: Problems, catalog: Catalog, names: list[str] | None = None
) -> tuple[list[Any], ScriptSpec | None]:
    """(the settings components of `catalog` for a camera, else [];  the prim's ScriptSpec or None).
    `names`: the prim's authored property names, when the caller has them."""
    props = engine_properties(prim, names)
    if not props and not is_camera:
        return [], None
    path = str(prim.GetPath())
    effects = _effects(path, props, time, problems, catalog) if is_camera else []
    if not props:
        return effects, None

    spec: ScriptSpec | None = None
    scripts = props.get("scripts")
    if scripts is not None:
        spec = ScriptSpec(ids=_script_ids(path, scripts, time, problems))
    for short, prop in props.items():
        parts = short.split(":")
        if short == "scripts":
            continue
        if short == "subdivision:level" and prim.IsA(UsdGeom.Mesh):
            continue  # read by engine/scene/mesh.py (engine/scene/subdiv.py)
        if parts[0] in catalog and len(parts) == 2:
            if not is_camera:
                problems.warn(
                    f"{path}.{prop.GetName()}: effect settings apply to Camera prims only, and this is a "
                    f"{prim.GetTypeName() or 'typeless'} prim; ignored",
                    path,
                )
            continue
        if parts[0] == "light" and len(parts) == 2:
            if parts[1] not in LIGHT_DATA or not prim.HasAPI(UsdLux.LightAPI):
                what = "a light" if prim.HasAPI(UsdLux.LightAPI) else f"a {prim.GetTypeName() or 'typeless'} prim"
                problems.warn(
                    f"{path}.{prop.GetName()}: engine:light:<name> is one of {', '.join(LIGHT_DATA)} on a light, "
                    f"and this is {what}; ignored",
                    path,
                )
            continue  # read by engine/scene/lights.py
        if len(parts) == 2 and spec is not None and parts[0] in spec.ids:
            value = _value(prop, time, problems)
            spec.params.setdefault(parts[0], {})[parts[1]] = (str(prop.GetName()), value)
            continue
        if len(parts) == 2 and parts[0] not in catalog:
            listed = ", ".join(spec.ids) if spec is not None and spec.ids else "none"
            problems.warn(
                f"{path}.{prop.GetName()}: names script {parts[0]!r}, which the prim's engine:scripts does not "
                f"list (scripts: {listed}); ignored",
                path,
            )
            continue
        problems.warn(
            f"{path}.{prop.GetName()}: unknown engine attribute (expected engine:scripts, "
            f"engine:<script>:<param> or, on a camera, engine:<effect>:<field> with effect one of "
            f"{', '.join(catalog.types)}); ignored",
            path,
        )
    return effects, spec


def _script_ids(path: str, prop: Any, time: Any, problems: Problems) -> list[str]:
    value = _value(prop, time, problems)
    if isinstance(value, str):
        return [v for v in re.split(r"[\s,]+", value) if v]
    if hasattr(value, "__iter__") and all(isinstance(v, str) for v in value):
        return [str(v) for v in value]
    type_name = prop.GetTypeName() if isinstance(prop, Usd.Attribute) else "rel"
    problems.warn(
        f"{path}.{prop.GetName()}: must be a string[] (or a string) of script ids, got {type_name} "
        f"{value!r}; no scripts",
        path,
    )
    return []


def _value(prop: Any, time: Any, problems: Problems) -> Any:
    """The authored value of `prop` (a relationship's target paths), or None when it cannot be read."""
    if isinstance(prop, Usd.Relationship):
        return [str(t) for t in prop.GetTargets()]
    value = read.get(prop, time, problems)
    return None if value is read.MISSING else value


def _effects(path: str, props: dict[str, Any], time: Any, problems: Problems, catalog: Catalog) -> list[Any]:
    """Every settings type of `catalog` at its defaults, with the prim's ``engine:<key>:<field>``
    values set through the schema (a value of the wrong kind, or one that breaks its rule, is a
    warning naming the attribute, and the default is used)."""
    out: list[Any] = []
    for key, cls in catalog.types.items():
        known = {f.name for f in fields(cls)}
        authored: dict[str, Any] = {}
        attributes: dict[str, str] = {}
        for short, prop in props.items():
            parts = short.split(":")
            if len(parts) != 2 or parts[0] != key:
                continue
            if parts[1] not in known:
                problems.warn(
                    f"{path}.{prop.GetName()}: {key} has no setting {parts[1]!r} "
                    f"(settings: {', '.join(sorted(known))}); ignored",
                    path,
                )
                continue
            value = _value(prop, time, problems)
            if value is not None:
                authored[parts[1]] = value
            attributes[parts[1]] = str(prop.GetName())
        settings = cls()
        for name, why in catalog.assign(settings, authored):
            problems.warn(f"{path}.{attributes[name]} = {_shown(authored[name])}: {why}", path)
        out.append(settings)
    return out


def _shown(value: Any) -> str:
    """An authored value for a message: floats as USD's single precision shows them (0.01, not
    0.009999999776482582), anything else by its repr, cut short."""
    text = f"{value:.7g}" if isinstance(value, float) else repr(value)
    return text if len(text) <= 60 else text[:57] + "..."
