"""Benchmark scale (issue 18): 10,000 distinct boxes against 100, in Speculum and in Panda3D.

The scenes of tools/scale_scene.py: N distinct box meshes on a grid in 16 materials, one sun, a
camera orbiting with the built-in Orbit script (10 degrees a second). Speculum renders each at
--size with every default effect (shadows, SSAO, SSR, IBL from the default rig), frames timed with
the GPU finished (ctx.finish) after App.step; medians over --frames after two warm-up frames.
Then 10,000 Cube prims with a Rotator script each, at 64x64. Panda3D (PyPI `panda3d`, offscreen
through its headless EGL display) draws the same boxes with its defaults (per-vertex lighting from
one directional light, no shadows), once with one NodePath per box and once flattened
(`flattenStrong`, Panda's own batching), the camera orbiting the same way. Every figure is one run
of this script, so they compare side by side.

    python tools/bench_scale.py [--size 320x180] [--frames 10] [--markdown]
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "tools"))

from scale_scene import MATERIALS, write_scene  # noqa: E402


def speculum_frame(scene: Path, size: tuple[int, int], frames: int,
                   overrides: list[str] | None = None) -> dict[str, float]:
    from engine.app import App
    from engine.render.gpu import create_context
    from engine.render.renderer import Renderer
    from engine.session import open_scene, start_animation
    from engine.systems.render import RenderSystem

    t0 = time.perf_counter()
    world, loaded = open_scene(scene)
    load = time.perf_counter() - t0
    if overrides:
        from engine.session import apply_camera_overrides

        apply_camera_overrides(world, overrides)
    ctx = create_context()
    renderer = Renderer(ctx, size=size)
    app = App(world, render=RenderSystem(renderer), animator=start_animation(world, loaded))
    app.run(2)
    ctx.finish()
    times, scripts, render = [], [], []
    for _ in range(frames):
        t = time.perf_counter()
        app.step(1 / 60)
        ctx.finish()
        times.append(time.perf_counter() - t)
        scripts.append(app.timings["scripts"])
        render.append(app.timings["render"])
    app.close()
    renderer.release()
    ctx.release()
    return {"load_s": load, "frame_ms": 1e3 * statistics.median(times), "scripts_ms": 1e3 * statistics.median(scripts),
            "render_ms": 1e3 * statistics.median(render)}


PANDA = r'''
import math, statistics, sys, time
from panda3d.core import loadPrcFileData
w, h, boxes, frames = (int(v) for v in sys.argv[1:5])
flatten = sys.argv[5] == "1"
loadPrcFileData("", f"load-display p3headlessgl\nwindow-type offscreen\nwin-size {w} {h}\naudio-library-name null\n"
                    "sync-video false\nnotify-level error")
from direct.showbase.ShowBase import ShowBase
from panda3d.core import (DirectionalLight, Geom, GeomNode, GeomTriangles, GeomVertexData, GeomVertexFormat,
                          GeomVertexWriter, Material, NodePath)
base = ShowBase()
t0 = time.perf_counter()
side = max(1, math.ceil(math.sqrt(boxes)))
spacing, extent = 1.5, side * 1.5
materials = []
for m in range(MATERIALS):
    mat = Material()
    hue = m / MATERIALS
    mat.setDiffuse((0.5 + 0.5 * math.cos(6.283 * hue), 0.5 + 0.5 * math.cos(6.283 * (hue + 0.33)),
                    0.5 + 0.5 * math.cos(6.283 * (hue + 0.67)), 1))
    materials.append(mat)
faces = [((-1, 0, 0), [0, 1, 3, 2]), ((1, 0, 0), [4, 6, 7, 5]), ((0, -1, 0), [0, 4, 5, 1]), ((0, 1, 0), [2, 3, 7, 6]),
         ((0, 0, -1), [0, 2, 6, 4]), ((0, 0, 1), [1, 5, 7, 3])]
root = base.render.attachNewNode("boxes")
fmt = GeomVertexFormat.getV3n3()
for i in range(boxes):
    x, z = (i % side) * spacing - extent / 2, (i // side) * spacing - extent / 2
    hh = 0.3 + 0.7 * ((i * 7919) % 101) / 100.0
    corners = [(a * 0.5, b * hh, c * 0.5) for a in (-1, 1) for b in (0, 1) for c in (-1, 1)]
    data = GeomVertexData("box", fmt, Geom.UHStatic)
    vw, nw = GeomVertexWriter(data, "vertex"), GeomVertexWriter(data, "normal")
    tris = GeomTriangles(Geom.UHStatic)
    for f, (normal, quad) in enumerate(faces):
        for q in quad:
            p = corners[q]
            vw.addData3(p[0], -p[2], p[1])  # Y-up to Panda's Z-up
            nw.addData3(normal[0], -normal[2], normal[1])
        tris.addVertices(4 * f, 4 * f + 2, 4 * f + 1)
        tris.addVertices(4 * f, 4 * f + 3, 4 * f + 2)
    geom = Geom(data)
    geom.addPrimitive(tris)
    node = GeomNode(f"B{i}")
    node.addGeom(geom)
    np_ = root.attachNewNode(node)
    np_.setPos(x, -z, 0)
    np_.setMaterial(materials[i % MATERIALS])
if flatten:
    root.flattenStrong()
sun = DirectionalLight("sun")
sun_np = base.render.attachNewNode(sun)
sun_np.setHpr(30, -50, 0)
base.render.setLight(sun_np)
base.disableMouse()
lens = base.cam.node().getLens()
lens.setFov(60)
lens.setNearFar(0.1, 10 * extent)
build = time.perf_counter() - t0
yaw = 0.0
def place():
    pitch = math.radians(35)
    d = extent
    turn = math.radians(yaw)
    base.cam.setPos(d * math.cos(pitch) * math.sin(turn), -d * math.cos(pitch) * math.cos(turn), d * math.sin(pitch))
    base.cam.lookAt(0, 0, 0)
for _ in range(2):
    place(); base.graphicsEngine.renderFrame()
base.graphicsEngine.syncFrame()
times = []
for _ in range(frames):
    t = time.perf_counter()
    yaw += 10.0 / 60.0
    place()
    base.graphicsEngine.renderFrame()
    base.graphicsEngine.syncFrame()
    base.win.getGsg().finish() if hasattr(base.win.getGsg(), "finish") else None
    times.append(time.perf_counter() - t)
print(build, 1e3 * statistics.median(times))
'''


def panda_frame(size: tuple[int, int], boxes: int, frames: int, flatten: bool) -> tuple[float, float]:
    code = f"MATERIALS = {MATERIALS}\n" + PANDA
    out = subprocess.run([sys.executable, "-c", code, str(size[0]), str(size[1]), str(boxes), str(frames),
                          "1" if flatten else "0"], capture_output=True, text=True, check=True)
    build, frame = (float(v) for v in out.stdout.split()[-2:])
    return build, frame


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--size", default="320x180")
    parser.add_argument("--frames", type=int, default=10)
    parser.add_argument("--markdown", action="store_true")
    args = parser.parse_args()
    size = tuple(int(v) for v in args.size.split("x"))
    assert len(size) == 2
    rows = []
    with tempfile.TemporaryDirectory() as folder:
        small = write_scene(Path(folder) / "b100.usda", 100)
        big = write_scene(Path(folder) / "b10k.usda", 10_000)
        cubes = write_scene(Path(folder) / "c10k.usda", 10_000, cubes=True)
        s100 = speculum_frame(small, size, args.frames)  # type: ignore[arg-type]
        s10k = speculum_frame(big, size, args.frames)  # type: ignore[arg-type]
        sc = speculum_frame(cubes, (64, 64), args.frames)
        off = ["shadows.enabled=false", "ssao.enabled=false", "ssr.enabled=false"]
        s100_off = speculum_frame(small, size, args.frames, off)  # type: ignore[arg-type]
        s10k_off = speculum_frame(big, size, args.frames, off)  # type: ignore[arg-type]
    rows.append(("Speculum, 100 boxes", s100["load_s"], s100["frame_ms"]))
    rows.append(("Speculum, 10,000 boxes", s10k["load_s"], s10k["frame_ms"]))
    rows.append(("Speculum, 100 boxes, shadows, SSAO and SSR off", s100_off["load_s"], s100_off["frame_ms"]))
    rows.append(("Speculum, 10,000 boxes, shadows, SSAO and SSR off", s10k_off["load_s"], s10k_off["frame_ms"]))
    for flatten in (False, True):
        for boxes in (100, 10_000):
            build, frame = panda_frame(size, boxes, args.frames, flatten)  # type: ignore[arg-type]
            rows.append((f"Panda3D, {boxes:,} boxes, {'flattened' if flatten else 'one NodePath each'}", build, frame))
    ratio = s10k["frame_ms"] / s100["frame_ms"]
    if args.markdown:
        print(f"| {args.size} | load or build (s) | frame (ms) | frames per second |")  # noqa: T201
        print("|---|---|---|---|")  # noqa: T201
        for name, load, frame in rows:
            print(f"| {name} | {load:.2f} | {frame:.1f} | {1e3 / frame:.1f} |")  # noqa: T201
    else:
        for name, load, frame in rows:
            print(f"{name}: load {load:.2f} s, frame {frame:.1f} ms ({1e3 / frame:.1f} fps)")  # noqa: T201
    print(f"Speculum 10,000 / 100 boxes, a frame: {ratio:.2f}x")  # noqa: T201
    print(f"Speculum, 10,000 Cubes with a Rotator each at 64x64: load {sc['load_s']:.2f} s, frame "  # noqa: T201
          f"{sc['frame_ms']:.1f} ms (scripts {sc['scripts_ms']:.1f} ms, render {sc['render_ms']:.1f} ms)")


if __name__ == "__main__":
    main()
