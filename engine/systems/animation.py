"""AnimationSystem: the play head advances, and the stage's time-varying values are sampled there.

First in the frame (DESIGN.md "The frame"), before TransformSystem, so that transforms, scripts and
the renderer all see this frame's animated pose. Each frame moves ``World.timeline`` by the frame's
seconds (except the first after a seek, which shows the time sought) at the stage's timeCodesPerSecond (when playing; a
script or the player may have moved or paused it since), then :class:`~engine.scene.animation.
Animator` writes the values at the play head into the components, for what is time-varying only,
and skinned meshes are posed (engine/systems/skinning.py). A frame whose time code did not change
reads nothing. After a hot reload of the scene (which re-reads every value at the start time code)
the animated attributes are found again and sampled at the play head, so the reload keeps it.
"""

from __future__ import annotations

import logging
from typing import TYPE_CHECKING

from engine.systems.skinning import update_skins

if TYPE_CHECKING:
    from engine.scene.animation import Animator
    from engine.world import World

log = logging.getLogger(__name__)


class AnimationSystem:
    """Advances ``world.timeline`` and samples `animator` (None: only the timeline moves)."""

    def __init__(self, animator: Animator | None = None) -> None:
        self.animator = animator
        self._revision = -1
        #: What the last frame changed (entities, materials and skins), for tests and the bench.
        self.changed = 0

    def process(self, world: World, dt: float) -> None:
        timeline = world.timeline
        timeline.advance(dt)  # the first frame after start_animation's seek stays at the start time
        self.changed = 0
        animator = self.animator
        if animator is not None:
            if world.scene_revision != self._revision:
                if self._revision >= 0:
                    animator.discover()  # the scene was reloaded: its values are the start's now
                self._revision = world.scene_revision
                timeline.animated = animator.animated
            self.changed += animator.apply(timeline.time)
        self.changed += update_skins(world, timeline.time)
