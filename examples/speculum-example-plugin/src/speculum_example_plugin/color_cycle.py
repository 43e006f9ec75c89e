"""ColorCycle: walks its mesh's material colour around the colour wheel."""

from __future__ import annotations

import colorsys
import dataclasses
import logging

from engine import Script
from engine.components import Material, MeshRenderer

log = logging.getLogger(__name__)


class ColorCycle(Script):
    """Sets the diffuse colour of its entity's material to a hue that turns once per `period`.

    The entity's material is copied first (to the key ``<prim path>:ColorCycle``), so other meshes
    that share the scene's material keep their colour. An entity without a MeshRenderer is left
    alone (one warning).
    """

    #: Seconds per turn of the colour wheel.
    period: float = 4.0
    #: HSV saturation in [0, 1].
    saturation: float = 0.8
    #: HSV value (brightness) in [0, 1].
    value: float = 0.9
    #: Where on the wheel to start, in [0, 1) (0 red, 1/3 green, 2/3 blue).
    hue: float = 0.0

    def on_start(self) -> None:
        renderer = self.get(MeshRenderer)
        world = self.world
        self._key: str | None = None
        if renderer is None or world is None:
            log.warning("ColorCycle on %s: the entity has no mesh; nothing to colour", self.path)
            return
        self._key = f"{self.path}:ColorCycle"
        shared = world.materials.get(renderer.material, Material())
        world.materials[self._key] = dataclasses.replace(shared, textures=dict(shared.textures))
        renderer.material = self._key
        self._apply()

    def update(self, dt: float) -> None:
        if self._key is None:
            return
        if self.period > 0.0:
            self.hue = (self.hue + dt / self.period) % 1.0
        self._apply()

    def _apply(self) -> None:
        assert self.world is not None and self._key is not None
        rgb = colorsys.hsv_to_rgb(self.hue, self.saturation, self.value)
        self.world.materials[self._key].diffuse_color = (rgb[0], rgb[1], rgb[2])
