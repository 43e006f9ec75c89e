"""App: a world, the systems in their order, and the frame loop.

The frame, top to bottom (DESIGN.md "The frame"):

0. Hot reload      - changed files that have been quiet for the debounce interval go to their
                     handlers (shaders rebuilt, scene reconciled, scripts re-imported), when the App
                     has a HotReload (the player does; a headless render does not).
1. AnimationSystem - the play head (``World.timeline``) advances, and the stage's time-varying
                     values are sampled there (engine/systems/animation.py): a still scene's frame
                     reads nothing.
2. TransformSystem - world matrices of what changed since the last frame (dirty subtrees only).
3. ScriptSystem    - on_start for scripts new this frame, then update(dt) for all, then the
                     entities scripts destroyed with Script.destroy() go.
4. ArraySystems    - the array systems, each over the columns of every entity it matches in one
                     vectorised call (engine/systems/arrays.py); free without columnar data.
5. TransformSystem - again, for what the scripts and array systems moved, so nothing is drawn a
                     frame late; it costs one flag test when nothing moved.
6. RenderSystem    - draws the active camera's view (absent in an App without a renderer).

The seed's order is 2, 3, 6; step 1 comes first so that scripts see this frame's animated pose,
step 5 is the flush that keeps a script's move in its own frame.
After the frame, ``App.input`` (what the player filled from the window since the last frame; empty
when headless) forgets its per-frame part: keys pressed and released, mouse delta, scroll.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import TYPE_CHECKING, Protocol

from engine.input import Input
from engine.systems.animation import AnimationSystem
from engine.systems.arrays import ArraySystems
from engine.systems.script import ScriptSystem
from engine.systems.transform import TransformSystem
from engine.world import World

if TYPE_CHECKING:
    from engine.hotreload import HotReload
    from engine.scene.animation import Animator


class System(Protocol):
    def process(self, world: World, dt: float) -> None: ...


class App:
    """Owns a World and steps its systems. `render` is the RenderSystem, or None for headless logic.
    `input` is the keyboard and mouse state scripts read (engine/input.py). `animator` samples
    the scene's time-varying values (engine/scene/animation.py; None: the timeline still moves)."""

    def __init__(self, world: World | None = None, render: System | None = None,
                 reload: HotReload | None = None, animator: Animator | None = None) -> None:
        self.world = world if world is not None else World()
        self.input = Input()
        self.animation = AnimationSystem(animator)
        self.transforms = TransformSystem()
        self.scripts = ScriptSystem(self.input)
        self.arrays = ArraySystems()
        self.render = render
        self.reload = reload
        self.scripts.install(self.world)
        #: Seconds each stage of the last frame took (CPU wall time), by stage name.
        self.timings: dict[str, float] = {}
        #: The changed files the last frame's hot reload handed to their handlers (empty: none).
        self.reloaded: set[Path] = set()

    @property
    def stages(self) -> list[tuple[str, System]]:
        """(name, system) in the order a frame runs them (TransformSystem runs twice, see above)."""
        order: list[tuple[str, System]] = [
            ("animation", self.animation),
            ("transforms", self.transforms),
            ("scripts", self.scripts),
            ("arrays", self.arrays),
            ("flush", self.transforms),
        ]
        if self.render is not None:
            order.append(("render", self.render))
        return order

    @property
    def systems(self) -> list[System]:
        """The systems in the order a frame runs them."""
        return [system for _, system in self.stages]

    def step(self, dt: float) -> None:
        """Run one frame of `dt` seconds."""
        clock = time.perf_counter
        t0 = clock()
        if self.reload is not None:
            self.reloaded = self.reload.drain()
            t1 = clock()
            self.timings["reload"] = t1 - t0
            t0 = t1
        for name, system in self.stages:
            system.process(self.world, dt)
            t1 = clock()
            self.timings[name] = t1 - t0
            t0 = t1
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
