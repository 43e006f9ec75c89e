"""Opening a scene the way every command does: load it, attach its scripts, apply --set / --view,
start its timeline.

`speculum render`, `check`, `scripts` and `play` all start here, so a scene behaves the same in each.
"""

from __future__ import annotations

import copy
import dataclasses
from pathlib import Path
from typing import TYPE_CHECKING, Any

from engine import resources
from engine.settings import Catalog, SettingError, default_catalog

if TYPE_CHECKING:
    from engine.scene.animation import Animator
    from engine.scene.load import LoadedScene
    from engine.world import World


class SessionError(Exception):
    """The scene or the command-line settings cannot be used: one message for the user."""


def open_scene(
    scene: Path | None, camera: str | None = None, *, trust: bool = False, scripts: bool = True,
    subdivision_level: int | None = None,
) -> tuple[World, LoadedScene]:
    """Load `scene` (default: the demo scene) into a new World and attach the scripts its prims
    name (`scripts`); the scene folder's own scripts run only if `trust` or the user's config
    trusts that folder. `subdivision_level`: every subdivision surface's level (None: per mesh)."""
    from engine.scene.load import SceneError, load_scene
    from engine.scripts import attach_scene_scripts
    from engine.world import World

    path = scene if scene is not None else resources.demo_scene()
    world = World(path.stem)
    try:
        loaded = load_scene(path, world, camera=camera, subdivision_level=subdivision_level)
    except SceneError as error:
        world.close()
        raise SessionError(str(error)) from None
    if scripts:
        attach_scene_scripts(world, loaded.root_layer, trust=trust)
    return world, loaded


def apply_camera_overrides(
    world: World, overrides: list[str], view: str | None = None, catalog: Catalog | None = None
) -> None:
    """Apply `--set NAME.FIELD=VALUE` overrides (and `--view`) to the active camera's settings,
    adding a settings component the camera lacks. Every value is checked by the settings schema of
    `catalog` (default: the built-in pipeline's) before any is applied: SessionError naming the
    override and the valid values."""
    catalog = catalog if catalog is not None else default_catalog()
    try:
        parsed = [catalog.parse_override(text) for text in overrides]
        if view is not None:
            parsed.append(catalog.parse_override(f"lighting.view={view}"))
    except SettingError as error:
        raise SessionError(str(error)) from None
    if not parsed:
        return
    camera = world.active_camera
    if camera is None:
        raise SessionError("--set/--view need a camera, and the scene has none")
    # Checked on copies: a rejected override leaves the camera as it was.
    present: dict[type, Any] = {cls: c for cls in catalog if (c := world.try_component(camera, cls)) is not None}
    edited: dict[type, Any] = {cls: copy.copy(c) for cls, c in present.items()}
    try:
        catalog.apply(edited, parsed)
    except SettingError as error:
        raise SessionError(str(error)) from None
    for cls, settings in edited.items():
        if cls in present:
            for f in dataclasses.fields(settings):
                setattr(present[cls], f.name, getattr(settings, f.name))
        else:
            world.add_component(camera, settings)


def start_animation(world: World, loaded: LoadedScene, time: float | None = None, *, loop: bool = False) -> Animator:
    """Set ``world.timeline`` to the stage's range and rate with the play head at `time` (default:
    the start) and return the Animator that samples the scene's time-varying values there
    (engine/scene/animation.py; App(animator=...) runs it each frame)."""
    from engine.scene.animation import Animator, stage_range

    start, end, rate = stage_range(loaded.stage)
    timeline = world.timeline
    timeline.start, timeline.end, timeline.rate, timeline.loop = start, end, rate, loop
    timeline.seek(start if time is None else time)
    animator = Animator(world, loaded)
    timeline.animated = animator.animated
    return animator
