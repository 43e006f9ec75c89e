"""Benchmark what a frame costs when only time changes: the AnimationSystem against a reload.

Scenes of N cubes under one Xform (written to a temporary folder), of which M have a translate and
a rotateY animated over 96 time codes; the rest are still. For each scene: the load (what a reload
of the whole scene would cost at least), then frames at 24 fps with no renderer, timing the App's
stages: ``animation`` (the play head moves, the animated attributes are sampled and written) and
``transforms`` (TransformSystem recomposing the dirty subtrees). Medians over the frames.

    python tools/bench_animation.py [--cubes 10000] [--frames 48] [--markdown]
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

from pxr import Gf, Sdf, Usd, UsdGeom


def write_scene(path: Path, cubes: int, animated: int) -> Path:
    layer = Sdf.Layer.CreateNew(str(path))
    stage = Usd.Stage.Open(layer)
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y)
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)
    stage.SetStartTimeCode(0)
    stage.SetEndTimeCode(96)
    with Sdf.ChangeBlock():
        root = Sdf.CreatePrimInLayer(layer, "/World")
        root.specifier = Sdf.SpecifierDef
        root.typeName = "Xform"
        side = int(cubes ** 0.5) + 1
        for i in range(cubes):
            spec = Sdf.CreatePrimInLayer(layer, f"/World/Cube_{i}")
            spec.specifier = Sdf.SpecifierDef
            spec.typeName = "Cube"
            size = Sdf.AttributeSpec(spec, "size", Sdf.ValueTypeNames.Double)
            size.default = 0.5
            x, z = float(i % side), float(i // side)
            translate = Sdf.AttributeSpec(spec, "xformOp:translate", Sdf.ValueTypeNames.Double3)
            rotate = Sdf.AttributeSpec(spec, "xformOp:rotateY", Sdf.ValueTypeNames.Float)
            if i < animated:
                layer.SetTimeSample(translate.path, 0.0, Gf.Vec3d(x, 0, z))
                layer.SetTimeSample(translate.path, 96.0, Gf.Vec3d(x, 2, z))
                layer.SetTimeSample(rotate.path, 0.0, 0.0)
                layer.SetTimeSample(rotate.path, 96.0, 360.0)
            else:
                translate.default = Gf.Vec3d(x, 0, z)
                rotate.default = 0.0
            order = Sdf.AttributeSpec(spec, "xformOpOrder", Sdf.ValueTypeNames.TokenArray,
                                      variability=Sdf.VariabilityUniform)
            order.default = ["xformOp:translate", "xformOp:rotateY"]
    layer.Save()
    return path


def measure(path: Path, frames: int) -> dict[str, float]:
    from engine.app import App
    from engine.scene.load import load_scene
    from engine.session import start_animation
    from engine.world import World

    world = World("bench")
    t0 = time.perf_counter()
    loaded = load_scene(path, world)
    load_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    animator = start_animation(world, loaded, loop=True)
    discover_s = time.perf_counter() - t0
    app = App(world, animator=animator)
    app.step(1 / 24)  # the first frame (numba compiled, the first sample)
    stages: dict[str, list[float]] = {"animation": [], "transforms": []}
    for _ in range(frames):
        app.step(1 / 24)
        for name in stages:
            stages[name].append(app.timings[name])
    app.close()
    return {
        "load_ms": 1e3 * load_s,
        "discover_ms": 1e3 * discover_s,
        "animation_ms": 1e3 * statistics.median(stages["animation"]),
        "transforms_ms": 1e3 * statistics.median(stages["transforms"]),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cubes", type=int, default=10_000)
    parser.add_argument("--frames", type=int, default=48)
    parser.add_argument("--markdown", action="store_true")
    args = parser.parse_args()
    n = args.cubes
    cases = [(n, 0), (n, 100), (n, n // 10), (n, n)]
    rows = []
    with tempfile.TemporaryDirectory() as folder:
        for cubes, animated in cases:
            path = write_scene(Path(folder) / f"cubes_{cubes}_{animated}.usda", cubes, animated)
            rows.append((cubes, animated, measure(path, args.frames)))
    if args.markdown:
        print("| cubes | animated | load (ms) | finding the animated (ms) | animation stage a frame (ms) "  # noqa: T201
              "| transforms stage a frame (ms) |")
        print("|---|---|---|---|---|---|")  # noqa: T201
    for cubes, animated, r in rows:
        if args.markdown:
            print(f"| {cubes:,} | {animated:,} | {r['load_ms']:.0f} | {r['discover_ms']:.1f} | "  # noqa: T201
                  f"{r['animation_ms']:.2f} | {r['transforms_ms']:.2f} |")
        else:
            print(f"{cubes} cubes, {animated} animated: load {r['load_ms']:.0f} ms, discover "  # noqa: T201
                  f"{r['discover_ms']:.1f} ms, animation {r['animation_ms']:.2f} ms/frame, "
                  f"transforms {r['transforms_ms']:.2f} ms/frame")


if __name__ == "__main__":
    main()
