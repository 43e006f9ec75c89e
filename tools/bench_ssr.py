"""Benchmark screen-space reflections on a scene (default: scenes/shaderballs.usda) at 1280x720.

For each SSR configuration: the frame time (wall, ctx.finish() around RenderSystem.process, median
of --rounds), the GPU time of the ssr and history passes (GL timer queries, medians), the cost the
configuration adds to the frame without SSR (frame time minus the no-SSR frame's, and as a ratio),
and its error: the mean absolute difference of the lit HDR frame against a reference, over the
pixels where either has a reflection (confidence > 0), relative to the reference's mean there.
Strides are compared with stride 1 and 8 refinement steps, each with max_steps = --reach / stride
(so that every stride marches as far across the screen); glossy modes with the stochastic mode at
--reference-rays rays without temporal accumulation (default settings otherwise); the temporal
stochastic rows are read after --temporal-frames frames. Each configuration renders --settle frames
first, so that its history (and the reflections of reflections it holds) has settled.

    python tools/bench_ssr.py [SCENE] [--size 1280x720] [--rounds 5] [--reference-rays 512]
        [--glossy-rays 16,128] [--temporal-rays 2,4,8] [--temporal-frames 30] [--roughness-offset 0.3]
        [--only strides|glossy]
"""

from __future__ import annotations

import argparse
import math
import platform
import statistics
import time
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

REPO = Path(__file__).resolve().parents[1]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("scene", nargs="?", type=Path, default=REPO / "scenes" / "shaderballs.usda")
    parser.add_argument("--size", default="1280x720")
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--settle", type=int, default=3)
    parser.add_argument("--reach", type=float, default=512.0, help="pixels every stride's max_steps reach")
    parser.add_argument("--reference-rays", type=int, default=512)
    parser.add_argument("--glossy-rays", default="16,128", help="stochastic ray counts to time")
    parser.add_argument("--temporal-rays", default="2,4,8", help="ray counts of the temporal stochastic mode")
    parser.add_argument(
        "--temporal-frames", type=int, default=30, help="frames accumulated before a temporal configuration is read"
    )
    parser.add_argument("--roughness-offset", type=float, default=0.0, help="materials.roughness_offset")
    parser.add_argument("--only", choices=("strides", "glossy"), default=None, help="run one table")
    args = parser.parse_args(argv)
    width, height = (int(v) for v in args.size.lower().split("x"))

    from engine.components.effects import SSR, MaterialOverride
    from engine.render import ssr as ssr_pass
    from engine.render.gpu import create_context
    from engine.render.renderer import Renderer
    from engine.scene.load import load_scene
    from engine.systems.render import RenderSystem
    from engine.systems.transform import flush
    from engine.world import World

    ctx = create_context()
    world = World("bench-ssr")
    load_scene(args.scene, world)
    flush(world.transforms)
    camera = world.active_camera
    assert camera is not None, "the scene has no camera"
    # The SSR configurations are compared pixel by pixel: without TAA's jitter (each frame samples
    # the pixels elsewhere) and bloom (light spread from elsewhere).
    from engine.components.effects import TAA, Bloom

    for effect in (TAA, Bloom):
        if world.try_component(camera, effect) is not None:
            world.remove_component(camera, effect)
    if args.roughness_offset:
        world.add_component(camera, MaterialOverride(roughness_offset=args.roughness_offset))
    renderer = Renderer(ctx, (width, height))
    system = RenderSystem(renderer)
    base = world.try_component(camera, SSR) or SSR()

    def run(settings: SSR | None, rounds: int, settle: int | None = None) -> dict[str, Any]:
        if world.try_component(camera, SSR) is not None:
            world.remove_component(camera, SSR)
        if settings is not None:
            world.add_component(camera, settings)
        for _ in range(args.settle if settle is None else settle):
            system.process(world, 0.0)
        frames, gpu_ssr, gpu_history = [], [], []
        for _ in range(rounds):
            ctx.finish()
            t0 = time.perf_counter()
            system.process(world, 0.0)
            ctx.finish()
            frames.append((time.perf_counter() - t0) * 1e3)
            renderer.profile = True
            system.process(world, 0.0)
            renderer.profile = False
            gpu_ssr.append(renderer.timings.get("ssr", 0.0))
            gpu_history.append(renderer.timings.get("history", 0.0))
        confidence = renderer._read(ssr_pass.REFLECTION, 4, np.float16)[..., 3].astype(np.float32)
        return {
            "frame": statistics.median(frames),
            "ssr": statistics.median(gpu_ssr) if settings is not None else 0.0,
            "history": statistics.median(gpu_history) if settings is not None else 0.0,
            "hdr": renderer.read_hdr(),
            "confidence": confidence if settings is not None else np.zeros_like(confidence),
        }

    def error(result: dict[str, Any], reference: dict[str, Any]) -> float:
        mask = (result["confidence"] > 0) | (reference["confidence"] > 0)
        if not mask.any():
            return 0.0
        diff = np.abs(result["hdr"][mask] - reference["hdr"][mask]).mean()
        return float(diff / max(float(np.abs(reference["hdr"][mask]).mean()), 1e-9))

    none = run(None, args.rounds)
    rows: list[tuple[str, dict[str, Any], float]] = []

    def reach(stride: float, **fields: Any) -> SSR:
        """Settings of `stride` whose max_steps reach --reach pixels (so all strides see as far), with
        the DDA at full resolution and the same stride on glossy surfaces: the tracer's sampling alone."""
        fields = {"tracer": "dda", "half_res": False, "glossy_stride": 1.0, **fields}
        return replace(base, stride=stride, max_steps=max(1, math.ceil(args.reach / stride)), **fields)

    strides = [
        ("stride 1, 8 refinement steps (reference)", reach(1.0, refine_steps=8)),
        ("stride 1", reach(1.0, refine_steps=0, jitter=0.0)),
        ("stride 8, no refinement, no jitter", reach(8.0, refine_steps=0, jitter=0.0)),
        ("stride 8, 4 refinement steps", reach(8.0, refine_steps=4, jitter=0.0)),
        ("stride 8, 4 refinement steps, jitter", reach(8.0, refine_steps=4, jitter=1.0)),
        ("stride 4, 4 refinement steps, jitter", reach(4.0, refine_steps=4, jitter=1.0)),
        ("stride 32, no refinement, no jitter", reach(32.0, refine_steps=0, jitter=0.0)),
        ("stride 32, 4 refinement steps, jitter", reach(32.0, refine_steps=4, jitter=1.0)),
        ("default settings (hiz, half resolution with reuse, stride 8, glossy stride x4, 48 iterations)",
         replace(base)),
        ("default, full resolution", replace(base, half_res=False)),
    ]
    if args.only != "glossy":
        stride_ref = run(strides[0][1], args.rounds)
        for label, settings in strides:
            result = stride_ref if label.endswith("(reference)") else run(settings, args.rounds)
            rows.append((label, result, error(result, stride_ref)))

    glossy: list[tuple[str, dict[str, Any], float]] = []
    versus_brute: dict[str, float] = {}
    most = 0
    if args.only != "strides":
        # The stochastic rows trace every pixel with the plain DDA (as the reference), so that they
        # differ from it only in their rays; the mip rows are the defaults, and the defaults at full
        # resolution without the glossy stride.
        brute = {"half_res": False, "tracer": "dda", "glossy_stride": 1.0}
        glossy_ref = run(replace(base, mode="stochastic", rays=args.reference_rays, temporal=False, **brute), 1)
        glossy.append((f"stochastic, {args.reference_rays} rays (reference)", glossy_ref, 0.0))
        glossy.append(("mip (default settings)", run(replace(base), args.rounds), 0.0))
        glossy.append(("mip, full resolution, glossy stride 1", run(replace(base, **brute), args.rounds), 0.0))
        for rays in (int(v) for v in args.glossy_rays.split(",") if v):
            result = run(replace(base, mode="stochastic", rays=rays, temporal=False, **brute), args.rounds)
            glossy.append((f"stochastic, {rays} rays", result, 0.0))
        for rays in (int(v) for v in args.temporal_rays.split(",") if v):
            # The accumulation is read after --temporal-frames frames (timed frames included).
            settings = replace(base, mode="stochastic", rays=rays, temporal=True, **brute)
            result = run(settings, args.rounds, settle=max(args.temporal_frames - 2 * args.rounds, 0))
            label = f"stochastic, {rays} rays, temporal (alpha {settings.temporal_alpha}, "
            label += f"clip {settings.temporal_clip})"
            glossy.append((label, result, 0.0))
        glossy = [(label, result, error(result, glossy_ref)) for label, result, _ in glossy]
        # The bar's own comparison: each glossy mode against the most brute-force rays timed.
        most = max((int(v) for v in args.glossy_rays.split(",") if v), default=0)
        brute = next((r for label, r, _ in glossy if label == f"stochastic, {most} rays"), None)
        if brute is not None:
            versus_brute = {label: error(result, brute) for label, result, _ in glossy}

    def gpu(ms: float) -> str:
        # GL_TIME_ELAPSED reads back through a 32-bit counter here: 2^32 ns = 4295 ms saturates.
        return f"≥ {ms:.0f} (saturated)" if ms >= 4294.0 else f"{ms:.1f}"

    def table(
        title: str, entries: list[tuple[str, dict[str, Any], float]], against: str, second: dict[str, float]
    ) -> list[str]:
        extra = f" | error against {most} rays" if second else ""
        out = [
            f"**{title}** (error against {against})",
            "",
            "| configuration | frame ms | ssr pass ms (GPU) | history ms (GPU) | added ms | frame / no SSR "
            f"| mean error{extra} |",
            "|---|---:|---:|---:|---:|---:|---:|" + ("---:|" if second else ""),
            f"| no SSR | {none['frame']:.1f} | – | – | – | 1.00 | –{' | –' if second else ''} |",
        ]
        for label, result, err in entries:
            added = result["frame"] - none["frame"]
            tail = f" | {100 * second[label]:.2f} %" if second else ""
            out.append(
                f"| {label} | {result['frame']:.1f} | {gpu(result['ssr'])} | {gpu(result['history'])} | "
                f"{added:.1f} | {result['frame'] / none['frame']:.2f} | {100 * err:.2f} %{tail} |"
            )
        return out

    lines = [
        f"Scene {args.scene.name} at {width}x{height}, {ctx.info['GL_RENDERER']}, "
        f"{platform.processor() or platform.machine()}; "
        f"medians of {args.rounds} frames after {args.settle} settling frames"
        + (f"; materials.roughness_offset = {args.roughness_offset}" if args.roughness_offset else "")
        + ".",
    ]
    if rows:
        lines += ["", *table("Strides", rows, "stride 1 with 8 refinement steps", {})]
    if glossy:
        lines += ["", *table("Glossy", glossy, f"{args.reference_rays} stochastic rays", versus_brute)]
    print("\n".join(lines))
    renderer.release()
    world.close()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
