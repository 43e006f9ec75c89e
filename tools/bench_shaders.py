"""What a save of each shader file costs the frame that shows it: GLSL compile and link, and the
driver's first use of the new programs (on llvmpipe: LLVM code generation at the first draw or
dispatch).

The renderer draws the demo scene (every default effect) over a copy of the shaders folder, with
an empty IBL disk cache (so the IBL programs are built too). Each shader file is saved with a new
comment at its end (Mesa keeps compiled shaders on disk keyed by their source, so a text never
compiled before is what a real edit is), the library marks the programs that include it stale, and
one frame is drawn and finished. "compile + link" is the time ShaderLibrary spent building those
programs (ShaderLibrary.build_seconds); "first use" is the rest of the frame's extra time over a
frame with nothing changed (median of 5): the driver's code generation, and the work a kept result
needs again (a shadow shader redraws the atlas, an IBL shader recomputes the maps). Last,
lighting.comp is saved back to a text compiled earlier in the run, as an undo in the editor would:
Mesa's caches serve it.

    python tools/bench_shaders.py [--size 320x180] [--edits 3] [--markdown]
"""

from __future__ import annotations

import argparse
import os
import platform
import shutil
import statistics
import tempfile
import time
import uuid
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from engine import resources


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--size", default="320x180")
    parser.add_argument("--edits", type=int, default=3, help="saves per file (medians)")
    parser.add_argument("--markdown", action="store_true")
    args = parser.parse_args(argv)
    width, height = (int(v) for v in args.size.lower().split("x"))

    from engine.app import App
    from engine.hotreload import SHADER_SUFFIXES
    from engine.render.gpu import create_context
    from engine.render.ibl import CACHE_ENV
    from engine.render.renderer import Renderer
    from engine.render.shaders import ShaderLibrary
    from engine.scene.load import load_scene
    from engine.systems.render import RenderSystem
    from engine.world import World

    root = Path(tempfile.mkdtemp(prefix="speculum-shaders-")) / "shaders"
    shutil.copytree(resources.shaders_dir(), root)
    os.environ[CACHE_ENV] = str(root.parent / "ibl-cache")
    ctx = create_context()
    library = ShaderLibrary(ctx, root)

    world = World("bench")
    load_scene(resources.demo_scene(), world)
    renderer = Renderer(ctx, (width, height), shaders=library)
    system = RenderSystem(renderer)
    App(world, render=system).run(3)
    frame = system.last_frame
    assert frame is not None

    def draw() -> float:
        ctx.finish()
        t0 = time.perf_counter()
        renderer.render(frame)
        ctx.finish()
        return (time.perf_counter() - t0) * 1e3

    def steady() -> float:
        return statistics.median(draw() for _ in range(5))

    @contextmanager
    def restored(path: Path) -> Iterator[str]:
        original = path.read_text()
        try:
            yield original
        finally:
            path.write_text(original)
            library.invalidate([path])
            draw()

    rows = []
    unused: list[str] = []
    for path in sorted(p for p in root.rglob("*") if p.suffix in SHADER_SUFFIXES):
        if library.invalidate([path]) == 0:
            unused.append(path.relative_to(root).as_posix())  # no program of this frame includes it
            continue
        draw()
        with restored(path) as original:
            marked, compile_ms, first_use_ms = [], [], []
            for _ in range(args.edits):
                base = steady()
                path.write_text(f"{original}\n// edit {uuid.uuid4().hex}\n")
                marked.append(library.invalidate([path]))
                built = library.build_seconds
                extra = draw() - base
                built = 1e3 * (library.build_seconds - built)
                compile_ms.append(built)
                first_use_ms.append(extra - built)
        rows.append((path.relative_to(root).as_posix(), max(marked), statistics.median(compile_ms),
                     statistics.median(first_use_ms)))

    lighting = root / "lighting" / "lighting.comp"
    undos = []
    with restored(lighting) as original:
        for _ in range(args.edits):
            lighting.write_text(f"{original}\n// edit {uuid.uuid4().hex}\n")
            library.invalidate([lighting])
            draw()
            base = steady()
            lighting.write_text(original)
            library.invalidate([lighting])
            undos.append(draw() - base)
    undo = statistics.median(undos)

    header = (
        f"Demo scene, {width}x{height}, {args.edits} saves per file (medians); {platform.machine()}, "
        f"{os.cpu_count()} cores, {ctx.info['GL_RENDERER']}, Python {platform.python_version()}; steady frame "
        f"{steady():.1f} ms."
    )
    rows.sort(key=lambda row: -(row[2] + row[3]))
    if args.markdown:
        print(header + "\n")
        print("| file saved | programs rebuilt | compile + link (ms) | first use (ms) | added to the frame (ms) |")
        print("|---|---|---|---|---|")
        for name, count, compile_time, first_use in rows:
            print(f"| {name} | {count} | {compile_time:.1f} | {first_use:.1f} | {compile_time + first_use:.1f} |")
        print(f"\nIn no program of this frame: {', '.join(unused) or 'none'}. lighting.comp saved back to a text "
              f"compiled before (an undo): {undo:.1f} ms added.")
    else:
        print(header)
        for name, count, compile_time, first_use in rows:
            print(f"{name:32s} {count:2d} programs  compile+link {compile_time:7.1f} ms  first use {first_use:7.1f} ms")
        print(f"in no program of this frame: {', '.join(unused) or 'none'}; undo of lighting.comp: {undo:.1f} ms")
    renderer.release()
    world.close()
    shutil.rmtree(root.parent, ignore_errors=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
