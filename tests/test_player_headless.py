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
from engine.render.taa import JITTER_SAMPLES, TAAPass


def test_headless_player_draws_on_demand_and_a_save_wakes_it(tmp_path: Path) -> None:
    scene = write_scene(tmp_path / "cube.usda")
    text = scene.read_text()
    player = Player(PlayOptions(scene=scene, size=(48, 32)), window=HeadlessWindow((48, 32), Input()))
    try:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and player.waits < 2:
            player.turn()
        assert len(player.frame_times) == JITTER_SAMPLES and player.waits == 2  # TAA on: a jitter cycle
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
    assert main(["render", str(before), "-o", str(rendered), "--size", "48x32", "--frames", str(JITTER_SAMPLES)]) == 0
    np.testing.assert_allclose(presented, np.load(rendered), atol=1e-3)
    assert presented.std() > 0.01  # something was drawn


def idle(player: Player) -> int:
    """Turn the loop until it waits (twice, as it does when nothing changes); returns the frames drawn."""
    drawn, waits = len(player.frame_times), player.waits
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and player.waits < waits + 2:
        player.turn()
    assert player.waits == waits + 2
    return len(player.frame_times) - drawn


def test_on_demand_with_taa_the_player_draws_a_jitter_cycle_after_each_change(tmp_path: Path) -> None:
    """TAA's running mean wants JITTER_SAMPLES still frames (Renderer.frames_wanted): drawn after
    the first frame and after any input, then the player waits; without TAA, SSR's reuse wants its
    four phases and one frame more; without either, SETTLE_FRAMES."""
    from engine.render.ssr import REUSE_PHASES

    scene = write_scene(tmp_path / "cube.usda")
    cases = (([], JITTER_SAMPLES), (["taa.enabled=false"], len(REUSE_PHASES) + 1),
             (["taa.enabled=false", "ssr.reuse=false"], SETTLE_FRAMES))
    for overrides, frames in cases:
        player = Player(PlayOptions(scene=scene, size=(32, 24), overrides=overrides),
                        window=HeadlessWindow((32, 24), Input()))
        try:
            assert idle(player) == frames
            taa = player.renderer.find(TAAPass)
            assert taa.frames == (JITTER_SAMPLES if overrides == [] else 0), "the running mean is whole"
            player.app.input.move_mouse(3.0, 2.0)  # input, which moves nothing: a change all the same
            player.window.wake()
            assert idle(player) == 1 + frames  # the frame of the change, then the still ones
            if overrides == []:
                assert taa.frames == 2 * JITTER_SAMPLES + 1, "no cut: the same history went on"
                assert player.renderer.frames_wanted() == JITTER_SAMPLES
        finally:
            player.close()


def test_on_demand_the_player_lets_a_temporal_accumulation_converge(tmp_path: Path) -> None:
    scene = write_scene(tmp_path / "cube.usda")
    # SSR's running mean alone (no TAA, no reuse)
    overrides = ["ssr.mode=stochastic", "ssr.temporal_alpha=0.25", "taa.enabled=false", "ssr.reuse=false"]
    options = PlayOptions(scene=scene, size=(32, 24), overrides=overrides)
    player = Player(options, window=HeadlessWindow((32, 24), Input()))
    try:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and player.waits < 2:
            player.turn()
        assert len(player.frame_times) == 4 + 1  # 1 / alpha frames to the running mean, and one more
    finally:
        player.close()
