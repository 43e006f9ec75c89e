"""A plain (non-editable) install carries the shaders and scenes, and the console script."""

from __future__ import annotations

import subprocess
import sys
import zipfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_wheel_carries_shaders_scenes_and_py_typed(tmp_path: Path) -> None:
    subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-q", "-w", str(tmp_path),
         str(ROOT)],
        check=True,
        capture_output=True,
    )
    (wheel,) = tmp_path.glob("speculum-*.whl")
    names = set(zipfile.ZipFile(wheel).namelist())
    assert "engine/py.typed" in names
    shaders = {
        p.relative_to(ROOT / "shaders").as_posix()
        for p in (ROOT / "shaders").rglob("*")
        if p.is_file() and p.suffix in (".glsl", ".comp", ".vert", ".frag")
    }
    assert shaders, "no shaders in the checkout"
    for rel in shaders:
        assert f"engine/_shaders/{rel}" in names, rel
    scenes = {
        p.relative_to(ROOT / "scenes").as_posix()
        for p in (ROOT / "scenes").rglob("*")
        if p.is_file() and p.suffix not in (".py", ".pyc")
    }
    assert "shaderballs.usda" in scenes  # the default scene and every asset it uses
    for rel in scenes:
        assert f"engine/_scenes/{rel}" in names, rel
    entry_points = next(n for n in names if n.endswith("entry_points.txt"))
    assert "speculum = engine.cli:main" in zipfile.ZipFile(wheel).read(entry_points).decode()
