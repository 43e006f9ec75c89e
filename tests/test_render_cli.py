"""The renderer's settings and views through `speculum render` (--view, --set), on a USD scene."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from PIL import Image
from test_cli import write_scene

from engine.cli import main
from engine.settings import default_catalog


def render(scene: Path, out: Path, *extra: str) -> np.ndarray:
    assert main(["render", str(scene), "-o", str(out), "--size", "48x32", *extra]) == 0
    return np.load(out) if out.suffix == ".npy" else np.asarray(Image.open(out).convert("RGB")).astype(int)


def test_every_view_renders_from_the_command_line(tmp_path: Path) -> None:
    scene = write_scene(tmp_path / "cube.usda")
    lit = render(scene, tmp_path / "all.npy", "--view", "all")
    np.testing.assert_array_equal(render(scene, tmp_path / "lit.npy", "--view", "lit"), lit)
    for view in default_catalog().sets["views"]:
        image = render(scene, tmp_path / f"{view}.npy", "--view", view)
        assert image.shape == (32, 48, 3) and np.isfinite(image).all(), view
    direct = render(scene, tmp_path / "direct.npy", "--view", "direct")
    assert lit[8, 24].sum() > direct[8, 24].sum(), "image-based light adds to the direct light"


def test_material_override_and_shadow_settings_from_the_command_line(tmp_path: Path) -> None:
    scene = write_scene(tmp_path / "cube.usda")
    base = render(scene, tmp_path / "r0.npy", "--view", "roughness")
    rough = render(scene, tmp_path / "r1.npy", "--view", "roughness", "--set", "materials.roughness_offset=0.3")
    np.testing.assert_allclose(base[8, 24], 0.6, atol=1 / 255)  # the cube's roughness
    np.testing.assert_allclose(rough[8, 24], 0.9, atol=1 / 255)
    soft = render(scene, tmp_path / "s.png", "--set", "shadows.filter_size=7", "--set", "tonemap.curve=agx")
    assert soft.std() > 10


def test_exposure_settings_leave_linear_output_alone(tmp_path: Path) -> None:
    scene = write_scene(tmp_path / "cube.usda")
    sharp = ("--set", "bloom.enabled=false")
    plain = render(scene, tmp_path / "a.npy", *sharp)
    manual_exposure = ("--set", "tonemap.exposure_mode=manual", "--set", "tonemap.ev100=3")
    manual = render(scene, tmp_path / "b.npy", *manual_exposure, *sharp)
    np.testing.assert_array_equal(plain, manual)
    # Bloom is part of the linear image; only its firefly weights (Karis's average of the exposed
    # luminance, engine/render/bloom.py) follow the exposure.
    bloomed = render(scene, tmp_path / "c.npy")
    bloomed_manual = render(scene, tmp_path / "d.npy", *manual_exposure)
    assert not np.array_equal(bloomed, plain)
    np.testing.assert_allclose(bloomed_manual, bloomed, rtol=0.02, atol=1e-3)
    bright = render(scene, tmp_path / "a.png")
    dark = render(scene, tmp_path / "b.png", "--set", "tonemap.exposure_mode=manual", "--set", "tonemap.ev100=3")
    assert bright.mean() > dark.mean() + 20
