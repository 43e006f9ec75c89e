"""Bobbing: moves its entity up and down along an axis, like a floating pickup."""

from __future__ import annotations

import math

from pyglm import glm

from engine import Script


class Bobbing(Script):
    """Oscillates the entity around where it started: ``start + axis * amplitude * sin(2 pi f t + phase)``."""

    #: Metres from the rest position at the top of the swing.
    amplitude: float = 0.25
    #: Swings per second (Hz).
    frequency: float = 0.5
    #: Degrees added to the swing's angle, to set several bobbers out of step.
    phase: float = 0.0
    #: (3,) direction of the motion in the parent's space (normalised here).
    axis: glm.vec3 = glm.vec3(0.0, 1.0, 0.0)

    def on_start(self) -> None:
        self._rest = self.transform.translation
        self._clock = 0.0

    def update(self, dt: float) -> None:
        self._clock += dt
        length = glm.length(self.axis)
        direction = self.axis / length if length > 0.0 else glm.vec3(0.0)
        angle = 2.0 * math.pi * self.frequency * self._clock + math.radians(self.phase)
        self.transform.translation = self._rest + direction * (self.amplitude * math.sin(angle))

    def on_reload(self, old: Script) -> None:
        # Keep the rest position and the clock across a code reload, so the motion does not jump.
        if isinstance(old, Bobbing) and old.started:
            self._rest, self._clock = old._rest, old._clock
        else:
            self.on_start()
