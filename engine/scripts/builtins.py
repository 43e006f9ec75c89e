"""The engine's built-in scripts: FlyCamera, Orbit, Rotator. A scene names them by class name.

Conventions (the engine's): Y is up, a camera looks down its local -Z, lengths are metres, angles
in parameters are degrees (as in USD's ``xformOp:rotate``). Each script moves its entity in its
parent's space; for the cameras, put the camera at the root of the scene (or under an unrotated
parent) for the controls to feel right.
"""

from __future__ import annotations

import logging
import math
from typing import ClassVar

import numpy as np
from pyglm import glm

from engine.components.transform import Transform
from engine.scripts.base import Script

log = logging.getLogger(__name__)

_UP = glm.vec3(0.0, 1.0, 0.0)
_PITCH_LIMIT = math.radians(89.0)  # short of straight up/down, where yaw would flip


class Rotator(Script):
    """Spins its entity about an axis of its own at a constant rate."""

    #: Degrees per second; negative turns the other way.
    speed: float = 45.0
    #: The axis in the entity's local space (normalised here; a zero axis does nothing).
    axis: glm.vec3 = glm.vec3(0.0, 1.0, 0.0)

    def update(self, dt: float) -> None:
        length = glm.length(self.axis)
        if length == 0.0 or self.speed == 0.0:
            return
        t = self.transform
        t.rotation = t.rotation * glm.angleAxis(math.radians(self.speed * dt), self.axis / length)


class FlyCamera(Script):
    """Fly through the scene with the keyboard and mouse (the seed's FlyCamera; Unity's scene view).

    W/S forward and back, A/D left and right (along the view), E/Q up and down (along +Y); hold the
    right mouse button and move the mouse to look; scroll to change `speed`; hold shift to go `fast`
    times faster. Looking keeps the horizon level (yaw about +Y, then pitch), so an authored roll
    goes at the first look.
    """

    animates: ClassVar[bool] = False  # it moves the camera only in answer to input

    #: Metres per second.
    speed: float = 3.0
    #: Speed factor while a shift key is held.
    fast: float = 4.0
    #: Degrees of turn per pixel the mouse moves (right button held).
    sensitivity: float = 0.15
    #: Speed factor per scroll step (up: faster; down: slower).
    scroll_factor: float = 1.25

    def on_start(self) -> None:
        forward = self.transform.rotation * glm.vec3(0.0, 0.0, -1.0)
        self._yaw = math.atan2(-forward.x, -forward.z)
        self._pitch = math.asin(max(-1.0, min(1.0, forward.y)))

    def update(self, dt: float) -> None:
        keys = self.input
        if keys.scroll.y:
            self.speed = min(1e4, max(1e-3, self.speed * self.scroll_factor ** keys.scroll.y))
        t = self.transform
        rotation = t.rotation
        if keys.button("right") and (keys.mouse_delta.x or keys.mouse_delta.y):
            turn = math.radians(self.sensitivity)
            self._yaw -= keys.mouse_delta.x * turn
            self._pitch = max(-_PITCH_LIMIT, min(_PITCH_LIMIT, self._pitch - keys.mouse_delta.y * turn))
            rotation = glm.angleAxis(self._yaw, _UP) * glm.angleAxis(self._pitch, glm.vec3(1.0, 0.0, 0.0))
            t.rotation = rotation
        right = float(keys.key("d")) - float(keys.key("a"))
        back = float(keys.key("s")) - float(keys.key("w"))
        up = float(keys.key("e")) - float(keys.key("q"))
        if not (right or back or up):
            return
        direction = rotation * glm.vec3(right, 0.0, back) + _UP * up
        if glm.length(direction) == 0.0:
            return
        speed = self.speed * (self.fast if keys.key("left_shift") or keys.key("right_shift") else 1.0)
        t.translation = t.translation + glm.normalize(direction) * (speed * dt)


class Orbit(Script):
    """An orbit camera: circles a point, looking at it. Drag with the left mouse button to turn
    around it, scroll to come closer or go further; `speed` turns it on its own.

    The point is the world position of prim `target`, or `center` when `target` is empty (or not
    in the scene: one warning). The camera sits `distance` metres away, `yaw` degrees about +Y from
    the point's +Z side, `pitch` degrees above the horizon.
    """

    #: Prim path of the entity to orbit; empty: orbit `center`.
    target: str = ""
    #: (3,) metres, world space: the point orbited when there is no target.
    center: glm.vec3 = glm.vec3(0.0, 0.0, 0.0)
    #: Metres from the point (kept in [0.01, 1e6]).
    distance: float = 5.0
    #: Degrees about +Y; 0 puts the camera on the point's +Z side.
    yaw: float = 0.0
    #: Degrees above the horizon, kept in [-89, 89].
    pitch: float = 20.0
    #: Degrees per second of automatic turning about +Y.
    speed: float = 0.0
    #: Degrees of turn per pixel dragged.
    sensitivity: float = 0.3
    #: Distance factor per scroll step (up: closer).
    zoom_factor: float = 1.1

    def animating(self) -> bool:
        return self.speed != 0.0  # without a speed it moves only in answer to input

    def on_start(self) -> None:
        self._target: int | None = None
        if self.target:
            self._target = self.find(self.target)
            if self._target is None:
                log.warning("Orbit on %s: target %s is not in the scene; orbiting center %s",
                            self.path, self.target, tuple(self.center))
        self.update(0.0)

    def update(self, dt: float) -> None:
        keys = self.input
        self.yaw += self.speed * dt
        if keys.button("left"):
            self.yaw -= keys.mouse_delta.x * self.sensitivity
            self.pitch += keys.mouse_delta.y * self.sensitivity
        if keys.scroll.y:
            self.distance /= self.zoom_factor ** keys.scroll.y
        self.distance = min(1e6, max(0.01, self.distance))
        self.pitch = min(89.0, max(-89.0, self.pitch))
        pivot = self.center
        if self._target is not None:
            target = self.get(Transform, self._target)
            if target is not None:
                pivot = target.world_position
        yaw, pitch = math.radians(self.yaw), math.radians(self.pitch)
        offset = glm.vec3(math.cos(pitch) * math.sin(yaw), math.sin(pitch), math.cos(pitch) * math.cos(yaw))
        eye = pivot + offset * self.distance
        _place(self.transform, eye, glm.quatLookAt(-offset, _UP))


def _place(t: Transform, position: glm.vec3, rotation: glm.quat) -> None:
    """Put `t` at world `position` and `rotation`, through its parent's world matrix if it has one
    (the parent's rotation and a uniform scale are undone exactly; shear is not)."""
    parent = t.parent
    if parent is not None:
        m = t.store.world_matrix(t.store.row_of(parent))
        inverse = np.linalg.inv(m)
        position = glm.vec3(*(inverse @ np.array([*position, 1.0]))[:3].tolist())
        basis = m[:3, :3] / np.linalg.norm(m[:3, :3], axis=0)
        parent_rotation = glm.quat_cast(glm.mat3(*basis.T.flatten().tolist()))
        rotation = glm.conjugate(parent_rotation) * rotation  # the inverse of a unit quaternion
    t.translation = position
    t.rotation = rotation


#: id -> class of every built-in script.
BUILTINS: dict[str, type[Script]] = {cls.script_id or cls.__name__: cls for cls in (FlyCamera, Orbit, Rotator)}
