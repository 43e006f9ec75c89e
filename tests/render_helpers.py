"""Helpers for the renderer tests: world matrices, camera and light orientation, one-call renders.

``update_transforms`` is the one place the tests bring world matrices up to date; it runs the real
TransformSystem (engine/systems/transform.py), as App.step does before RenderSystem.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from pyglm import glm

from engine.components import Camera, DirectionalLight
from engine.render.renderer import Renderer
from engine.systems.render import RenderSystem
from engine.systems.transform import flush
from engine.world import World


def update_transforms(world: World) -> None:
    """Write every world matrix of `world` (what TransformSystem does each frame)."""
    flush(world.transforms)


def rotation_with_z(z_axis: Sequence[float], up: Sequence[float] = (0.0, 1.0, 0.0)) -> glm.quat:
    """The rotation whose local +Z maps to `z_axis` and whose local +Y leans toward `up`."""
    z = np.asarray(z_axis, dtype=float)
    z = z / np.linalg.norm(z)
    up_v = np.asarray(up, dtype=float)
    if abs(float(np.dot(up_v / np.linalg.norm(up_v), z))) > 0.999:
        up_v = np.array([0.0, 0.0, -1.0]) if abs(z[1]) > 0.5 else np.array([0.0, 1.0, 0.0])
    x = np.cross(up_v, z)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    return glm.quat_cast(glm.mat3(*x, *y, *z))  # glm.mat3 takes columns


def look_at(eye: Sequence[float], target: Sequence[float], up: Sequence[float] = (0.0, 1.0, 0.0)) -> glm.quat:
    """Rotation of a camera at `eye` looking at `target` (cameras look down their local -Z)."""
    return rotation_with_z(np.asarray(eye, dtype=float) - np.asarray(target, dtype=float), up)


def light_toward(direction_to_light: Sequence[float]) -> glm.quat:
    """Rotation of a DirectionalLight whose light arrives from `direction_to_light` (it shines along -Z)."""
    return rotation_with_z(direction_to_light)


def render_world(renderer: Renderer, world: World) -> RenderSystem:
    """Update transforms and draw `world` once; returns the RenderSystem (its last_frame is set)."""
    update_transforms(world)
    system = RenderSystem(renderer)
    system.process(world, 0.0)
    return system


def camera_world(
    eye: Sequence[float],
    target: Sequence[float],
    *settings: object,
    camera: Camera | None = None,
) -> World:
    """A World with one camera at `eye` looking at `target`, carrying the settings components given."""
    world = World()
    world.spawn(
        "/camera",
        camera if camera is not None else Camera(),
        *settings,
        translation=tuple(eye),
        rotation=look_at(eye, target),
    )
    return world


def add_sun(
    world: World,
    direction_to_light: Sequence[float],
    illuminance: float = 3.0,
    color: tuple[float, float, float] = (1.0, 1.0, 1.0),
    path: str = "/sun",
) -> int:
    """Spawn a DirectionalLight whose light arrives from `direction_to_light`."""
    light = DirectionalLight(color=color, illuminance=illuminance)
    return world.spawn(path, light, rotation=light_toward(direction_to_light))
