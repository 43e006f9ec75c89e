"""Scene loading benchmark: open a USD file -> entities in a World with their meshes on the GPU.

    .venv/bin/python tools/bench_load.py [--runs 5] [--markdown] [SCENE ...]
    .venv/bin/python tools/bench_load.py --scale [--runs 3] [--markdown]

Default scenes (from ../shared/usd-wg): intent-vfx/scenes/teapotScene_layout.usd, McUsd.usda and the
Teapot. Each run is a fresh Python process (so that nothing USD parsed before is reused, and so that
peak memory is the process's own), which:

1. imports the engine and makes the headless EGL context and the renderer's MeshCache (not timed:
   a player does this once, before any scene);
2. times ``load_scene(path, World())`` followed by ``MeshCache.get(key, mesh)`` for every mesh of
   ``World.meshes`` (what the G-buffer pass does on the first frame), and
3. reports that time and ``resource.getrusage(RUSAGE_SELF).ru_maxrss``: the peak resident memory of
   the whole process, USD's C++ allocations, numpy's and the GL driver's included (tracemalloc
   would only see Python's).

A second kind of run times USD's own ``Usd.Stage.Open(path, LoadAll)`` in a fresh process, for
reference. Figures are the median over runs (memory: the largest). Bar (issue 3):
teapotScene_layout <= 1.5 s and <= 600 MB.

``--scale`` (issue 18) writes the scale benchmark's scenes with tools/scale_scene.py into a
temporary folder (100 and 10,000 distinct box meshes, 10,000 Cube prims with a Rotator each) and
reports, besides the above, ``load_scene`` alone (the "load (s)" column: what the bar is about) and
the load plus the GPU uploads. Bar: the 10,000 boxes load in <= 3 s.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
USD_WG = ROOT.parent / "shared" / "usd-wg"
SCENES = [
    USD_WG / "intent-vfx" / "scenes" / "teapotScene_layout.usd",
    USD_WG / "full_assets" / "McUsd" / "McUsd.usda",
    USD_WG / "full_assets" / "Teapot" / "Teapot.usd",
]


def worker(path: str, mode: str) -> None:
    """One measurement in this (fresh) process; prints a JSON line."""
    import logging
    import resource

    logging.basicConfig(level=logging.CRITICAL)
    if mode == "usd":
        from pxr import Usd

        start = time.perf_counter()
        stage = Usd.Stage.Open(path, Usd.Stage.LoadAll)
        elapsed = time.perf_counter() - start
        every = Usd.PrimRange.Stage(stage, Usd.TraverseInstanceProxies(Usd.PrimDefaultPredicate))
        result = {"seconds": elapsed, "prims": sum(1 for _ in every)}  # instance proxies included
    else:
        from engine.render.gpu import create_context
        from engine.render.meshes import MeshCache
        from engine.scene import load_scene
        from engine.world import World

        ctx = create_context()
        cache = MeshCache(ctx)
        world = World("bench")
        start = time.perf_counter()
        load_scene(path, world)
        loaded = time.perf_counter() - start
        for key, mesh in world.meshes.items():
            cache.get(key, mesh)
        ctx.finish()
        elapsed = time.perf_counter() - start
        result = {
            "seconds": elapsed,
            "load_seconds": loaded,
            "entities": len(world),
            "meshes": len(world.meshes),
            "uploads": cache.uploads,
            "triangles": int(sum(len(m.indices) for m in world.meshes.values())),
        }
    result["max_rss_mb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0  # KiB on Linux
    print(json.dumps(result))


def measure(path: Path, mode: str, runs: int) -> dict[str, float]:
    results = []
    for _ in range(runs):
        out = subprocess.run(
            [sys.executable, __file__, "--worker", mode, str(path)], check=True, capture_output=True, text=True
        )
        results.append(json.loads(out.stdout.strip().splitlines()[-1]))
    summary = {k: v for k, v in results[0].items() if k not in ("seconds", "load_seconds", "max_rss_mb")}
    summary["seconds"] = statistics.median(r["seconds"] for r in results)
    if "load_seconds" in results[0]:
        summary["load_seconds"] = statistics.median(r["load_seconds"] for r in results)
    summary["max_rss_mb"] = max(r["max_rss_mb"] for r in results)
    return summary


#: The scale scenes: (file name, boxes, Cube prims instead of meshes).
SCALE_SCENES = [("b100.usda", 100, False), ("b10k.usda", 10_000, False), ("c10k.usda", 10_000, True)]


def scale(runs: int, markdown: bool) -> int:
    """The --scale benchmark (see the module docstring)."""
    import tempfile

    sys.path.insert(0, str(ROOT / "tools"))
    from scale_scene import write_scene

    with tempfile.TemporaryDirectory(prefix="speculum-scale-") as folder:
        rows = []
        for name, boxes, cubes in SCALE_SCENES:
            path = write_scene(Path(folder) / name, boxes, cubes=cubes)
            ours = measure(path, "engine", runs)
            usd = measure(path, "usd", runs)
            rows.append((name, boxes, cubes, ours, usd))
            if not markdown:
                print(f"{name}: load {ours['load_seconds']:.3f} s, with uploads {ours['seconds']:.3f} s, peak "
                      f"{ours['max_rss_mb']:.0f} MB ({ours['entities']} entities, {ours['meshes']} meshes); "
                      f"USD's own open {usd['seconds']:.3f} s")
    if markdown:
        print(f"Machine: {platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}; median of "
              f"{runs} fresh processes per scene, peak memory the largest.\n")
        print("| scene | entities | meshes (uploads) | triangles | load_scene (s) | load + GPU uploads (s) "
              "| peak RSS (MB) | USD's own open (s) |")
        print("|---|---|---|---|---|---|---|---|")
        for name, boxes, cubes, ours, usd in rows:
            what = f"{boxes:,} Cube prims + Rotator" if cubes else f"{boxes:,} distinct box meshes"
            print(f"| {name} ({what}) | {ours['entities']:,} | {ours['meshes']:,} ({ours['uploads']:,}) "
                  f"| {ours['triangles']:,} | {ours['load_seconds']:.3f} | {ours['seconds']:.3f} "
                  f"| {ours['max_rss_mb']:.0f} | {usd['seconds']:.3f} |")
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("scenes", nargs="*", type=Path, default=SCENES)
    parser.add_argument("--runs", type=int, default=None, help="fresh processes per scene (default 5; --scale: 3)")
    parser.add_argument("--markdown", action="store_true", help="print a table for docs/benchmarks.md")
    parser.add_argument("--scale", action="store_true", help="the scale scenes of issue 18 instead (default runs 3)")
    parser.add_argument("--worker", nargs=2, metavar=("MODE", "SCENE"), help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.worker:
        worker(args.worker[1], args.worker[0])
        return 0
    if args.scale:
        return scale(args.runs or 3, args.markdown)
    args.runs = args.runs or 5
    missing = [p for p in args.scenes if not p.exists()]
    if missing:
        print(f"missing scene files: {', '.join(map(str, missing))} (../shared/usd-wg absent?)", file=sys.stderr)
        return 1
    rows = []
    for path in args.scenes:
        ours = measure(path, "engine", args.runs)
        usd = measure(path, "usd", args.runs)
        rows.append((path, ours, usd))
        if not args.markdown:
            print(f"{path.name}: {ours['seconds']:.3f} s, peak {ours['max_rss_mb']:.0f} MB "
                  f"({ours['entities']} entities, {ours['meshes']} meshes, {ours['triangles']:,} triangles); "
                  f"USD's own open {usd['seconds']:.3f} s ({usd['prims']} prims)")
    if args.markdown:
        print(f"Machine: {platform.machine()}, Python {platform.python_version()}; "
              f"median of {args.runs} fresh processes per scene, peak memory the largest.\n")
        print("| scene | prims | entities | meshes (uploads) | triangles | open -> GPU meshes (s) | peak RSS (MB) "
              "| USD's own open (s) |")
        print("|---|---|---|---|---|---|---|---|")
        for path, ours, usd in rows:
            print(f"| {path.name} | {usd['prims']:,} | {ours['entities']:,} | {ours['meshes']} ({ours['uploads']}) "
                  f"| {ours['triangles']:,} | {ours['seconds']:.3f} | {ours['max_rss_mb']:.0f} "
                  f"| {usd['seconds']:.3f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
