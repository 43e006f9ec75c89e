"""Texture hot reload with real files and the real observer."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
from PIL import Image

from engine.hotreload import FileWatcher, HotReload, watch_textures
from engine.scene.textures import decode
from engine.world import World


def test_changed_texture_replaces_the_image_and_a_broken_one_keeps_it(tmp_path: Path) -> None:
    png = tmp_path / "albedo.png"
    Image.fromarray(np.full((4, 4, 3), 10, np.uint8)).save(png)
    world = World("textures")
    world.textures[str(png)] = decode(png)
    first = world.textures[str(png)]
    reload = HotReload(FileWatcher(debounce=0.05))
    watch_textures(reload, world)
    reload.start()
    try:
        time.sleep(0.1)
        Image.fromarray(np.full((4, 4, 3), 200, np.uint8)).save(png)
        deadline = time.monotonic() + 3
        while time.monotonic() < deadline and world.textures[str(png)] is first:
            reload.drain()
            time.sleep(0.01)
        second = world.textures[str(png)]
        assert second is not first and second.version == first.version + 1
        assert int(second.pixels[0, 0, 0]) == 200

        png.write_bytes(b"\x89PNG\r\n\x1a\n truncated")
        deadline = time.monotonic() + 0.6
        while time.monotonic() < deadline:
            reload.drain()
            time.sleep(0.01)
        assert world.textures[str(png)] is second  # the last good image stays
    finally:
        reload.stop()
