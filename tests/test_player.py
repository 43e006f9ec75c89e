"""`speculum play` in a real glfw window under Xvfb: it runs, quits, and shows what render shows."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from PIL import Image
from test_cli import edited_shaders, write_scene

XVFB_RUN = shutil.which("xvfb-run")
pytestmark = pytest.mark.skipif(XVFB_RUN is None, reason="xvfb-run is not installed (tools/setup.sh installs xvfb)")
SPECULUM = [sys.executable, "-m", "engine.cli"]


def run_player(*args: str, timeout: float = 240) -> subprocess.CompletedProcess[str]:
    assert XVFB_RUN is not None
    return subprocess.run(
        [XVFB_RUN, "-a", "-s", "-screen 0 640x480x24", *SPECULUM, "play", *args],
        capture_output=True, text=True, timeout=timeout,
    )


def test_player_runs_30_frames_and_matches_render(tmp_path: Path) -> None:
    scene = write_scene(tmp_path / "cube.usda")
    shot = tmp_path / "play.png"
    result = run_player(str(scene), "--size", "96x64", "--frames", "30", "--screenshot", str(shot), "--no-vsync")
    assert result.returncode == 0, result.stderr
    assert "30 frames" in result.stderr  # the exit summary
    rendered = tmp_path / "render.png"
    subprocess.run([*SPECULUM, "render", str(scene), "-o", str(rendered), "--size", "96x64", "--frames", "30"],
                   check=True, capture_output=True, timeout=240)
    a = np.asarray(Image.open(shot).convert("RGB")).astype(float)
    b = np.asarray(Image.open(rendered).convert("RGB")).astype(float)
    assert a.shape == b.shape == (64, 96, 3)
    # The golden tolerance of tests/test_golden.py: mean abs error <= 0.5/255 (here in 8-bit units).
    assert np.abs(a - b).mean() <= 0.5, np.abs(a - b).mean()
    assert a.std() > 5  # something was drawn


def test_player_compiles_the_shaders_folder_it_is_given(tmp_path: Path) -> None:
    scene = write_scene(tmp_path / "cube.usda")
    shaders = edited_shaders(tmp_path / "my-shaders")
    shot = tmp_path / "play.png"
    result = run_player(str(scene), "--size", "48x32", "--frames", "2", "--screenshot", str(shot), "--no-vsync",
                        "--shaders", str(shaders))
    assert result.returncode == 0, result.stderr
    image = np.asarray(Image.open(shot).convert("RGB")).astype(int)
    assert (image[8, 24] > 230).all(), image[8, 24]  # radiance 7 through the tone curve: near white


def test_without_a_display_one_clear_message(tmp_path: Path) -> None:
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    result = subprocess.run([*SPECULUM, "play", "--frames", "1"], capture_output=True, text=True, env=env,
                            timeout=120)
    assert result.returncode == 2
    assert "xvfb-run" in result.stderr and "speculum render" in result.stderr
    assert "Traceback" not in result.stderr


# Drives Player.turn() -- what Player.run repeats -- for a while, then has a thread save the scene
# with the cube moved, and reports what the loop did (JSON on stdout).
ON_DEMAND_DRIVER = r"""
import json, sys, time
from pathlib import Path
sys.path.insert(0, sys.argv[4])  # the tests folder
from engine.player import Player, PlayOptions
from player_helpers import save_and_wait

scene, continuous, edit = Path(sys.argv[1]), sys.argv[2] == "continuous", sys.argv[3] == "edit"
player = Player(PlayOptions(scene=scene, size=(48, 32), vsync=False, continuous=continuous))
out = {}
try:
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and player.waits < 2 and len(player.frame_times) < 40:
        player.turn()  # until it has waited twice (on demand) or drawn 40 frames (drawing every frame)
    out["frames"] = len(player.frame_times)
    out["waits"] = player.waits
    if edit:
        out["moved"], out["latency"], drawn = save_and_wait(player, scene, delay=0.3)
        while player.turn():  # draw until the player would wait again
            drawn += 1
        out["frames_for_the_edit"] = drawn
finally:
    player.close()
print(json.dumps(out))
"""


def drive(scene: Path, *args: str) -> dict[str, float]:
    import json

    assert XVFB_RUN is not None
    command = [XVFB_RUN, "-a", "-s", "-screen 0 640x480x24", sys.executable, "-c", ON_DEMAND_DRIVER, str(scene),
               *args, str(Path(__file__).parent)]
    result = subprocess.run(command, capture_output=True, text=True, timeout=240)
    assert result.returncode == 0, result.stderr
    return json.loads(result.stdout.strip().splitlines()[-1])  # type: ignore[no-any-return]


def test_on_demand_the_player_waits_until_a_save_wakes_it(tmp_path: Path) -> None:
    from engine.render.taa import JITTER_SAMPLES

    scene = write_scene(tmp_path / "cube.usda")
    idle = drive(scene, "on-demand", "edit")
    # Nothing changed after the first frames (TAA's jitter cycle, Renderer.frames_wanted): it waited.
    assert idle["frames"] == JITTER_SAMPLES
    assert idle["waits"] == 2
    assert idle["moved"] and idle["latency"] < 1.0  # the save woke it: drawn at once
    assert 1 <= idle["frames_for_the_edit"] <= JITTER_SAMPLES + 1  # then it settled and waited again
    busy = drive(scene, "continuous", "no-edit")
    assert busy["waits"] == 0 and busy["frames"] == 40


def test_a_script_that_animates_keeps_the_player_drawing(tmp_path: Path) -> None:
    from pxr import Sdf, Usd


    scene = write_scene(tmp_path / "cube.usda")
    stage = Usd.Stage.Open(str(scene))
    stage.GetPrimAtPath("/World/Cube").CreateAttribute("engine:scripts", Sdf.ValueTypeNames.StringArray).Set(
        ["Rotator"])
    stage.GetRootLayer().Save()
    spinning = drive(scene, "on-demand", "no-edit")
    assert spinning["waits"] == 0 and spinning["frames"] == 40
