"""Opening a scene the way every command does: load it, attach its scripts, apply --set / --view.

`speculum render`, `check`, `scripts` and `play` all start here, so a scene behaves the same in each.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

from engine import resources
from engine.components.effects import EFFECTS
from engine.settings import SettingError, apply_override, parse_override

if TYPE_CHECKING:
    from engine.scene.load import LoadedScene
    from engine.world import World


class SessionError(Exception):
    """The scene or the command-line settings cannot be used: one message for the user."""


def open_scene(
    scene: Path | None, camera: str | None = None, *, trust: bool = False, scripts: bool = True
) -> tuple[World, LoadedScene]:
    """Load `scene` (default: the demo scene) into a new World and attach the scripts its prims
    name (`scripts`); the scene folder's own scripts run only if `trust` or the user's config
    trusts that folder."""
    from engine.scene.load import SceneError, load_scene
    from engine.scripts import attach_scene_scripts
    from engine.world import World

    path = scene if scene is not None else resources.demo_scene()
    world = World(path.stem)
    try:
        loaded = load_scene(path, world, camera=camera)
    except SceneError as error:
        world.close()
        raise SessionError(str(error)) from None
    if scripts:
        attach_scene_scripts(world, loaded.root_layer, trust=trust)
    return world, loaded


def apply_camera_overrides(world: World, overrides: list[str], view: str | None = None) -> None:
    """Apply `--set NAME.FIELD=VALUE` overrides (and `--view`) to the active camera's settings,
    adding a settings component the camera lacks."""
    try:
        parsed = [parse_override(text) for text in overrides]
        if view is not None:
            parsed.append(parse_override(f"lighting.view={view}"))
    except SettingError as error:
        raise SessionError(str(error)) from None
    if not parsed:
        return
    camera = world.active_camera
    if camera is None:
        raise SessionError("--set/--view need a camera, and the scene has none")
    components = {name: c for name, cls in EFFECTS.items() if (c := world.try_component(camera, cls)) is not None}
    present = set(components)
    try:
        for name, field_name, value in parsed:
            apply_override(components, name, field_name, value)
    except SettingError as error:
        raise SessionError(str(error)) from None
    for name in set(components) - present:
        world.add_component(camera, components[name])
