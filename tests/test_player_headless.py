"""The player's loop without a display (HeadlessWindow: EGL and an offscreen framebuffer), in
process: drawing on demand, woken by a save, presenting what `speculum render` draws."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
from player_helpers import save_and_wait
from test_cli import write_scene

from engine.cli import main
from engine.input import Input
from engine.player import SETTLE_FRAMES, HeadlessWindow, Player, PlayOptions


def test_headless_player_draws_on_demand_and_a_save_wakes_it(tmp_path: Path) -> None:
    scene = write_scene(tmp_path / "cube.usda")
    text = scene.read_text()
    player = Player(PlayOptions(scene=scene, size=(48, 32)), window=HeadlessWindow((48, 32), Input()))
    try:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and player.waits < 2:
            player.turn()
        assert len(player.frame_times) == SETTLE_FRAMES and player.waits == 2
        assert player.window.title.endswith("waiting for a change")  # type: ignore[union-attr]
        presented = player.renderer.read_hdr()

        moved, latency, drawn = save_and_wait(player, scene, delay=0.2)
        assert moved and latency < 1.0
        assert drawn == 1  # woken once, drawn once
    finally:
        player.close()
    # What it presented before the save is what `speculum render` draws of the scene as it was (run
    # after the player is closed: the command makes its own context current).
    before = tmp_path / "before.usda"
    before.write_text(text)
    rendered = tmp_path / "render.npy"
    assert main(["render", str(before), "-o", str(rendered), "--size", "48x32", "--frames", str(SETTLE_FRAMES)]) == 0
    np.testing.assert_allclose(presented, np.load(rendered), atol=1e-3)
    assert presented.std() > 0.01  # something was drawn


def test_on_demand_the_player_lets_a_temporal_accumulation_converge(tmp_path: Path) -> None:
    scene = write_scene(tmp_path / "cube.usda")
    options = PlayOptions(scene=scene, size=(32, 24), overrides=["ssr.mode=stochastic", "ssr.temporal_alpha=0.25"])
    player = Player(options, window=HeadlessWindow((32, 24), Input()))
    try:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and player.waits < 2:
            player.turn()
        assert len(player.frame_times) == 4 + 1  # 1 / alpha frames to the running mean, and one more
    finally:
        player.close()
