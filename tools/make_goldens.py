"""Regenerate the golden images of tests/test_golden.py: `python tools/make_goldens.py [NAME...]`.

Renders each scene of tests/golden_scenes.py (all by default) on a headless EGL context and writes
tests/goldens/NAME.png. Look at the images before committing them: a golden is only as right as
the picture in it.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
sys.path.insert(0, str(REPO / "tests"))

import golden_scenes  # noqa: E402
from PIL import Image  # noqa: E402

from engine.render.gpu import create_context  # noqa: E402


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("names", nargs="*", help=f"scenes (default: all of {', '.join(golden_scenes.SCENES)})")
    args = parser.parse_args(argv)
    names = args.names or list(golden_scenes.SCENES)
    unknown = [n for n in names if n not in golden_scenes.SCENES]
    if unknown:
        parser.error(f"unknown scene(s): {', '.join(unknown)}")
    ctx = create_context()
    golden_scenes.GOLDENS.mkdir(parents=True, exist_ok=True)
    for name in names:
        image = golden_scenes.render_scene(ctx, name)
        path = golden_scenes.golden_path(name)
        Image.fromarray(image, "RGB").save(path)
        print(f"wrote {path.relative_to(REPO)} ({image.shape[1]}x{image.shape[0]})")
    ctx.release()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
