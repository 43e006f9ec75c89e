"""App: a world, the systems in their order, and the frame loop.

The frame, top to bottom (DESIGN.md "The frame"):

1. TransformSystem - world matrices of what changed since the last frame (dirty subtrees only).
2. ScriptSystem    - on_start for scripts new this frame, then update(dt) for all, then the
                     entities scripts destroyed with Script.destroy() go.
3. TransformSystem - again, for what the scripts moved, so nothing is drawn a frame late; it costs
                     one flag test when no script moved anything.
4. RenderSystem    - draws the active camera's view (absent in an App without a renderer).

The seed's order is 1, 2, 4; step 3 is the flush that keeps a script's move in its own frame.
After the frame, ``App.input`` (what the player filled from the window since the last frame; empty
when headless) forgets its per-frame part: keys pressed and released, mouse delta, scroll.
"""

from __future__ import annotations

from typing import Protocol

from engine.input import Input
from engine.systems.script import ScriptSystem
from engine.systems.transform import TransformSystem
from engine.world import World


class System(Protocol):
    def process(self, world: World, dt: float) -> None: ...


class App:
    """Owns a World and steps its systems. `render` is the RenderSystem, or None for headless logic.
    `input` is the keyboard and mouse state scripts read (engine/input.py)."""

    def __init__(self, world: World | None = None, render: System | None = None) -> None:
        self.world = world if world is not None else World()
        self.input = Input()
        self.transforms = TransformSystem()
        self.scripts = ScriptSystem(self.input)
        self.render = render
        self.scripts.install(self.world)

    @property
    def systems(self) -> list[System]:
        """The systems in the order a frame runs them (TransformSystem runs twice, see above)."""
        order: list[System] = [self.transforms, self.scripts, self.transforms]
        if self.render is not None:
            order.append(self.render)
        return order

    def step(self, dt: float) -> None:
        """Run one frame of `dt` seconds."""
        for system in self.systems:
            system.process(self.world, dt)
        self.world.time += dt
        self.world.frame += 1
        self.input.next_frame()

    def run(self, frames: int, dt: float = 1.0 / 60.0) -> None:
        """Run `frames` frames of fixed duration `dt` seconds."""
        for _ in range(frames):
            self.step(dt)

    def close(self) -> None:
        """Unload the world: every started script gets on_destroy."""
        self.world.close()
