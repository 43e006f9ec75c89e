"""Hot-reload latency: from a write on disk to the first presented frame that shows it.

The real player (engine/player.py: a glfw window, here under Xvfb) runs its loop as Player.run
does (Player.turn: window events, App.step with hot reload first, blit, swap; or, drawing on demand
with nothing changed, a wait that input or the file watcher ends). The edits are written by another process,
as an editor's save would be, each at a random moment of the loop (uniform over one frame time), so
that the wait for the frame in flight is what a save meets: neither always a whole frame nor never
one. The clock starts just before the writer opens the file (time.monotonic, CLOCK_MONOTONIC, which
both processes share) and stops when the swap of the frame whose reload handled the change returns;
the debounce is included. Cases: a shader edit (the player given a copy of the shaders folder,
``--shaders``) and an attribute edit on the demo scene, and an attribute edit on usd-wg's
teapotScene_layout (about 6,000 prims); 20 edits each, medians. Copies of the files are edited in a
temporary folder.

    xvfb-run -a -s "-screen 0 1280x720x24" python tools/bench_reload.py [--edits 20] [--size 320x180] [--markdown]
                                                  [--usd-wg DIR]   # where intent-vfx/ is
    python tools/bench_reload.py --headless ...   # no display: the same loop, presented offscreen
                                                  # (engine.player.HeadlessWindow); on a GPU machine
                                                  # this is how its driver is measured
"""

from __future__ import annotations

import argparse
import json
import platform
import random
import re
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

from engine.input import Input
from engine.player import HeadlessWindow, NoDisplayError, Player, PlayOptions
from engine.resources import scenes_dir, shaders_dir

ROOT = Path(__file__).resolve().parents[1]
USD_WG = ROOT.parent / "shared" / "usd-wg"

#: The editor: reads {"delay": s, "path": p, "text": t} lines, sleeps, writes, prints the time it
#: began the write (time.monotonic: the same clock as this process's).
WRITER = """
import json, sys, time
for line in sys.stdin:
    job = json.loads(line)
    time.sleep(job["delay"])
    start = time.monotonic()
    with open(job["path"], "w") as f:
        f.write(job["text"])
    print(start, flush=True)
"""


class Writer:
    """Another process that writes files when told, as an editor would."""

    def __init__(self) -> None:
        self.process = subprocess.Popen([sys.executable, "-c", WRITER], stdin=subprocess.PIPE,
                                        stdout=subprocess.PIPE, text=True)

    def write(self, path: Path, text: str, delay: float) -> None:
        """Write `text` to `path` in `delay` seconds; :meth:`started` then says when it began."""
        assert self.process.stdin is not None
        self.process.stdin.write(json.dumps({"delay": delay, "path": str(path), "text": text}) + "\n")
        self.process.stdin.flush()

    def started(self) -> float:
        assert self.process.stdout is not None
        return float(self.process.stdout.readline())

    def close(self) -> None:
        assert self.process.stdin is not None
        self.process.stdin.close()
        self.process.wait(timeout=5)


class Loop:
    """The player on a scene, stepped frame by frame, counting the changes its reload handles."""

    def __init__(self, scene: Path, shaders: Path, size: tuple[int, int], writer: Writer, continuous: bool,
                 headless: bool) -> None:
        self.writer = writer
        options = PlayOptions(scene=scene, size=size, vsync=False, shaders=shaders, continuous=continuous)
        self.player = Player(options, window=HeadlessWindow(size, Input()) if headless else None)
        self.handled = 0
        self.handled_at = 0.0
        self.player.reload.on("count", lambda p: True, self._count)
        self.frame_starts: list[float] = []
        #: per edit, the frames that began after the write and before the one that handled it
        #: (0: the change made the first frame after the write)
        self.late: list[int] = []
        #: per edit, seconds the frame that handled it took (its reload, any recompile, the drawing)
        self.showing: list[float] = []
        #: per edit, seconds of that frame spent building programs (ShaderLibrary.build_seconds: GLSL
        #: compile and link; the driver's code generation at first use is the rest of a shader edit)
        self.building: list[float] = []
        self._built = 0.0  # build seconds of the last frame drawn
        #: seconds from each write to the moment its change was handed out (event, debounce, wait)
        self.to_handler: list[float] = []
        self.random = random.Random(7)

    def _count(self, paths: set[Path]) -> None:
        self.handled += 1
        self.handled_at = time.monotonic()

    def frame(self, timeout: float = 5.0) -> None:
        """Turns of the player's loop (Player.turn, what Player.run repeats) until one draws."""
        deadline = time.monotonic() + timeout
        library = self.player.renderer.shaders
        while time.monotonic() < deadline:
            t0 = time.monotonic()
            built = library.build_seconds
            if self.player.turn():
                self.frame_starts.append(t0)
                self._built = library.build_seconds - built
                return
        raise RuntimeError(f"the player drew nothing for {timeout} s")

    def draw(self) -> None:
        """One frame, drawn whether or not anything changed (to time the frame)."""
        self.player.frame()

    def settle(self) -> None:
        """Draw until the player would wait (on demand; continuous: three frames)."""
        for _ in range(3 if not self.player.on_demand else 50):
            if self.player.on_demand and self.player._settle <= 0:
                return
            self.frame()

    def frame_time(self) -> float:
        """Median of the last few frames (as the player times them: without an idle wait), seconds."""
        return statistics.median(self.player.frame_times[-5:])

    def latency(self, path: Path, text: str, timeout: float = 5.0) -> float:
        """Seconds from the write of `text` to `path` (by the writer, at a random moment within the
        next frame time) to the end of the swap of the frame that handled it."""
        before = self.handled
        self.writer.write(path, text, delay=self.random.uniform(0.0, self.frame_time()))
        start: float | None = None
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            self.frame()
            if self.handled > before:
                end = time.monotonic()
                if start is None:
                    start = self.writer.started()
                if self.handled_at < start:  # a change written before this one (restore() prevents it)
                    before = self.handled
                    continue
                self.to_handler.append(self.handled_at - start)
                self.late.append(sum(1 for t in self.frame_starts[:-1] if t > start))
                self.showing.append(self.player.frame_times[-1])  # the frame alone, without a wait before it
                self.building.append(self._built)
                return end - start
        raise RuntimeError("the edit was never picked up")

    def restore(self, path: Path, text: str, timeout: float = 5.0) -> None:
        """Write `text` to `path` (not timed) and draw until its change was handled and the player
        settled, so that it is not taken for the next edit's."""
        before = self.handled
        path.write_text(text)
        deadline = time.monotonic() + timeout
        while self.handled == before:
            if time.monotonic() > deadline:
                raise RuntimeError(f"the restore of {path} was never picked up")
            self.frame()
        self.settle()

    def take_handled(self) -> Handled:
        """Since the last call: the write -> handed out delays, the frames each change was late by,
        the times of the frames that showed them, and what those frames spent building programs."""
        out = self.to_handler, self.late, self.showing, self.building
        self.to_handler, self.late, self.showing, self.building = [], [], [], []
        return out

    def renderer_name(self) -> str:
        return str(self.player.ctx.info["GL_RENDERER"])

    def close(self) -> None:
        self.player.close()


def shader_case(loop: Loop, shaders: Path, edits: int) -> list[float]:
    lighting = shaders / "lighting" / "lighting.comp"
    original = lighting.read_text()
    marker = "imageStore(u_hdr, pixel"
    if marker not in original:
        raise RuntimeError(f"{lighting}: no {marker!r} to edit before")
    out = []
    for i in range(edits):
        # A change of the code (the lit colour scaled by 1 + (i + 1) 1e-7), and a nonce in a comment
        # so that no text repeats from run to run: Mesa's on-disk shader cache, keyed by the source,
        # would otherwise serve the edits of an earlier run without compiling them.
        scale = 1.0 + 1e-7 * (i + 1)
        edited = original.replace(marker, f"color *= {scale!r}; // edit {i} {time.time_ns()}\n    {marker}", 1)
        out.append(loop.latency(lighting, edited))
        loop.settle()
    loop.restore(lighting, original)
    return out


def attribute_case(loop: Loop, layer: Path, pattern: str, make: Callable[[int], str], edits: int) -> list[float]:
    original = layer.read_text()
    match = re.search(pattern, original)
    if match is None:
        raise RuntimeError(f"{layer}: nothing matches {pattern!r}")
    out = []
    for i in range(edits):
        out.append(loop.latency(layer, original[: match.start()] + make(i) + original[match.end():]))
        loop.settle()
    loop.restore(layer, original)
    return out


Handled = tuple[list[float], list[int], list[float], list[float]]
Row = tuple[str, list[float], float, Handled]
Cases = Callable[["Loop"], list[tuple[str, list[float], Handled]]]


def measure(scene: Path, shaders: Path, size: tuple[int, int], writer: Writer, cases: Cases,
            continuous: bool, headless: bool) -> tuple[list[Row], str]:
    """Open the player on `scene`; `cases` returns (name, latencies, Loop.take_handled())."""
    loop = Loop(scene, shaders, size, writer, continuous, headless)
    try:
        for _ in range(5):
            loop.draw()
        frame = loop.frame_time()
        loop.settle()
        mode = "continuous" if continuous else "on demand"
        rows = [(f"{name}, {mode}", values, frame, handled) for name, values, handled in cases(loop)]
        return rows, loop.renderer_name()
    finally:
        loop.close()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--edits", type=int, default=20)
    parser.add_argument("--size", default="320x180")
    parser.add_argument("--markdown", action="store_true")
    parser.add_argument("--headless", action="store_true",
                        help="no window: the player presents to an offscreen framebuffer of a headless EGL "
                             "context (a GPU machine's driver), its swap a glFinish")
    parser.add_argument("--usd-wg", type=Path, default=USD_WG,
                        help="the usd-wg assets folder holding intent-vfx/ (default: ../shared/usd-wg); "
                             "teapotScene_layout's case is skipped where it is missing")
    args = parser.parse_args()
    w, h = (int(v) for v in args.size.split("x"))
    size = (w, h)
    writer = Writer()
    rows: list[Row] = []
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        shaders = work / "shaders"
        shutil.copytree(shaders_dir(), shaders, ignore=shutil.ignore_patterns("__pycache__", "*.py"))
        demo_dir = work / "scenes"
        shutil.copytree(scenes_dir(), demo_dir, ignore=shutil.ignore_patterns("__pycache__", "*.py"))
        demo = demo_dir / "shaderballs.usda"

        def demo_cases(loop: Loop) -> list[tuple[str, list[float], Handled]]:
            shader = shader_case(loop, shaders, args.edits)
            shader_handled = loop.take_handled()
            attribute = attribute_case(loop, demo, r"double3 xformOp:translate = \([^)]*\)",
                                       lambda i: f"double3 xformOp:translate = ({-4 + 0.01 * i}, 0, 0)", args.edits)
            return [("shader edit, demo", shader, shader_handled),
                    ("attribute edit, demo", attribute, loop.take_handled())]

        renderer = ""
        for continuous in (False, True):
            try:
                demo_rows, renderer = measure(demo, shaders, size, writer, demo_cases, continuous, args.headless)
            except NoDisplayError as error:
                raise SystemExit(f"{error}\nThis benchmark drives the player: run it under xvfb-run.") from None
            rows += demo_rows
        if (args.usd_wg / "intent-vfx").is_dir():
            vfx = work / "intent-vfx"
            shutil.copytree(args.usd_wg / "intent-vfx", vfx)
            layout = vfx / "scenes" / "teapotScene_layout.usd"

            def teapot_cases(loop: Loop) -> list[tuple[str, list[float], Handled]]:
                values = attribute_case(loop, layout, r"double3 xformOp:translate = \(0\.7, 0, 0\)",
                                        lambda i: f"double3 xformOp:translate = (0.7, {0.01 * i}, 0)", args.edits)
                return [("attribute edit, teapotScene_layout", values, loop.take_handled())]

            for continuous in (False, True):
                rows += measure(layout, shaders, size, writer, teapot_cases, continuous, args.headless)[0]
    writer.close()
    machine = f"{platform.machine()}, Python {platform.python_version()}, {renderer}"
    if args.markdown:
        where = "headless (EGL, offscreen)" if args.headless else "window"
        print(f"Machine: {machine}; {where} {args.size}; {args.edits} edits per case; debounce 50 ms\n")
        print("| case | write -> frame presented, median (ms) | max (ms) | write -> change handed out, median (ms) "
              "| the frame showing it, median (ms) | of which compile + link (ms) | frame time (ms) "
              "| edits a frame late |")
        print("|---|---|---|---|---|---|---|---|")
        for name, values, frame, (handled, late, showing, building) in rows:
            print(f"| {name} | {1e3 * statistics.median(values):.0f} | {1e3 * max(values):.0f} | "
                  f"{1e3 * statistics.median(handled):.0f} | {1e3 * statistics.median(showing):.0f} | "
                  f"{1e3 * statistics.median(building):.0f} | "
                  f"{1e3 * frame:.0f} | {sum(n > 0 for n in late)} |")
    else:
        print(machine)
        for name, values, frame, (handled, late, showing, building) in rows:
            print(f"{name:>36}: median {1e3 * statistics.median(values):6.0f} ms, max {1e3 * max(values):6.0f} ms "
                  f"(handed out after {1e3 * statistics.median(handled):.0f} ms, that frame "
                  f"{1e3 * statistics.median(showing):.0f} ms, {1e3 * statistics.median(building):.0f} ms of it "
                  f"compiling; frames {1e3 * frame:.0f} ms; "
                  f"{sum(n > 0 for n in late)} of {len(late)} a frame late)")


if __name__ == "__main__":
    main()
