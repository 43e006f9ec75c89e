"""Write docs/conformance.md: `speculum check` over every USD file of ../shared/usd-wg.

    .venv/bin/python tools/conformance.py [USD_WG_DIR] [-o docs/conformance.md]

One row per .usd/.usda file: what loaded (engine/scene/report.py's counts), how many warnings and
errors, and the unsupported USD features met (one name each). Files that USD itself cannot open are
listed with the error. The rendering side is checked by tests/test_conformance.py.
"""

from __future__ import annotations

import argparse
import logging
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from engine.scene import SceneError, load_scene  # noqa: E402
from engine.scene.report import build_report  # noqa: E402
from engine.world import World  # noqa: E402

DEFAULT_ASSETS = ROOT.parent / "shared" / "usd-wg"
DEFAULT_OUT = ROOT / "docs" / "conformance.md"


def row(root: Path, path: Path) -> tuple[str, float]:
    """The table row of one file, and the seconds its load took."""
    name = f"`{path.relative_to(root)}`"
    world = World(path.stem)
    start = time.perf_counter()
    try:
        loaded = load_scene(path, world)
    except SceneError as error:
        message = str(error).replace(str(root) + "/", "").replace("|", "\\|")
        world.close()
        return f"| {name} | not loaded: {message} | 1 error | - |", time.perf_counter() - start
    elapsed = time.perf_counter() - start
    report = build_report(world, loaded)
    world.close()
    parts = [f"{report.entities} entities", f"{report.mesh_renderers} meshes"]
    if report.instances:
        parts.append(f"{report.instances} instances")
    if report.materials:
        parts.append(f"{report.materials} materials")
    if report.textures:
        parts.append(f"{report.textures} textures")
    lights = sum(report.lights.values()) + len(report.environments)
    if lights:
        parts.append(f"{lights} lights")
    if report.default_rig:
        parts.append("default light rig")
    parts.append("default camera" if report.active_camera == "/__speculum_default_camera__" else "camera")
    warnings = f"{len(report.warnings)}" + (f", {len(report.errors)} errors" if report.errors else "")
    unsupported = ", ".join(report.unsupported) or "-"
    return f"| {name} | {', '.join(parts)} | {warnings} | {unsupported} |", elapsed


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("assets", nargs="?", type=Path, default=DEFAULT_ASSETS)
    parser.add_argument("-o", "--output", type=Path, default=DEFAULT_OUT)
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.CRITICAL)  # the table holds the findings
    root: Path = args.assets.resolve()
    files = sorted(p for p in root.rglob("*") if p.suffix in (".usd", ".usda"))
    if not files:
        print(f"no USD files under {root}", file=sys.stderr)
        return 1
    rows, total = [], 0.0
    for path in files:
        text, seconds = row(root, path)
        rows.append(text)
        total += seconds
    lines = [
        "# Conformance: the USD Working Group's assets",
        "",
        "`python tools/conformance.py` runs `speculum check`'s loader and report over every .usd/.usda of",
        f"`../shared/usd-wg` ({len(files)} files, see its PROVENANCE.md), one row per file: what loaded, the",
        "number of warnings (and errors), and the USD features met that the engine does not support yet.",
        "`speculum check FILE` prints the whole report of one file, warnings included. tests/test_conformance.py",
        "renders every file at 64 x 64 and checks Z-up, the Teapot's variants and the chess set's pawns.",
        "",
        "Common entries: `subdivision catmullClark` (USD's default scheme: drawn as the control cage),",
        "`model:drawMode` (cards and boxes: the full geometry is drawn). MaterialX looks (.mtlx documents",
        "referenced from USD, USD-native networks) are read by engine/scene/materialx.py. The two",
        "`framesPerSecond` files with invalid values are refused by USD itself.",
        "",
        f"Loading all of them took {total:.1f} s here.",
        "",
        "| file | loaded | warnings | unsupported |",
        "|---|---|---|---|",
        *rows,
        "",
    ]
    args.output.write_text("\n".join(lines))
    print(f"wrote {args.output} ({len(files)} files, {total:.1f} s of loading)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
