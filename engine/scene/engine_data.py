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
- ``engine:<effect>:<field>`` on a Camera: overrides a field of the camera's effect settings
  (``engine:tonemap:exposure = 1.5``); ``engine:<effect>:enabled = false`` removes the effect.
- Anything else under ``engine:`` (an unknown name, an effect setting on a non-camera prim, a
  parameter of a script the prim does not list, a value of the wrong type) is a warning naming the
  prim and the attribute, and is ignored.
"""

from __future__ import annotations

import dataclasses
import re
from typing import Any

from pxr import Usd

from engine.components.effects import EFFECTS
from engine.components.scene import ScriptSpec
from engine.scene.problems import Problems

PREFIXES = ("engine:", "userProperties:engine:")


def engine_properties(prim: Any) -> dict[str, Any]:
    """Name after ``engine:`` -> the authored property (attribute or relationship), ``engine:``
    spelling first, then Blender's ``userProperties:engine:`` for names not already there."""
    found: dict[str, Any] = {}
    for namespace in ("engine", "userProperties:engine"):
        for prop in prim.GetAuthoredPropertiesInNamespace(namespace):
            name = str(prop.GetName())
            short = name[len(namespace) + 1 :]
            found.setdefault(short, prop)
    return found


def read_engine_data(
    prim: Any, time: Any, is_camera: bool, problems: Problems
) -> tuple[list[Any], ScriptSpec | None]:
    """(effect settings components for a camera, else [];  the prim's ScriptSpec or None)."""
    path = str(prim.GetPath())
    props = engine_properties(prim)
    effects = _effects(path, props, time, problems) if is_camera else []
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
        if parts[0] in EFFECTS and len(parts) == 2:
            if not is_camera:
                problems.warn(
                    f"{path}.{prop.GetName()}: effect settings apply to Camera prims only, and this is a "
                    f"{prim.GetTypeName() or 'typeless'} prim; ignored",
                    path,
                )
            continue
        if len(parts) == 2 and spec is not None and parts[0] in spec.ids:
            value = _value(prop, time)
            spec.params.setdefault(parts[0], {})[parts[1]] = (str(prop.GetName()), value)
            continue
        if len(parts) == 2 and parts[0] not in EFFECTS:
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
            f"{', '.join(EFFECTS)}); ignored",
            path,
        )
    return effects, spec


def _script_ids(path: str, prop: Any, time: Any, problems: Problems) -> list[str]:
    value = _value(prop, time)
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


def _value(prop: Any, time: Any) -> Any:
    if isinstance(prop, Usd.Relationship):
        return [str(t) for t in prop.GetTargets()]
    return prop.Get(time)


def _effects(path: str, props: dict[str, Any], time: Any, problems: Problems) -> list[Any]:
    """The default effect settings, with the prim's ``engine:<effect>:<field>`` overrides."""
    out: list[Any] = []
    for name, cls in EFFECTS.items():
        enabled = props.get(f"{name}:enabled")
        if enabled is not None:
            value = _value(enabled, time)
            if not isinstance(value, bool):
                problems.warn(f"{path}.{enabled.GetName()} = {value!r} must be a bool; ignored", path)
            elif not value:
                continue
        settings = cls()
        known = {f.name for f in dataclasses.fields(settings)}
        for short, prop in props.items():
            parts = short.split(":")
            if len(parts) != 2 or parts[0] != name or parts[1] == "enabled":
                continue
            if parts[1] not in known:
                problems.warn(
                    f"{path}.{prop.GetName()}: {name} has no setting {parts[1]!r} "
                    f"(settings: {', '.join(sorted(known | {'enabled'}))}); ignored",
                    path,
                )
                continue
            value = _value(prop, time)
            coerced = coerce(value, getattr(settings, parts[1]))
            if coerced is None:
                expected = type(getattr(settings, parts[1])).__name__
                problems.warn(
                    f"{path}.{prop.GetName()} = {value!r} has the wrong type (expected {expected}); ignored", path
                )
            else:
                setattr(settings, parts[1], coerced)
        out.append(settings)
    return out


def coerce(value: Any, current: Any) -> Any:
    """`value` as the type of the setting's `current` value, or None when it does not fit."""
    if isinstance(current, bool):
        return value if isinstance(value, bool) else None
    if isinstance(current, int | float):
        if not isinstance(value, int | float) or isinstance(value, bool):
            return None
        if isinstance(current, int) and not float(value).is_integer():
            return None
        return type(current)(value)
    if isinstance(current, str):
        return str(value) if isinstance(value, str) else None
    if isinstance(current, tuple):
        try:
            items = tuple(float(c) for c in value)
        except TypeError:
            return None
        return items if len(items) == len(current) else None
    return None
