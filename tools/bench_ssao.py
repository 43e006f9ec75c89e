"""Benchmark SSAO modes: frame time against the frame without SSAO, and error against ray tracing.

The seed's table (GTX 760: no SSAO 3.5 ms, 12 samples 5 ms, 144 samples 10.2 ms, 1024 samples
61 ms) reproduced on this machine, on a scene (default scenes/shaderballs.usda) at 1280x720, for:
no SSAO, hemisphere 12 / 144 / 1024 at full size without blur, hemisphere 16 at half size with
blur, GTAO at two quality levels. Per mode, medians over rounds of

* frame: wall time of one whole frame (RenderSystem.process, then ctx.finish());
* ssao gpu: the SSAO pass's GL timer query (``Renderer.profile``);
* ssao wall: the SSAO pass alone run again on the same G-buffer, ctx.finish() before and after;

and, beside them, the mean absolute error of the mode's AO buffer against the ray-traced reference
(tests/raytrace_ao.py, 256 rays a pixel, same radius) on the test scenes of
tests/test_ssao.py (sphere on a plane, box in a corner) at --error-size. Modes run interleaved,
one frame each per round, so that load from other processes spreads evenly over them.

    python tools/bench_ssao.py [SCENE] [--size 1280x720] [--rounds 7] [--error-size 256x192] [--markdown]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "tests"))


def modes() -> dict[str, object]:
    from engine.components.effects import SSAO

    return {
        "no SSAO": None,
        "hemisphere 12, full, no blur": SSAO(mode="hemisphere", samples=12, blur=False),
        "hemisphere 144, full, no blur": SSAO(mode="hemisphere", samples=144, blur=False),
        "hemisphere 1024, full, no blur": SSAO(mode="hemisphere", samples=1024, blur=False),
        "hemisphere 16, half, blur": SSAO(mode="hemisphere", samples=16, half_res=True),
        "GTAO 2x4, half, blur": SSAO(mode="gtao", slices=2, steps=4, half_res=True),
        "GTAO 2x4, full, blur (the default before)": SSAO(mode="gtao", slices=2, steps=4, half_res=False),
        "GTAO 4x8, full, blur": SSAO(mode="gtao", slices=4, steps=8, half_res=False),
        "GTAO 2x16, half, blur (default)": SSAO(mode="gtao", slices=2, steps=16, half_res=True),
    }


def with_radius(settings: object, radius: float) -> object:
    import dataclasses

    return None if settings is None else dataclasses.replace(settings, radius=radius)  # type: ignore[type-var]


def errors(size: tuple[int, int]) -> dict[str, dict[str, float]]:
    """Mode -> "sphere" / "box" (all drawn pixels) and "sphere occluded" / "box occluded" (pixels
    whose reference AO is below 0.95) -> mean absolute error against the ray-traced reference."""
    import numpy as np
    import test_ssao
    from raytrace_ao import reference_ao
    from render_helpers import render_world

    from engine.render.gpu import create_context
    from engine.render.renderer import Renderer

    ctx = create_context()
    renderer = Renderer(ctx, size)
    step = test_ssao.ssao_pass(renderer)
    out: dict[str, dict[str, float]] = {}
    for scene, build in (("sphere", test_ssao.sphere_on_plane), ("box", test_ssao.box_in_corner)):
        reference = None
        for name, settings in modes().items():
            if settings is None:
                continue
            world = build(with_radius(settings, test_ssao.RADIUS))  # type: ignore[arg-type]
            system = render_world(renderer, world)
            ao = step.read()
            if reference is None:
                assert system.last_frame is not None
                reference = reference_ao(renderer, system.last_frame, world, test_ssao.RADIUS)
            drawn = np.isfinite(reference)
            error = np.abs(ao - reference)
            out.setdefault(name, {})[scene] = float(error[drawn].mean())
            out[name][f"{scene} occluded"] = float(error[drawn & (reference < 0.95)].mean())
            world.close()
    renderer.release()
    return out


def timings(scene: Path, size: tuple[int, int], rounds: int) -> dict[str, dict[str, float]]:
    from engine.components.effects import SSAO
    from engine.render.gpu import create_context
    from engine.render.renderer import Renderer
    from engine.scene.load import load_scene
    from engine.systems.render import RenderSystem
    from engine.world import World

    ctx = create_context()
    world = World("bench-ssao")
    load_scene(scene, world)
    camera = world.active_camera
    assert camera is not None
    renderer = Renderer(ctx, size)
    system = RenderSystem(renderer)
    step = renderer.pass_named("ssao")
    from render_helpers import update_transforms

    update_transforms(world)

    def use(settings: object) -> None:
        if world.has_component(camera, SSAO):
            world.remove_component(camera, SSAO)
        if settings is not None:
            world.add_component(camera, settings)

    table = modes()
    samples: dict[str, dict[str, list[float]]] = {n: {"frame": [], "gpu": [], "wall": []} for n in table}
    for _name, settings in table.items():  # warm up: compile every variant, fill caches
        use(settings)
        system.process(world, 0.0)
        system.process(world, 0.0)
    ctx.finish()
    for _ in range(rounds):
        for name, settings in table.items():
            use(settings)
            renderer.profile = False
            ctx.finish()
            t0 = time.perf_counter()
            system.process(world, 0.0)
            ctx.finish()
            samples[name]["frame"].append((time.perf_counter() - t0) * 1e3)
            renderer.profile = True
            system.process(world, 0.0)
            samples[name]["gpu"].append(renderer.timings.get("ssao", 0.0))
            renderer.profile = False
            frame = system.last_frame
            assert frame is not None
            if settings is None:  # no SSAO: no pass to run again
                samples[name]["wall"].append(0.0)
                continue
            ctx.finish()
            t0 = time.perf_counter()
            step.run(frame)
            ctx.finish()
            samples[name]["wall"].append((time.perf_counter() - t0) * 1e3)
    renderer.release()
    world.close()
    return {n: {k: statistics.median(v) for k, v in s.items()} for n, s in samples.items()}


def ascii_plot(points: dict[str, tuple[float, float]], width: int = 64, height: int = 16) -> str:
    """Error (y) against added cost (x: the SSAO pass's time over the frame without it) as a text
    scatter, labelled by index."""
    xs = [p[0] for p in points.values()]
    ys = [p[1] for p in points.values()]
    x_hi = max(xs) * 1.05 or 1.0
    y_hi = max(ys) * 1.1 or 1.0
    grid = [[" "] * width for _ in range(height)]
    legend = []
    for i, (name, (x, y)) in enumerate(points.items()):
        col = min(width - 1, int(x / x_hi * (width - 1)))
        row = height - 1 - min(height - 1, int(y / y_hi * (height - 1)))
        grid[row][col] = str(i + 1) if i < 9 else "+"
        legend.append(f"{i + 1}: {name} (added cost {x:.3f}x, error {y:.3f})")
    lines = [f"error {y_hi:.3f} |"] + ["            |" + "".join(r) for r in grid]
    lines.append("            +" + "-" * width)
    lines.append(f"             0{' ' * (width - 12)}added cost {x_hi:.2f}x")
    return "\n".join(lines + [""] + legend)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("scene", nargs="?", type=Path, default=REPO / "scenes" / "shaderballs.usda")
    parser.add_argument("--size", default="1280x720")
    parser.add_argument("--rounds", type=int, default=7)
    parser.add_argument("--error-size", default="256x192")
    parser.add_argument("--markdown", action="store_true")
    args = parser.parse_args(argv)
    size = tuple(int(v) for v in args.size.lower().split("x"))
    error_size = tuple(int(v) for v in args.error_size.lower().split("x"))

    err = errors(error_size)  # type: ignore[arg-type]
    times = timings(args.scene, size, args.rounds)  # type: ignore[arg-type]
    base = times["no SSAO"]["frame"]
    rows = []
    points: dict[str, tuple[float, float]] = {}
    for name, t in times.items():
        e = err.get(name)
        row = f"| {name} | {t['frame']:.0f} | {t['frame'] / base:.2f} |"
        if e is None:
            rows.append(row + " | | | | |")
            continue
        added = t["wall"] / base
        rows.append(
            row + f" {t['gpu']:.0f} | {t['wall']:.0f} | {added:.3f} | {e['sphere']:.3f} / {e['box']:.3f} | "
            f"{e['sphere occluded']:.3f} / {e['box occluded']:.3f} |"
        )
        points[name] = (added, (e["sphere occluded"] + e["box occluded"]) / 2)
    print(
        f"| mode ({args.scene.name}, {size[0]}x{size[1]}) | frame (ms) | frame ratio to no SSAO | ssao gpu (ms) | "
        f"ssao wall (ms) | added cost (ssao wall / frame without) | error, all pixels, sphere / box | "
        f"error where occluded, sphere / box |\n|---|---|---|---|---|---|---|---|"
    )
    print("\n".join(rows))
    print()
    print("```text")
    print(ascii_plot(points))
    print("```")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
