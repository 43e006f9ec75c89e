"""`speculum check`: what the engine made of a scene, what it skipped and why, as plain text.

:func:`build_report` counts what a load put in the World (entities, drawn meshes, instanced
draws, materials, lights, cameras, textures, scripts) and gathers what LoadedScene recorded
(skipped prims with their reason, warnings, errors, unsupported features). :meth:`SceneReport.text`
formats it; :attr:`SceneReport.exit_status` is 1 when the load met an error (an unreadable file, a
USD error), else 0. tools/conformance.py uses the same report for docs/conformance.md.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from engine.components.effects import Lighting
from engine.components.render import (
    DEFAULT_MATERIAL,
    Camera,
    DirectionalLight,
    Environment,
    LocalLight,
    MeshRenderer,
    PointInstances,
)
from engine.components.scene import ScriptSpec
from engine.scene.animation import AnimationSummary
from engine.scene.lights import UNUSED_DOME
from engine.scene.load import DEFAULT_CAMERA, LoadedScene
from engine.scene.problems import ERROR, Problem
from engine.world import World

#: The kinds of light a report counts, in the order it lists them (see light_kind).
LIGHT_KINDS = ("distant", "sphere", "point", "spot", "rect", "disk", "cylinder", "line")
#: How many example prim paths a report line lists.
EXAMPLES = 3


@dataclass(slots=True)
class SceneReport:
    """Counts and findings of one loaded scene (see the module docstring)."""

    scene: Path
    entities: int = 0
    mesh_renderers: int = 0
    hidden_meshes: int = 0
    distinct_meshes: int = 0
    triangles: int = 0
    instancers: int = 0
    instance_batches: int = 0
    instances: int = 0
    materials: int = 0
    textured_materials: int = 0
    textures: int = 0
    missing_textures: list[str] = field(default_factory=list)
    cameras: list[str] = field(default_factory=list)
    active_camera: str | None = None
    distant_lights: int = 0
    lights: Counter[str] = field(default_factory=Counter)
    default_rig: bool = False
    environments: list[str] = field(default_factory=list)
    #: What is time-varying (engine/scene/animation.py).
    animation: AnimationSummary = field(default_factory=AnimationSummary)
    scripts: Counter[str] = field(default_factory=Counter)
    #: One line per skeleton that deforms meshes (engine/systems/skinning.py describe_skeletons).
    skeletons: list[str] = field(default_factory=list)
    #: (scheme, level) -> how many distinct subdivision meshes were refined so (level 0: drawn as the cage)
    subdivision: Counter[tuple[str, int]] = field(default_factory=Counter)
    skipped: list[tuple[str, str]] = field(default_factory=list)
    problems: list[Problem] = field(default_factory=list)

    @property
    def errors(self) -> list[Problem]:
        return [p for p in self.problems if p.severity == ERROR]

    @property
    def warnings(self) -> list[Problem]:
        return [p for p in self.problems if p.severity != ERROR]

    @property
    def unsupported(self) -> list[str]:
        """The distinct unsupported features met, in the order first met."""
        return list(dict.fromkeys(p.feature for p in self.problems if p.feature))

    @property
    def exit_status(self) -> int:
        return 1 if self.errors else 0

    def text(self) -> str:
        """The report as ``speculum check`` prints it."""
        scripts = ", ".join(f"{name} x{count}" for name, count in sorted(self.scripts.items())) or "none"
        cameras = ", ".join(self.cameras) or "none"
        lines = [
            f"scene: {self.scene}",
            f"entities: {self.entities}",
            f"meshes: {self.mesh_renderers} ({self.distinct_meshes} distinct, {self.triangles:,} triangles"
            + (f", {self.hidden_meshes} invisible" if self.hidden_meshes else "")
            + ")",
            f"instancers: {self.instancers} ({self.instance_batches} instanced draws, {self.instances:,} instances)",
            f"materials: {self.materials} ({self.textured_materials} textured)",
            f"textures: {self.textures} files"
            + (f" ({len(self.missing_textures)} missing or unreadable: {_some(self.missing_textures)})"
               if self.missing_textures else ""),
            f"cameras: {len(self.cameras)} ({cameras}); active: {self.active_camera or 'none'}"
            + (" (made to frame the scene)" if self.active_camera == DEFAULT_CAMERA else ""),
            f"lights: {sum(self.lights.values())}"
            + (f" ({', '.join(f'{self.lights[kind]} {kind}' for kind in LIGHT_KINDS if self.lights[kind])})"
               if self.lights else ""),
            f"environment: {', '.join(self.environments) or 'none'}",
            f"animation: {self.animation.text()}",
        ]
        if self.default_rig:
            lines.append(
                "default light rig: added (no light the engine draws and no DomeLight): a key light that "
                "follows the camera over a soft uniform environment; --set lighting.default_light=false "
                "turns it off"
            )
        lines += [
            f"scripts: {scripts}",
        ]
        if self.skeletons:
            lines.append(f"skeletons: {len(self.skeletons)}")
            lines += [f"  {line}" for line in self.skeletons]
        if self.subdivision:
            kinds = ", ".join(f"{count} {scheme} level {level}"
                              for (scheme, level), count in sorted(self.subdivision.items()))
            lines.append(f"subdivision: {sum(self.subdivision.values())} meshes ({kinds})")
        if self.skipped:
            reasons: dict[str, list[str]] = {}
            for path, why in self.skipped:
                reasons.setdefault(why, []).append(path)
            lines.append(f"skipped: {len(self.skipped)}")
            lines += [f"  {why}: {len(paths)} ({_some(paths)})" for why, paths in reasons.items()]
        if self.unsupported:
            lines.append(f"unsupported: {', '.join(self.unsupported)}")
        lines.append(f"warnings: {len(self.warnings)}")
        lines += [f"  {p.message}" for p in self.warnings]
        lines.append(f"errors: {len(self.errors)}")
        lines += [f"  {p.message}" for p in self.errors]
        return "\n".join(lines)


    def to_json(self) -> dict[str, Any]:
        """The report as ``speculum check --json`` writes it (docs/check-json.md, JSON_SCHEMA)."""
        return {
            "schema": JSON_SCHEMA_ID,
            "scene": str(self.scene),
            "exit_status": self.exit_status,
            "entities": self.entities,
            "meshes": {"renderers": self.mesh_renderers, "distinct": self.distinct_meshes,
                       "triangles": self.triangles, "invisible": self.hidden_meshes},
            "instancers": {"count": self.instancers, "draws": self.instance_batches, "instances": self.instances},
            "materials": {"count": self.materials, "textured": self.textured_materials},
            "textures": {"files": self.textures, "missing": list(self.missing_textures)},
            "cameras": {"paths": list(self.cameras), "active": self.active_camera,
                        "made": self.active_camera == DEFAULT_CAMERA},
            "lights": {kind: self.lights[kind] for kind in LIGHT_KINDS if self.lights[kind]},
            "distant_lights": self.distant_lights,
            "default_light_rig": self.default_rig,
            "environments": list(self.environments),
            "animation": {"attributes": dict(self.animation.attributes), "prims": self.animation.prims,
                          "start": self.animation.start, "end": self.animation.end, "rate": self.animation.rate},
            "skeletons": list(self.skeletons),
            "subdivision": [{"scheme": scheme, "level": level, "meshes": count}
                            for (scheme, level), count in sorted(self.subdivision.items())],
            "scripts": dict(sorted(self.scripts.items())),
            "skipped": [{"prim": path, "why": why} for path, why in self.skipped],
            "unsupported": self.unsupported,
            "warnings": [_problem_json(p) for p in self.warnings],
            "errors": [_problem_json(p) for p in self.errors],
        }


#: The "schema" value of the JSON report; bumped when a field changes meaning or goes away.
JSON_SCHEMA_ID = "speculum-check/1"


def _problem_json(problem: Problem) -> dict[str, Any]:
    return {"message": problem.message, "prim": problem.prim, "attribute": problem_attribute(problem),
            "feature": problem.feature, "source": problem.source}


def problem_attribute(problem: Problem) -> str | None:
    """The attribute (or relationship, or metadata field) a problem names, from its message's
    ``/prim/path.attribute:`` opening, or None."""
    if problem.prim is None:
        return None
    head = problem.message.split(" ", 1)[0].rstrip(":,")
    if head.startswith(problem.prim + ".") and len(head) > len(problem.prim) + 1:
        return head[len(problem.prim) + 1:]
    return None


def light_kind(light: LocalLight) -> str:
    """How a report names `light`: its UsdLux type in short (``sphere``, ``rect``...), ``spot`` for
    a shaped one, ``point`` for a treatAsPoint sphere, ``line`` for a treatAsLine cylinder."""
    if light.shaping:
        return "spot"
    if light.point:
        return "point" if light.shape == "sphere" else "line"
    return light.shape


def _some(items: list[str]) -> str:
    shown = ", ".join(items[:EXAMPLES])
    return shown + (", ..." if len(items) > EXAMPLES else "")


def build_report(world: World, loaded: LoadedScene) -> SceneReport:
    """The SceneReport of `world` just after `loaded` filled it."""
    from engine.scene.animation import Animator
    from engine.systems.skinning import describe_skeletons

    report = SceneReport(scene=loaded.root_layer, entities=len(world))
    report.animation = Animator(world, loaded).summary
    used: set[str] = set()
    for _, renderer in world.get_component(MeshRenderer):
        report.mesh_renderers += 1
        report.hidden_meshes += not renderer.visible
        used.add(renderer.mesh)
    for _, instances in world.get_component(PointInstances):
        report.instancers += 1
        for batch in instances.batches:
            report.instance_batches += 1
            report.instances += len(batch.matrices)
            used.add(batch.mesh)
    report.distinct_meshes = len(used)
    report.triangles = sum(len(world.meshes[key].indices) for key in used if key in world.meshes)
    named = [m for key, m in world.materials.items() if key != DEFAULT_MATERIAL]
    report.materials = len(named)
    report.textured_materials = sum(1 for m in named if m.textures)
    report.textures = len([key for key in world.textures if not key.endswith("#linear")])
    report.missing_textures = [str(f) for f in loaded.failed_textures]
    report.cameras = [world.path_of(e) for e, _ in world.get_component(Camera)]
    report.active_camera = loaded.camera
    report.distant_lights = len(world.get_component(DirectionalLight))
    if report.distant_lights:
        report.lights["distant"] = report.distant_lights
    for _, light in world.get_component(LocalLight):
        report.lights[light_kind(light)] += 1
    camera = world.entity(loaded.camera) if loaded.camera else None
    lighting = world.try_component(camera, Lighting) if camera is not None else None
    lighting = lighting if lighting is not None else Lighting()
    report.default_rig = bool(lighting.default_light) and not report.lights and not world.get_component(Environment)
    for entity, environment in world.get_component(Environment):
        what = "textured" if environment.texture else f"colour {tuple(round(c, 3) for c in environment.color)}"
        report.environments.append(f"{world.path_of(entity)} ({what}, intensity {environment.intensity:g})")
    report.environments += [f"{path} (not used: one DomeLight is drawn)" for path, why in loaded.skipped
                            if why == UNUSED_DOME]
    for _, spec in world.get_component(ScriptSpec):
        report.scripts.update(spec.ids)
    report.subdivision = Counter(loaded.subdivided.values())
    report.skeletons = describe_skeletons(world)
    report.skipped = list(loaded.skipped)
    report.problems = list(loaded.problems)
    return report
