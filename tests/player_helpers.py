"""What the player tests do with a running Player: move the test scene's cube by saving the file
from another thread, and turn the loop until the change is drawn."""

from __future__ import annotations

import threading
import time
from pathlib import Path
from typing import Any

from engine.components import Transform

#: The cube's translate as tests/test_cli.py's write_scene authors it, and where the edit moves it.
BEFORE, AFTER = "(0, 0.9, 0)", "(0, 0.5, 0)"


def save_and_wait(player: Any, scene: Path, delay: float, timeout: float = 5.0) -> tuple[bool, float, int]:
    """Save `scene` with the cube moved, from a thread, `delay` seconds from now; turn the player's
    loop until the cube is at its new place. Returns (moved, seconds from the save to then, frames
    drawn meanwhile)."""
    world = player.app.world
    cube = world.entity("/World/Cube")
    assert cube is not None
    text = scene.read_text()
    assert BEFORE in text
    written: list[float] = []

    def save() -> None:
        written.append(time.monotonic())
        scene.write_text(text.replace(BEFORE, AFTER))

    threading.Timer(delay, save).start()
    drawn = len(player.frame_times)
    deadline = time.monotonic() + delay + timeout
    while time.monotonic() < deadline and world.component(cube, Transform).translation.y != 0.5:
        player.turn()
    moved = world.component(cube, Transform).translation.y == 0.5
    return moved, time.monotonic() - written[0], len(player.frame_times) - drawn
