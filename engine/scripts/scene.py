"""From ScriptSpec to running scripts: resolve the ids a scene names, check their parameters, attach.

The loader (engine/scene) gives each prim that names scripts a :class:`ScriptSpec`: the ids of
``engine:scripts`` and the raw values of ``engine:<id>:<param>`` (or their Blender spelling,
``userProperties:engine:...``). After ``load_scene``, :func:`attach_scene_scripts` turns them into
Script instances on the prims' entities; :func:`plan_scene_scripts` does the same resolution
without making anything (``speculum scripts`` lists it).

What goes wrong is reported, never raised, and the rest of the scene goes on:

- an id that is a path (``../evil``, ``/abs/x.py``): one error naming prim and id; refused;
- an unknown id, or a script whose code fails to import or construct: one error naming prim and id;
- a parameter the script does not declare, or of the wrong type: a warning naming prim and
  attribute; the default is used;
- scene-folder scripts of an untrusted folder: ONE warning listing every prim and id that did
  not run, and how to trust the folder.

An id in ``engine:scripts`` may name a columnar type (engine/components/columns.py) instead of a
script: the entity gets a row of it, its fields set like parameters. attach_scene_scripts also
makes the World run the registry's array systems (engine/systems/arrays.py), a scene folder's only
when it is trusted (one warning names those that do not run).
"""

from __future__ import annotations

import logging
from collections.abc import Collection
from dataclasses import dataclass, field
from operator import itemgetter
from pathlib import Path
from typing import Any

from engine.components.scene import ScriptSpec
from engine.scripts.base import Script, attach
from engine.scripts.params import ParamError, format_value
from engine.scripts.registry import COLUMN, SCENE, Registry, ScriptInfo, ScriptLoadError, id_problem
from engine.scripts.trust import Trust, decide, how_to_trust
from engine.settings import default_catalog
from engine.world import World

log = logging.getLogger(__name__)

RUNS = "runs"
UNTRUSTED = "not trusted"
ERROR = "error"


@dataclass(slots=True)
class ParamValue:
    """The value one parameter gets. attribute: the USD attribute it came from, None for the default."""

    name: str
    value: Any
    attribute: str | None = None

    def describe(self) -> str:
        source = self.attribute or "default"
        return f"{self.name} = {format_value(self.value)} ({source})"


@dataclass(slots=True)
class Use:
    """One script id named by one prim, resolved.

    status: ``runs``, ``not trusted`` (a scene-folder script of an untrusted folder) or ``error``
    (reason says why). params: for a script that runs, every declared parameter with the value it
    gets; otherwise the authored values as USD gave them. instance: the attached Script (after
    :func:`attach_scene_scripts`).
    """

    prim: str
    entity: int
    id: str
    status: str
    info: ScriptInfo | None = None
    params: list[ParamValue] = field(default_factory=list)
    reason: str = ""
    instance: Script | None = None


@dataclass(slots=True)
class ScriptReport:
    """What resolving a scene's scripts found. warnings and errors: one sentence each, in order
    (attach_scene_scripts also logs them)."""

    registry: Registry
    trust: Trust
    uses: list[Use] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)
    errors: list[str] = field(default_factory=list)

    @property
    def instances(self) -> list[Script]:
        return [u.instance for u in self.uses if u.instance is not None]


def scene_folder(scene: str | Path | None) -> Path | None:
    """The folder whose ``scripts/`` a scene uses: the scene file's folder (a folder is itself)."""
    if scene is None:
        return None
    path = Path(scene).expanduser().resolve()
    return path if path.is_dir() else path.parent


def plan_scene_scripts(
    world: World, scene: str | Path | None, *, trust: bool = False, registry: Registry | None = None,
    entities: Collection[int] | None = None,
) -> ScriptReport:
    """Resolve every ScriptSpec of `world` without attaching anything.

    scene: the scene file (or its folder; None: no scene-folder scripts). trust: ``--trust`` (else
    the user's config decides). registry: one built already (for that folder); then its own
    ``trusted`` decides whether scene-folder scripts load. entities: only these entities' specs
    (a hot reload's new or changed prims); None: all. Imports the classes of scripts that run
    (built-ins, packages, trusted scene scripts), never those of an untrusted folder.
    """
    folder = scene_folder(scene)
    decision = decide(folder, trust=trust)
    if registry is None:
        registry = Registry(folder, trusted=decision.trusted)
    report = ScriptReport(registry, decision)
    report.warnings.extend(registry.problems)
    for entity, spec in sorted(world.get_component(ScriptSpec), key=itemgetter(0)):
        if entities is not None and entity not in entities:
            continue
        prim = world.path_of(entity)
        for script_id in spec.ids:
            report.uses.append(_resolve(report, prim, entity, script_id, spec, folder))
        for other in spec.params:
            if other not in spec.ids and other not in default_catalog():
                for attr, _value in spec.params[other].values():
                    report.warnings.append(
                        f"{prim}: {attr}: the prim's engine:scripts does not name {other!r}; ignored"
                    )
    blocked = [u for u in report.uses if u.status == UNTRUSTED]
    if blocked and folder is not None:
        listed = ", ".join(f"{u.prim} ({u.id})" for u in blocked)
        report.warnings.append(
            f"the scene folder {folder} is not trusted, so {len(blocked)} of its script(s) do not run: "
            f"{listed}; {how_to_trust(folder)}"
        )
    idle = [info.id for info in registry.systems() if info.origin == SCENE and not info.runs]
    if idle and folder is not None:
        report.warnings.append(
            f"the scene folder {folder} is not trusted, so its array system(s) {', '.join(idle)} do not run; "
            f"{how_to_trust(folder)}"
        )
    return report


def attach_scene_scripts(
    world: World, scene: str | Path | None, *, trust: bool = False, registry: Registry | None = None,
    entities: Collection[int] | None = None,
) -> ScriptReport:
    """Resolve every ScriptSpec of `world` (see :func:`plan_scene_scripts`) and attach the scripts
    that run to their entities, in the order each prim lists them. Logs the warnings and errors
    (logger ``engine.scripts.scene``) and returns the report. Call it once, after ``load_scene``.
    """
    from engine.components.columns import columns
    from engine.systems.arrays import install_systems

    report = plan_scene_scripts(world, scene, trust=trust, registry=registry, entities=entities)
    for use in report.uses:
        if use.status != RUNS or use.info is None:
            continue
        try:
            authored = {p.name: p.value for p in use.params if p.attribute is not None}
            instance = use.info.load()(**authored)  # defaults: Script.__init__ copies them
            if use.info.kind == COLUMN:
                columns(world).add(use.entity, instance)
                continue
        except Exception as error:
            use.status, use.reason = ERROR, f"constructing it raised {type(error).__name__}: {error}"
            report.errors.append(f"{use.prim}: script {use.id!r} ({use.info.label}): {use.reason}")
            continue
        attach(world, use.entity, instance)
        use.instance = instance
    report.errors.extend(install_systems(world, report.registry))
    for message in report.warnings:
        log.warning("%s", message)
    for message in report.errors:
        log.error("%s", message)
    return report


def _resolve(report: ScriptReport, prim: str, entity: int, script_id: str, spec: ScriptSpec,
             folder: Path | None) -> Use:
    authored = spec.params.get(script_id, {}) if isinstance(script_id, str) else {}
    raw = [ParamValue(name, value, attr) for name, (attr, value) in authored.items()]

    def error(reason: str, info: ScriptInfo | None = None) -> Use:
        report.errors.append(f"{prim}: {reason}")
        return Use(prim, entity, str(script_id), ERROR, info, raw, reason)

    problem = id_problem(script_id)
    if problem is not None:
        return error(f"engine:scripts names {script_id!r}, which is {problem}; refused")
    info = report.registry.get(script_id)
    if info is None:
        known = ", ".join(report.registry.ids()) or "none"
        return error(
            f"engine:scripts names unknown script {script_id!r} (known: {known}; a package's script needs "
            "that package installed)"
        )
    if info.origin == SCENE and not info.runs:
        return Use(prim, entity, script_id, UNTRUSTED, info, raw)
    try:
        declared = info.params()
    except ScriptLoadError as exc:
        return error(f"script {script_id!r} ({info.label}) could not be loaded: {exc}", info)
    values = {name: ParamValue(name, param.default) for name, param in declared.items()}
    for name, (attr, value) in authored.items():
        param = declared.get(name)
        if param is None:
            names = ", ".join(declared) or "none"
            report.warnings.append(
                f"{prim}: {attr}: script {script_id} has no parameter {name!r} (parameters: {names}); ignored"
            )
            continue
        try:
            values[name] = ParamValue(name, param.coerce(value, folder), attr)
        except ParamError as exc:
            report.warnings.append(
                f"{prim}: {attr} = {format_value(value)}: {script_id}.{name} {exc}; "
                f"using the default {format_value(param.default)}"
            )
    return Use(prim, entity, script_id, RUNS, info, list(values.values()))
