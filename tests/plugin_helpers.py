"""Helpers for the script and plugin tests: installed distributions on a temporary sys.path entry,
small .usda scenes written as text (the exact spelling users write), ScriptSpecs made by hand."""

from __future__ import annotations

import importlib
import shutil
import subprocess
import sys
import textwrap
import zipfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "speculum-example-plugin"


def build_and_unpack_wheel(project: Path, work: Path) -> Path:
    """Build `project`'s wheel (offline, no build isolation) from a copy in `work`, and unpack it
    into a site folder, which is what installing a pure-Python wheel amounts to. Returns the site
    folder; put it on sys.path with :func:`on_sys_path`. The real pyproject makes the real
    .dist-info/entry_points.txt, so importlib.metadata finds the scripts as after ``pip install``."""
    source = work / "src-copy"
    shutil.copytree(project, source, ignore=shutil.ignore_patterns("build", "*.egg-info", "__pycache__"))
    wheels = work / "wheels"
    subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-q", "-w", str(wheels),
         str(source)],
        check=True,
        capture_output=True,
    )
    (wheel,) = wheels.glob("*.whl")
    site = work / "site"
    zipfile.ZipFile(wheel).extractall(site)
    return site


def fake_distribution(site: Path, name: str, entry_points: dict[str, str], modules: dict[str, str]) -> Path:
    """An installed distribution `name` in `site`: the `modules` (file name -> source) and a
    .dist-info whose entry_points.txt registers `entry_points` (id -> "module:Class") in group
    speculum.scripts."""
    site.mkdir(parents=True, exist_ok=True)
    for file, source in modules.items():
        (site / file).write_text(textwrap.dedent(source))
    info = site / f"{name.replace('-', '_')}-0.0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {name}\nVersion: 0.0.1\n")
    lines = "".join(f"{k} = {v}\n" for k, v in entry_points.items())
    (info / "entry_points.txt").write_text(f"[speculum.scripts]\n{lines}")
    return site


@contextmanager
def on_sys_path(site: Path, *modules: str) -> Iterator[None]:
    """`site` first on sys.path for the duration; `modules` (top-level names) are forgotten after."""
    sys.path.insert(0, str(site))
    importlib.invalidate_caches()
    try:
        yield
    finally:
        sys.path.remove(str(site))
        for name in list(sys.modules):
            if name.split(".")[0] in modules:
                del sys.modules[name]
        importlib.invalidate_caches()


def write_usda(path: Path, prims: dict[str, list[str]], extra: str = "") -> Path:
    """A Y-up, metre .usda at `path` with one Xform per entry of `prims` (prim name -> attribute
    lines as written in .usda, e.g. ``custom string[] engine:scripts = ["Rotator"]``) under /World."""
    body = []
    for name, lines in prims.items():
        attrs = "\n".join(f"        {line}" for line in lines)
        body.append(f'    def Xform "{name}"\n    {{\n{attrs}\n    }}\n')
    text = (
        '#usda 1.0\n(\n    metersPerUnit = 1\n    upAxis = "Y"\n)\n\n'
        'def Xform "World"\n{\n' + "\n".join(body) + extra + "}\n"
    )
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)
    return path


def write_scene_script(scene_dir: Path, module: str, source: str) -> Path:
    """scene_dir/scripts/<module>.py holding `source` (dedented)."""
    folder = scene_dir / "scripts"
    folder.mkdir(parents=True, exist_ok=True)
    file = folder / f"{module}.py"
    file.write_text(textwrap.dedent(source))
    return file


def loader_makes_script_specs(tmp_path: Path) -> bool:
    """Whether engine/scene's loader fills ScriptSpec from ``engine:scripts`` yet (issue 3)."""
    from engine.components import ScriptSpec
    from engine.scene.load import load_scene
    from engine.world import World

    scene = write_usda(tmp_path / "probe" / "probe.usda", {"P": ['custom string[] engine:scripts = ["Rotator"]']})
    world = World("probe")
    try:
        load_scene(scene, world)
        return bool(world.get_component(ScriptSpec))
    finally:
        world.close()
