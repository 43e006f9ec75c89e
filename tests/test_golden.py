"""Golden images: tiny scenes rendered on llvmpipe, compared with tests/goldens/*.png.

Regenerate with ``python tools/make_goldens.py`` after an intended change, and look at the images.

Tolerance, per scene, on 8-bit sRGB values:

* mean absolute error over all pixels and channels <= 0.5/255. The goldens were made on llvmpipe,
  where reruns are bit-identical (error 0); the margin is for another Mesa/LLVM version, whose
  pow/exp2/inversesqrt may differ in the last bits, i.e. one code value on some pixels after
  rounding. It is tighter than 1/255 on purpose: dropping the (1 - F) weight of the diffuse lobe
  (a 4% change) measures 0.96/255 on this scene and must fail;
* at most 0.5% of pixels (61 of 128 x 96) differ by more than 8/255 in any channel — the pixels
  along silhouettes, whose coverage can flip when a vertex lands one ulp differently, which is
  all-or-nothing for that pixel. An object moved by one pixel fails (its whole outline changes).
"""

from __future__ import annotations

from pathlib import Path

import moderngl
import numpy as np
import pytest
from golden_scenes import SCENES, golden_path, needs, render_scene
from PIL import Image

MEAN_TOLERANCE = 0.5  # code values (of 255)
OUTLIER_LEVEL = 8  # code values
OUTLIER_FRACTION = 0.005


@pytest.mark.parametrize("name", sorted(SCENES))
def test_golden(gl_ctx: moderngl.Context, name: str, tmp_path: Path) -> None:
    needed = needs(name)
    if needed is not None and not needed.exists():
        pytest.skip(f"{needed} is not there (scenes/shaderballs.usda comes with tools/make_shaderballs.py; the "
                    "USD Working Group's assets live beside the repository, in ../shared/usd-wg)")
    path = golden_path(name)
    assert path.exists(), f"no golden {path}: run `python tools/make_goldens.py {name}`"
    expected = np.asarray(Image.open(path).convert("RGB"), dtype=np.int16)
    actual = render_scene(gl_ctx, name)
    assert actual.shape == expected.shape, f"{name}: size {actual.shape} != golden {expected.shape}"
    diff = np.abs(actual.astype(np.int16) - expected)
    mean = float(diff.mean())
    outliers = float((diff.max(axis=-1) > OUTLIER_LEVEL).mean())
    if mean > MEAN_TOLERANCE or outliers > OUTLIER_FRACTION:
        Image.fromarray(actual, "RGB").save(tmp_path / f"{name}.actual.png")
        Image.fromarray(np.clip(diff * 16, 0, 255).astype(np.uint8), "RGB").save(tmp_path / f"{name}.diff.png")
    assert mean <= MEAN_TOLERANCE, f"{name}: mean error {mean:.3f}/255 (actual and diff x16 in {tmp_path})"
    assert outliers <= OUTLIER_FRACTION, (
        f"{name}: {outliers:.2%} of pixels off by more than {OUTLIER_LEVEL}/255 (see {tmp_path})"
    )


def test_golden_scene_looks_like_a_lit_ball_on_a_floor(gl_ctx: moderngl.Context) -> None:
    """Sanity of the golden itself, so a golden of a wrong picture cannot pass: sky at the top,
    floor at the bottom, the ball in the middle brighter on the sun's side (upper left)."""
    image = render_scene(gl_ctx, "sphere_on_plane").astype(np.float64)
    h, w, _ = image.shape
    sky, floor = image[2, 2], image[h - 3, w // 2]
    assert sky[2] > sky[0], "the default sky is blue-tinted"
    assert floor.mean() > sky.mean(), "the sunlit floor is brighter than the sky"
    ball = image[h // 2 - 12 : h // 2 + 12, w // 2 - 12 : w // 2 + 12]
    # Its hue, whatever exposure the meter picks (auto exposure by default).
    assert (ball[..., 0] > 2 * ball[..., 2]).mean() > 0.9, "the ball is orange"
    left, right = image[h // 2 - 6, w // 2 - 16], image[h // 2 - 6, w // 2 + 16]  # same row, either side
    assert left.mean() > right.mean() + 40, "the ball is brighter on the sun's side (left)"
    # The sun is behind-left of the ball: its shadow falls on the floor at its right, toward the camera.
    shadow = image[int(h * 0.7), int(w * 0.62)]
    lit = image[int(h * 0.7), int(w * 0.15)]
    assert lit.mean() > shadow.mean() + 40, "the ball casts a shadow on the floor"


def test_shaderball_goldens_show_five_balls_on_a_floor_under_a_sky(gl_ctx: moderngl.Context) -> None:
    """Sanity of the demo-scene goldens: sky at the top (bluish, the same in every row's middle),
    five balls across the middle (not sky), and the lit view exposed sensibly (no clipping)."""
    pytest.importorskip("pxr")
    from golden_scenes import SHADERBALLS

    if not SHADERBALLS.exists():
        pytest.skip(f"{SHADERBALLS} is not there")
    image = render_scene(gl_ctx, "shaderballs_all").astype(np.float64)
    h, w, _ = image.shape
    sky = image[: h // 6].reshape(-1, 3).mean(axis=0)
    assert sky[2] > sky[0], "the sky is bluish"
    row = image[int(h * 0.45)]
    background = np.abs(row - image[int(h * 0.45), 2]).sum(axis=-1) > 30
    runs = np.flatnonzero(np.diff(background.astype(int)) == 1)
    assert len(runs) >= 4, f"balls across the middle row: {len(runs)} starts"
    assert (image > 250).mean() < 0.02 and (image < 5).mean() < 0.02, "exposed without clipping"
    normals = render_scene(gl_ctx, "shaderballs_normal")
    assert normals[h - 4, w // 2, 1] > 200, "the floor's normal is +Y (green)"
