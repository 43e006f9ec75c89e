"""What SSR and SSAO cost against the rest of the frame (issue 19's bar), side by side in one run.

Each configuration is a list of ``--set NAME.FIELD=VALUE`` overrides on the scene's camera (the
engine's defaults otherwise); every round renders each configuration in turn (after --settle
frames of it, so that SSR's history has settled), and the tables give medians of the rounds: the
frame's wall time with ``ctx.finish()`` around ``RenderSystem.process``. The ratio the issue sets
is (default - rest) / rest, where rest is the frame with ``ssr.enabled=false`` and
``ssao.enabled=false``. The scene is timed as it is, and "mostly mirror": every material made a
polished metal (``materials.roughness_scale=0``, ``materials.metallic_offset=1``), where SSR
traces every pixel that is not sky.

    python tools/bench_effects.py [SCENE] [--size 1280x720] [--rounds 5] [--settle 2] [--markdown]
        [--compare "label=ssr.tracer=dda,ssr.half_res=false"] ...
"""

from __future__ import annotations

import argparse
import platform
import statistics
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]

OFF = ["ssr.enabled=false", "ssao.enabled=false"]
MIRROR = ["materials.roughness_scale=0", "materials.metallic_offset=1"]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("scene", nargs="?", type=Path, default=None)
    parser.add_argument("--size", default="1280x720")
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--settle", type=int, default=2)
    parser.add_argument("--markdown", action="store_true")
    parser.add_argument("--no-mirror", action="store_true", help="time the scene as it is only")
    parser.add_argument(
        "--compare", action="append", default=[], metavar="LABEL=NAME.FIELD=VALUE[,...]",
        help="another configuration to time beside the default (overrides separated by commas)",
    )
    args = parser.parse_args(argv)
    width, height = (int(v) for v in args.size.lower().split("x"))

    from engine import resources
    from engine.render.gpu import create_context
    from engine.render.renderer import Renderer
    from engine.scene.load import load_scene
    from engine.session import apply_camera_overrides
    from engine.systems.render import RenderSystem
    from engine.systems.transform import flush
    from engine.world import World

    scene = args.scene or resources.demo_scene()
    ctx = create_context()
    renderer = Renderer(ctx, (width, height))
    system = RenderSystem(renderer)
    configs: list[tuple[str, list[str]]] = [
        ("default", []),
        ("SSR off", ["ssr.enabled=false"]),
        ("SSAO off", ["ssao.enabled=false"]),
        ("rest: SSR and SSAO off", OFF),
    ]
    for text in args.compare:
        label, _, sets = text.partition("=")
        configs.append((label, [s for s in sets.split(",") if s]))
    variants = [("as it is", [])] + ([] if args.no_mirror else [("mostly mirror", MIRROR)])

    worlds: dict[tuple[str, str], World] = {}
    for variant, extra in variants:
        for label, sets in configs:
            world = World(f"bench-effects-{len(worlds)}")
            load_scene(scene, world)
            flush(world.transforms)
            apply_camera_overrides(world, [*extra, *sets])
            worlds[variant, label] = world
    times: dict[tuple[str, str], list[float]] = {key: [] for key in worlds}
    for _ in range(args.rounds):
        for key, world in worlds.items():
            for _ in range(args.settle):
                system.process(world, 0.0)
            ctx.finish()
            t0 = time.perf_counter()
            system.process(world, 0.0)
            ctx.finish()
            times[key].append((time.perf_counter() - t0) * 1e3)

    print(
        f"Scene {scene.name} at {width}x{height}, {ctx.info['GL_RENDERER']}, "
        f"{platform.processor() or platform.machine()}; "
        f"frame wall time (ctx.finish() around RenderSystem.process), medians of {args.rounds} rounds, the "
        f"configurations interleaved, {args.settle} settling frames before each.\n"
    )
    for variant, _ in variants:
        rest = statistics.median(times[variant, "rest: SSR and SSAO off"])
        print(f"**{variant}**\n" if args.markdown else f"{variant}:")
        print("| configuration | frame ms | (frame - rest) / rest |")
        print("|---|---:|---:|")
        for label, _ in configs:
            median = statistics.median(times[variant, label])
            print(f"| {label} | {median:.1f} | {(median - rest) / rest:.2f} |")
        print()
    for world in worlds.values():
        world.close()
    renderer.release()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
