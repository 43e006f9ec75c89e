"""Benchmark the renderer's passes on a scene (default: scenes/shaderballs.usda) at 1280x720.

Two ways of timing each pass, in alternate rounds: GL timer queries (``Renderer.profile``: the
GPU's time between the pass's first and last command) and wall time around the pass with
ctx.finish() before and after (what the pass costs the frame, Python included). The shadow pass
is timed with its atlas cache off (it redraws every frame, as when the camera or the scene moves);
the frame is also timed whole, with the cache on and off. Then the IBL precompute: cold (an empty
cache folder: cube map, prefiltering, SH, DFG table on the GPU) and cached (a second renderer on
the same folder loads the maps), each in a fresh renderer.

    python tools/bench_render.py [SCENE] [--size 1280x720] [--rounds 15] [--markdown]
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import platform
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np

from engine import resources

REPO = Path(__file__).resolve().parents[1]
PASSES = ("gbuffer", "shadows", "ibl", "lighting", "sky", "taa", "exposure", "bloom", "tonemap")


def default_scene() -> Path:
    shaderballs = REPO / "scenes" / "shaderballs.usda"
    return shaderballs if shaderballs.exists() else resources.demo_scene()


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("scene", nargs="?", type=Path, default=None)
    parser.add_argument("--size", default="1280x720")
    parser.add_argument("--rounds", type=int, default=15)
    parser.add_argument("--markdown", action="store_true")
    args = parser.parse_args(argv)
    width, height = (int(v) for v in args.size.lower().split("x"))
    scene_path = args.scene or default_scene()

    from engine.app import App
    from engine.render.gpu import create_context
    from engine.render.ibl import CACHE_ENV, IBLPass
    from engine.render.renderer import Renderer
    from engine.render.shadows import ShadowPass
    from engine.scene.load import load_scene
    from engine.systems.render import RenderSystem
    from engine.world import World

    ctx = create_context()

    # -- IBL precompute, cold then cached, in fresh renderers on one empty cache folder ---------
    cache = tempfile.mkdtemp(prefix="speculum-bench-")
    os.environ[CACHE_ENV] = cache
    precompute: dict[str, tuple[float, float, str]] = {}
    for label in ("cold", "cached"):
        world = World(label)
        load_scene(scene_path, world)
        renderer = Renderer(ctx, (64, 64))
        App(world, render=RenderSystem(renderer)).run(1)
        env, dfg = renderer.find(IBLPass).last_environment, renderer.find(IBLPass).last_dfg
        assert env is not None and dfg is not None
        precompute[label] = (env.seconds * 1e3, dfg.seconds * 1e3, f"{env.source}/{dfg.source}")
        renderer.release()
        world.close()

    # -- the passes -----------------------------------------------------------------------------
    world = World("bench")
    load_scene(scene_path, world)
    renderer = Renderer(ctx, (width, height))
    system = RenderSystem(renderer)
    App(world, render=system).run(2)  # compiles, uploads, precomputes
    frame = system.last_frame
    assert frame is not None
    steps = {p.name: p for p in renderer.passes}
    shadow_pass = renderer.find(ShadowPass)
    gpu: dict[str, list[float]] = {name: [] for name in PASSES}
    wall: dict[str, list[float]] = {name: [] for name in PASSES}
    frames: dict[str, list[float]] = {"cache off": [], "cache on": []}
    # One caster moved (10 cm along x) and back, alternately: the shadow pass redraws only where it was
    # and is (engine/render/shadows.py); the first draw stands for it.
    moved = dataclasses.replace(frame, draws=list(frame.draws))
    shift = np.eye(4)
    shift[0, 3] = 0.1
    moved.draws[0] = dataclasses.replace(frame.draws[0], world=shift @ frame.draws[0].world)
    partial: list[float] = []
    shadow_pass.cache = False
    for _ in range(args.rounds):
        renderer.profile = True
        renderer.render(frame)
        for name in PASSES:
            gpu[name].append(renderer.timings[name])
        renderer.profile = False
        for name in PASSES:
            ctx.finish()
            t0 = time.perf_counter()
            steps[name].run(frame)
            ctx.finish()
            wall[name].append((time.perf_counter() - t0) * 1e3)
        for label, cached in (("cache off", False), ("cache on", True)):
            shadow_pass.cache = cached
            ctx.finish()
            t0 = time.perf_counter()
            system.process(world, 0.0)
            renderer.read_ldr()
            ctx.finish()
            frames[label].append((time.perf_counter() - t0) * 1e3)
        shadow_pass.cache = True
        steps["shadows"].run(frame)
        ctx.finish()
        t0 = time.perf_counter()
        steps["shadows"].run(moved)
        ctx.finish()
        partial.append((time.perf_counter() - t0) * 1e3)
        shadow_pass.cache = False

    def med(values: list[float]) -> str:
        return f"{statistics.median(values):.1f}"

    triangles = sum(len(d.mesh.indices) * (1 if d.instances is None else len(d.instances)) for d in frame.draws)
    header = (
        f"Scene {scene_path.name}: {len(frame.draws)} draws, {triangles:,} triangles, {len(frame.lights)} light(s), "
        f"{width}x{height}; {args.rounds} rounds; {platform.machine()}, {os.cpu_count()} cores, "
        f"{ctx.info['GL_RENDERER']}, Python {platform.python_version()}."
    )
    total_gpu = statistics.median([sum(gpu[n][i] for n in PASSES) for i in range(args.rounds)])
    total_wall = statistics.median([sum(wall[n][i] for n in PASSES) for i in range(args.rounds)])
    if args.markdown:
        print(header + "\n")
        print("| pass | GPU, timer query (ms) | wall, with ctx.finish() (ms) |")
        print("|---|---|---|")
        for name in PASSES:
            print(f"| {name} | {med(gpu[name])} | {med(wall[name])} |")
        print(f"| sum of passes | {total_gpu:.1f} | {total_wall:.1f} |")
        print(f"| frame + read_ldr, shadow atlas redrawn | - | {med(frames['cache off'])} |")
        print(f"| frame + read_ldr, shadow atlas kept (static scene) | - | {med(frames['cache on'])} |")
        print(f"| shadows, one caster moved (the rest of the atlas kept) | - | {med(partial)} |")
        print()
        print("| IBL precompute | environment maps (ms) | DFG table (ms) | source |")
        print("|---|---|---|---|")
        for label, (env_ms, dfg_ms, source) in precompute.items():
            print(f"| {label} | {env_ms:.1f} | {dfg_ms:.1f} | {source} |")
    else:
        print(header)
        for name in PASSES:
            print(f"{name:10s} gpu {med(gpu[name]):>8s} ms   wall {med(wall[name]):>8s} ms")
        print(f"{'sum':10s} gpu {total_gpu:8.1f} ms   wall {total_wall:8.1f} ms")
        for label, values in frames.items():
            print(f"frame + read_ldr, shadow {label}: {med(values)} ms")
        print(f"shadows, one caster moved: {med(partial)} ms")
        for label, (env_ms, dfg_ms, source) in precompute.items():
            print(f"IBL {label}: environment {env_ms:.1f} ms, DFG {dfg_ms:.1f} ms ({source})")
    renderer.release()
    world.close()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
