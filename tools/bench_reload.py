"""Hot-reload latency: from a write on disk to the end of the first frame that shows it.

The frame loop runs as the player's does (App.step with a HotReload, then ctx.finish() standing in
for the swap), headless on EGL. For each edit the clock starts just before the file is written and
stops when the frame whose reload handled it has finished on the GPU; the debounce (50 ms) is
included. Cases: a shader edit and an attribute edit on the demo scene, and an attribute edit on
usd-wg's teapotScene_layout (about 6,000 prims); 20 edits each, medians. Copies of the files are
edited in a temporary folder.

    python tools/bench_reload.py [--edits 20] [--size 320x180] [--markdown]
"""

from __future__ import annotations

import argparse
import platform
import re
import shutil
import statistics
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

from engine.app import App
from engine.hotreload import FileWatcher, HotReload, watch_scene, watch_shaders
from engine.render.gpu import create_context
from engine.render.renderer import Renderer
from engine.render.shaders import ShaderLibrary
from engine.resources import scenes_dir, shaders_dir
from engine.scene.load import load_scene
from engine.scene.reconcile import SceneReloader
from engine.systems.render import RenderSystem
from engine.world import World

ROOT = Path(__file__).resolve().parents[1]
USD_WG = ROOT.parent / "shared" / "usd-wg"


class Loop:
    """A scene, a renderer and a reload router, stepped like the player's loop."""

    def __init__(self, ctx, scene: Path, shaders: Path, size: tuple[int, int]) -> None:  # type: ignore[no-untyped-def]
        self.ctx = ctx
        self.world = World(scene.stem)
        self.loaded = load_scene(scene, self.world)
        self.library = ShaderLibrary(ctx, root=shaders)
        self.renderer = Renderer(ctx, size=size, shaders=self.library)
        self.reload = HotReload(FileWatcher(debounce=0.05))
        self.app = App(self.world, render=RenderSystem(self.renderer), reload=self.reload)
        watch_shaders(self.reload, self.library)
        watch_scene(self.reload, SceneReloader(self.world, self.loaded))
        self.handled = 0
        self.handled_at = 0.0
        self.reload.on("count", lambda p: True, self._count)
        self.reload.start()
        self.frame_times: list[float] = []
        #: seconds from each write to the moment its reload was handled (event + debounce + wait)
        self.to_handler: list[float] = []

    def _count(self, paths: set[Path]) -> None:
        self.handled += 1
        self.handled_at = time.perf_counter()

    def frame(self) -> None:
        t0 = time.perf_counter()
        self.app.step(1 / 60)
        self.ctx.finish()
        self.frame_times.append(time.perf_counter() - t0)

    def latency(self, edit: Callable[[], None], timeout: float = 5.0) -> float:
        """Seconds from `edit()` (a write) to the end of the frame that handled it."""
        before = self.handled
        start = time.perf_counter()
        edit()
        while time.perf_counter() - start < timeout:
            self.frame()
            if self.handled > before:
                end = time.perf_counter()
                self.to_handler.append(self.handled_at - start)
                return end - start
        raise RuntimeError("the edit was never picked up")

    def take_handled(self) -> list[float]:
        """The write -> handled delays recorded since the last call."""
        out, self.to_handler = self.to_handler, []
        return out

    def close(self) -> None:
        self.reload.stop()
        self.app.close()
        self.renderer.release()


def shader_case(loop: Loop, shaders: Path, edits: int) -> list[float]:
    lighting = shaders / "lighting" / "lighting.comp"
    original = lighting.read_text()
    out = []
    for i in range(edits):
        text = original + f"\n// edit {i}\n"
        out.append(loop.latency(lambda text=text: lighting.write_text(text)))  # type: ignore[misc]
        for _ in range(3):
            loop.frame()
    lighting.write_text(original)
    return out


def attribute_case(loop: Loop, layer: Path, pattern: str, make: Callable[[int], str], edits: int) -> list[float]:
    original = layer.read_text()
    match = re.search(pattern, original)
    if match is None:
        raise RuntimeError(f"{layer}: nothing matches {pattern!r}")
    out = []
    for i in range(edits):
        text = original[: match.start()] + make(i) + original[match.end():]
        out.append(loop.latency(lambda text=text: layer.write_text(text)))  # type: ignore[misc]
        for _ in range(3):
            loop.frame()
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--edits", type=int, default=20)
    parser.add_argument("--size", default="320x180")
    parser.add_argument("--markdown", action="store_true")
    args = parser.parse_args()
    size = tuple(int(v) for v in args.size.split("x"))
    ctx = create_context()
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        shaders = work / "shaders"
        shutil.copytree(shaders_dir(), shaders, ignore=shutil.ignore_patterns("__pycache__", "*.py"))
        demo_dir = work / "scenes"
        shutil.copytree(scenes_dir(), demo_dir, ignore=shutil.ignore_patterns("__pycache__", "*.py"))
        demo = demo_dir / "shaderballs.usda"
        loop = Loop(ctx, demo, shaders, size)  # type: ignore[arg-type]
        for _ in range(5):
            loop.frame()
        frame_ms = 1e3 * statistics.median(loop.frame_times[-5:])
        rows.append(("shader edit, demo", shader_case(loop, shaders, args.edits), frame_ms, loop.take_handled()))
        rows.append(("attribute edit, demo", attribute_case(
            loop, demo, r"double3 xformOp:translate = \([^)]*\)",
            lambda i: f"double3 xformOp:translate = ({-4 + 0.01 * i}, 0, 0)", args.edits), frame_ms,
            loop.take_handled()))
        loop.close()
        if USD_WG.is_dir():
            vfx = work / "intent-vfx"
            shutil.copytree(USD_WG / "intent-vfx", vfx)
            layout = vfx / "scenes" / "teapotScene_layout.usd"
            loop = Loop(ctx, layout, shaders, size)  # type: ignore[arg-type]
            for _ in range(5):
                loop.frame()
            frame_ms = 1e3 * statistics.median(loop.frame_times[-5:])
            rows.append(("attribute edit, teapotScene_layout", attribute_case(
                loop, layout, r"double3 xformOp:translate = \(0\.7, 0, 0\)",
                lambda i: f"double3 xformOp:translate = (0.7, {0.01 * i}, 0)", args.edits), frame_ms,
                loop.take_handled()))
            loop.close()
    machine = f"{platform.machine()}, Python {platform.python_version()}, {ctx.info['GL_RENDERER']}"
    if args.markdown:
        print(f"Machine: {machine}; frames {args.size}; {args.edits} edits per case; debounce 50 ms\n")
        print("| case | write -> frame shown, median (ms) | max (ms) | write -> reload handled, median (ms) "
              "| frame time (ms) |")
        print("|---|---|---|---|---|")
        for name, values, frame, handled in rows:
            print(f"| {name} | {1e3 * statistics.median(values):.0f} | {1e3 * max(values):.0f} | "
                  f"{1e3 * statistics.median(handled):.0f} | {frame:.0f} |")
    else:
        print(machine)
        for name, values, frame, _handled in rows:
            print(f"{name:>36}: median {1e3 * statistics.median(values):6.0f} ms, max {1e3 * max(values):6.0f} ms "
                  f"(frame {frame:.0f} ms)")


if __name__ == "__main__":
    main()
