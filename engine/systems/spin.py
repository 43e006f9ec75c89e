"""The built-in array system: Spinner turns every entity with a Spin about its local axis.

What the Rotator script does for one entity, for all of them in one vectorised numpy pass:
``rotation = rotation * angleAxis(speed * dt, axis / |axis|)`` (a turn about the entity's own
axis, the Hamilton product with the turn on the right), then renormalised so float32 rounding does
not accumulate. A scene gives an entity a Spin like a script::

    custom string[] engine:scripts = ["Spin"]
    custom float engine:Spin:speed = 90
    custom float3 engine:Spin:axis = (0, 0, 1)
"""

from __future__ import annotations

import math
from typing import ClassVar

import numpy as np
from pyglm import glm

from engine.components.columns import Columnar
from engine.components.transform import Transform
from engine.systems.arrays import ArraySystem, Columns


class Spin(Columnar):
    """A constant spin about an axis of the entity's own (the Rotator script's parameters)."""

    #: Degrees per second; negative turns the other way.
    speed: float = 45.0
    #: The axis in the entity's local space (normalised when used; a zero axis does nothing).
    axis: glm.vec3 = glm.vec3(0.0, 1.0, 0.0)


class Spinner(ArraySystem):
    """Spins every entity that has a Spin (and a Transform)."""

    query: ClassVar[tuple[type, ...]] = (Transform, Spin)
    writes: ClassVar[dict[type, tuple[str, ...]]] = {Transform: ("rotation",)}

    def update(self, dt: float, columns: Columns) -> None:
        spin = columns[Spin]
        q = columns[Transform].rotation  # (N, 4) w, x, y, z; written back (a view where it can be)
        axis = spin.axis  # (N, 3), any length
        # Component by component on (N,) columns: numpy's reductions over a short last axis
        # (einsum, sum(axis=1)) cost several times more than these elementwise passes.
        ux, uy, uz = axis[:, 0], axis[:, 1], axis[:, 2]
        length = np.sqrt(ux * ux + uy * uy + uz * uz)
        length[length == 0.0] = 1.0  # a zero axis: a zero vector part, no turn
        half = spin.speed * np.float32(math.pi / 360.0 * dt)  # half the turn, radians
        s = np.sin(half)
        s /= length
        bw, bx, by, bz = np.cos(half), ux * s, uy * s, uz * s
        aw, ax, ay, az = q[:, 0].copy(), q[:, 1].copy(), q[:, 2].copy(), q[:, 3].copy()
        w = aw * bw - ax * bx - ay * by - az * bz
        x = aw * bx + ax * bw + ay * bz - az * by
        y = aw * by - ax * bz + ay * bw + az * bx
        z = aw * bz + ax * by - ay * bx + az * bw
        inv = 1.0 / np.sqrt(w * w + x * x + y * y + z * z)
        q[:, 0], q[:, 1], q[:, 2], q[:, 3] = w * inv, x * inv, y * inv, z * inv


#: id -> built-in array system; their queries' columnar types (Spin) are registered with them.
BUILTIN_SYSTEMS: dict[str, type[ArraySystem]] = {"Spinner": Spinner}
